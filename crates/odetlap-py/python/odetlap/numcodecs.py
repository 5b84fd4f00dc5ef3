"""A numcodecs codec: ``numcodecs.get_codec({"id": "odetlap", "max_error": 1.0})``.

Registered through the ``numcodecs.codecs`` entry point, so numcodecs finds it by its
id once the package is installed. Each buffer (a zarr chunk) is one odetlap stream that
decodes on its own; the buffer must be a 2-D array of int16, uint16, int32, float32 or
float64.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from numcodecs.abc import Codec
from numcodecs.compat import ensure_bytes, ndarray_copy

from . import _odetlap


class Odetlap(Codec):
    """Lossy DEM compression with ODETLAP.

    Parameters are those of :func:`odetlap.compress`, applied to every chunk: with none,
    every valid cell within 1% of the chunk's elevation range. ``max_error`` (grid
    units): every valid cell within it; ``bytes``: at most this many bytes a chunk;
    ``max_rms``; ``method``: 'lattice'; ``nodata``: the value of
    void cells (NaN cells of float arrays are voids too); ``threads``: worker threads a
    chunk (default: one a core; give 1 when the chunks themselves run in parallel);
    ``effort``: 1 (fastest) to 9 (smallest chunks), default 3.
    """

    codec_id = "odetlap"

    def __init__(
        self,
        max_error: Optional[float] = None,
        bytes: Optional[int] = None,
        max_rms: Optional[float] = None,
        method: Optional[str] = None,
        nodata: Optional[float] = None,
        threads: Optional[int] = None,
        effort: Optional[int] = None,
    ) -> None:
        self.max_error = None if max_error is None else float(max_error)
        self.bytes = None if bytes is None else int(bytes)
        self.max_rms = None if max_rms is None else float(max_rms)
        self.method = method
        self.nodata = None if nodata is None else float(nodata)
        self.threads = None if threads is None else int(threads)
        self.effort = None if effort is None else int(effort)

    def _settings(self) -> dict[str, Any]:
        return {
            "max_error": self.max_error,
            "bytes": self.bytes,
            "max_rms": self.max_rms,
            "method": self.method,
            "nodata": self.nodata,
            "threads": self.threads,
            "effort": self.effort,
        }

    def encode(self, buf: Any) -> bytes:
        array = np.asarray(buf)
        if array.ndim != 2:
            raise ValueError(
                f"odetlap compresses 2-D chunks; this one has shape {array.shape}"
            )
        return _odetlap.compress(np.ascontiguousarray(array), **self._settings())

    def decode(self, buf: Any, out: Any = None) -> Any:
        data = ensure_bytes(buf)
        if out is None:
            return _odetlap.decompress(data)
        # The stream's header is checked against the chunk's shape and dtype before
        # anything is decoded (the decoder's cell limit is then the chunk's).
        target = np.asarray(out)
        if target.ndim == 2:
            native = target.dtype.newbyteorder("=")
            array = _odetlap.decompress(data, shape=target.shape, dtype=native.name)
        else:
            # A flat buffer of the chunk's size: its cells bound the grid.
            array = _odetlap.decompress(data, max_cells=target.size)
            if array.size != target.size:
                raise _odetlap.DecodeError(
                    f"a stream of {array.size} cells for a chunk of {target.size}"
                )
        return ndarray_copy(array, out)

    def get_config(self) -> dict[str, Any]:
        config = {"id": self.codec_id}
        config.update({k: v for k, v in self._settings().items() if v is not None})
        return config

    def __repr__(self) -> str:
        given = ", ".join(
            f"{k}={v!r}" for k, v in self._settings().items() if v is not None
        )
        return f"Odetlap({given})"
