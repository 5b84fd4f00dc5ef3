"""A zarr 3 array-to-bytes codec: ``serializer=OdetlapCodec(max_error=1.0)``.

Registered under the name ``odetlap`` through zarr's ``zarr.codecs`` entry point, so
an array whose metadata names it opens once the package is installed. Each chunk is one
odetlap stream that decodes on its own; the array must be 2-D, of int16, uint16, int32,
float32 or float64. Chunks run on worker threads with the GIL released.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, Optional

import numpy as np
from zarr.abc.codec import ArrayBytesCodec
from zarr.core.common import parse_named_configuration

from . import _odetlap

if TYPE_CHECKING:
    from zarr.core.array_spec import ArraySpec
    from zarr.core.buffer import Buffer, NDBuffer

_DTYPES = {np.dtype(t) for t in ("int16", "uint16", "int32", "float32", "float64")}


@dataclass(frozen=True)
class OdetlapCodec(ArrayBytesCodec):
    """Lossy DEM compression with ODETLAP, one stream a chunk.

    The settings are those of :func:`odetlap.compress` (and of
    :class:`odetlap.numcodecs.Odetlap`), applied to every chunk.
    """

    is_fixed_size = False

    max_error: Optional[float] = None
    bytes: Optional[int] = None
    max_rms: Optional[float] = None
    method: Optional[str] = None
    nodata: Optional[float] = None
    threads: Optional[int] = None
    effort: Optional[int] = None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "OdetlapCodec":
        _, config = parse_named_configuration(data, "odetlap", require_configuration=False)
        return cls(**(config or {}))

    def to_dict(self) -> dict[str, Any]:
        config = {f.name: getattr(self, f.name) for f in fields(self)}
        config = {k: v for k, v in config.items() if v is not None}
        return {"name": "odetlap", "configuration": config}

    def _settings(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def validate(self, *, shape: tuple[int, ...], dtype: Any, chunk_grid: Any) -> None:
        native = np.dtype(dtype.to_native_dtype())
        if len(shape) != 2:
            raise ValueError(f"odetlap compresses 2-D arrays; this one has shape {shape}")
        if native.newbyteorder("=") not in _DTYPES:
            raise ValueError(
                "odetlap compresses int16, uint16, int32, float32 and float64 arrays, "
                f"not {native}"
            )

    def _encode_sync(self, chunk_array: "NDBuffer", chunk_spec: "ArraySpec") -> "Buffer":
        array = np.ascontiguousarray(chunk_array.as_numpy_array())
        data = _odetlap.compress(array.astype(array.dtype.newbyteorder("=")), **self._settings())
        return chunk_spec.prototype.buffer.from_bytes(data)

    def _decode_sync(self, chunk_bytes: "Buffer", chunk_spec: "ArraySpec") -> "NDBuffer":
        # The stream's header is checked against the chunk's shape and dtype before
        # anything is decoded (the decoder's cell limit is then the chunk's).
        native = np.dtype(chunk_spec.dtype.to_native_dtype()).newbyteorder("=")
        shape = tuple(chunk_spec.shape)
        if len(shape) != 2:
            raise _odetlap.DecodeError(f"odetlap chunks are 2-D, not of shape {shape}")
        array = _odetlap.decompress(chunk_bytes.to_bytes(), shape=shape, dtype=native.name)
        return chunk_spec.prototype.nd_buffer.from_numpy_array(array)

    async def _encode_single(
        self, chunk_array: "NDBuffer", chunk_spec: "ArraySpec"
    ) -> "Buffer":
        return await asyncio.to_thread(self._encode_sync, chunk_array, chunk_spec)

    async def _decode_single(
        self, chunk_bytes: "Buffer", chunk_spec: "ArraySpec"
    ) -> "NDBuffer":
        return await asyncio.to_thread(self._decode_sync, chunk_bytes, chunk_spec)

    def compute_encoded_size(self, input_byte_length: int, chunk_spec: "ArraySpec") -> int:
        raise NotImplementedError("odetlap streams have no fixed size")
