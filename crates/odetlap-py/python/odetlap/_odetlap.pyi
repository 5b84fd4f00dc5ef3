from typing import Any, Dict, List, Literal, Optional, Tuple, TypeVar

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
    effort: Optional[int] = None,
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

_Window = Tuple[int, int, int, int]

class Reader:
    """odetlap bytes opened once: windows and overview levels decode only the tiles
    they reach, through a cache of decoded tiles (`cache_bytes`, default 256 MiB)."""

    def __init__(
        self, data: bytes, max_cells: Optional[int] = None, cache_bytes: Optional[int] = None
    ) -> None: ...
    @property
    def shape(self) -> Tuple[int, int]: ...
    @property
    def dtype(self) -> str: ...
    @property
    def nodata(self) -> Optional[float]: ...
    @property
    def geotransform(self) -> Optional[Tuple[float, float, float, float, float, float]]: ...
    @property
    def epsg(self) -> Optional[int]: ...
    @property
    def area_or_point(self) -> Literal["Area", "Point"]: ...
    @property
    def figures(self) -> Dict[str, Any]: ...
    @property
    def tiles(self) -> List[_Window]: ...
    @property
    def tiles_solved(self) -> int: ...
    @property
    def overview_count(self) -> int: ...
    def georef_geotiff(self) -> Optional[bytes]: ...
    def tiles_meeting(self, window: _Window) -> List[int]: ...
    def overview_size(self, level: int) -> Tuple[int, int]: ...
    def read(
        self,
        window: Optional[_Window] = None,
        *,
        level: int = 0,
        out: Optional[_A] = None,
        threads: Optional[int] = None,
    ) -> np.ndarray:
        """The cells of `window` (row, col, rows, cols) of the grid or of overview
        level `level`, voids as `decompress` gives them."""
