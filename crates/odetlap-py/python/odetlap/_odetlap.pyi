from typing import Any, Dict, Literal, Optional, Tuple, TypeVar

import numpy as np
import numpy.typing as npt

_A = TypeVar("_A", bound=np.ndarray)

__version__: str

class DecodeError(ValueError):
    """The data is not an odetlap stream this release decodes."""

def compress(
    array: npt.NDArray[Any],
    *,
    max_error: Optional[float] = None,
    bytes: Optional[int] = None,
    max_rms: Optional[float] = None,
    method: Optional[Literal["lattice"]] = None,
    nodata: Optional[float] = None,
    threads: Optional[int] = None,
    tags: Optional[Dict[str, str]] = None,
) -> bytes:
    """A 2-D int16, uint16, int32, float32 or float64 array as odetlap bytes."""

def decompress(
    data: bytes,
    *,
    window: Optional[Tuple[int, int, int, int]] = None,
    out: Optional[_A] = None,
    max_cells: Optional[int] = None,
    shape: Optional[Tuple[int, int]] = None,
    dtype: Optional[str] = None,
    threads: Optional[int] = None,
) -> np.ndarray:
    """The array odetlap bytes hold (or the cells of `window=(row, col, rows, cols)`);
    refused past `max_cells` cells (default 2**26) or when the header disagrees with
    the `shape` and `dtype` expected."""

def info(data: bytes) -> dict[str, Any]:
    """What odetlap bytes hold, without decoding them: shape, dtype, nodata, method,
    format_version, layers, points, bytes, sections, tiles, lattice, encoder, and max_error_asked,
    max_rms_asked, max_error and rms (None for a stream written under a byte budget)."""
