"""Writes the small GeoTIFF fixtures of this folder with GDAL (through rasterio).

Run once by hand (`python testdata/make_fixtures.py testdata`); the files are committed.
Values: v(r, c) = 1000 + 7*r - 3*c + (r*c) % 11, one cell (5, 9) nodata where a nodata
value is set; the tests recompute the same pattern.
"""
import sys

import numpy as np
import rasterio
from rasterio.transform import from_origin

out = sys.argv[1]
rows, cols = 48, 64
r, c = np.mgrid[0:rows, 0:cols]
base = 1000 + 7 * r - 3 * c + (r * c) % 11
transform = from_origin(397_000.0, 3_804_000.0, 30.0, 30.0)
cases = [
    ("int16_tiled_lzw.tif", "int16", dict(tiled=True, blockxsize=16, blockysize=16, compress="lzw", predictor=2), -32768),
    ("uint16_strips_none.tif", "uint16", dict(compress="none"), 0),
    ("int32_strips_deflate.tif", "int32", dict(compress="deflate", predictor=2, blockysize=5), -9999),
    ("float32_tiled_deflate_fp.tif", "float32", dict(tiled=True, blockxsize=32, blockysize=16, compress="deflate", predictor=3), None),
    ("float64_strips_lzw.tif", "float64", dict(compress="lzw"), -9999.0),
]
for name, dtype, opts, nodata in cases:
    data = base.astype(dtype)
    if dtype.startswith("float"):
        data = data + 0.25
    if nodata is not None:
        data[5, 9] = nodata
    else:
        data[5, 9] = np.nan
    with rasterio.open(f"{out}/{name}", "w", driver="GTiff", width=cols, height=rows, count=1,
                       dtype=dtype, crs="EPSG:32611", transform=transform, nodata=nodata, **opts) as d:
        d.write(data, 1)
    print("wrote", name)
