"""Lossy compression of terrain elevation grids (DEMs) with ODETLAP.

``compress`` takes a 2-D numpy array (int16, uint16, int32, float32 or float64) and a
target, and returns bytes; ``decompress`` gives the array back, same dtype and shape,
voids (NaN, or the nodata value) as they went in; ``info`` tells what bytes hold.
``Reader`` opens bytes once and reads windows and overview levels, decoding only the
tiles they reach. ``odetlap.numcodecs.Odetlap`` and ``odetlap.zarr.OdetlapCodec`` are the
numcodecs and zarr 3 codecs; ``xr.open_dataset("dem.odtl", engine="odetlap")`` opens a
file in xarray (``odetlap.xarray``).

>>> import numpy as np, odetlap
>>> y, x = np.mgrid[0:120, 0:150]
>>> dem = (500 + 80 * np.sin(x / 17) * np.cos(y / 23)).astype(np.int16)
>>> data = odetlap.compress(dem, max_error=2)
>>> back = odetlap.decompress(data)
>>> bool(np.abs(back.astype(int) - dem).max() <= 2), back.dtype == dem.dtype
(True, True)
"""

from ._odetlap import DecodeError, Reader, __version__, compress, decompress, info

__all__ = ["DecodeError", "Reader", "__version__", "compress", "decompress", "info"]
