"""The xarray backend: ``xr.open_dataset("dem.odtl", engine="odetlap")``.

Registered through the ``xarray.backends`` entry point once the package is installed.
The dataset holds one variable, ``elevation`` (dims ``y``, ``x``), with what
``rioxarray.open_rasterio`` gives for the GeoTIFF the file decodes to:

- ``x`` and ``y``: the cells' centres from the geotransform (north-up grids; a rotated
  grid has none, its transform is in ``spatial_ref``'s ``GeoTransform``);
- ``spatial_ref``: the CRS as ``crs_wkt`` and ``spatial_ref`` (WKT) with its CF
  grid-mapping attributes and the ``GeoTransform``, named by the variable's
  ``grid_mapping`` (``ds.rio.crs`` finds it). The CRS is read from the file's GeoTIFF
  keys by rasterio when it is installed (exactly as GDAL reads the source), else made by
  pyproj from the EPSG code the keys name;
- voids: NaN with ``_FillValue`` in the encoding (xarray's default ``mask_and_scale``),
  or, with ``mask_and_scale=False``, the nodata value in the array and ``_FillValue``
  in the attributes;
- ``AREA_OR_POINT`` and the encoder's figures (``odetlap_max_error``, ``odetlap_rms``,
  the bound asked) as attributes.

Reads are lazy: with ``chunks={}`` each dask chunk is one of the file's tiles (the
encoding's ``preferred_chunks``), and a selection decodes only the tiles it reaches;
decoded tiles stay in the file's cache for the next read. ``overview_level=k`` opens
the (k+1)-th overview (as rioxarray counts): the grid reduced ``2**(k+1)`` times a side,
read from the lattice and the detail layer's coarse levels.
"""

from __future__ import annotations

import os
from typing import Any, Iterable, Optional

import numpy as np
import xarray as xr
from xarray.backends import BackendArray, BackendEntrypoint
from xarray.core import indexing

from . import _odetlap

#: The name of the dataset's one variable.
VARIABLE = "elevation"

_MAGIC = b"\x89ODTL\r\n\x1a"


class OdetlapArray(BackendArray):
    """A lazy view of a level of an odetlap file: indexing decodes the tiles it reaches."""

    def __init__(self, reader: Any, level: int):
        self.reader = reader
        self.level = level
        self.shape = tuple(reader.overview_size(level))
        self.dtype = np.dtype(reader.dtype)

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(
            key, self.shape, indexing.IndexingSupport.BASIC, self._read
        )

    def _read(self, key: tuple) -> np.ndarray:
        # BASIC indexing: an integer or a slice per dimension. The window read is the
        # cells' bounding box; a step or a reversed slice is taken from it after.
        picks = []
        for k, n in zip(key, self.shape):
            if isinstance(k, slice):
                picks.append(range(*k.indices(n)))
            else:
                i = int(k)
                picks.append(i + n if i < 0 else i)
        shape = tuple(len(p) for p in picks if isinstance(p, range))
        spans = [p if isinstance(p, range) else range(p, p + 1) for p in picks]
        if any(len(s) == 0 for s in spans):
            return np.empty(shape, self.dtype)
        lo = [min(s[0], s[-1]) for s in spans]
        hi = [max(s[0], s[-1]) + 1 for s in spans]
        block = self.reader.read((lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]), level=self.level)
        sel: list = []
        for p, start in zip(picks, lo):
            if not isinstance(p, range):
                sel.append(0)
            elif p.step == 1:
                sel.append(slice(None))
            else:
                sel.append(np.asarray(p) - start)
        if all(isinstance(s, np.ndarray) for s in sel):
            return block[np.ix_(*sel)]
        return block[tuple(sel)]


def _crs(reader: Any) -> tuple[Optional[str], dict, Any]:
    """The CRS as WKT (as rioxarray writes it), its CF grid-mapping attributes and the
    pyproj CRS (None without pyproj, or where pyproj cannot read it)."""
    wkt = None
    tiff = reader.georef_geotiff()
    if tiff is not None:
        try:
            import rasterio
            from rasterio.io import MemoryFile
        except ImportError:
            rasterio = None
        if rasterio is not None:
            with MemoryFile(tiff) as mem, mem.open() as carrier:
                if carrier.crs is not None:
                    wkt = carrier.crs.to_wkt()
    try:
        import pyproj
    except ImportError:
        pyproj = None
    if wkt is None and reader.epsg is not None:
        if pyproj is None:
            return None, {"epsg": int(reader.epsg)}, None
        wkt = pyproj.CRS.from_epsg(reader.epsg).to_wkt("WKT1_GDAL")
    if wkt is None or pyproj is None:
        return wkt, {}, None
    try:
        crs = pyproj.CRS.from_user_input(wkt)
    except pyproj.exceptions.CRSError:
        return wkt, {}, None
    try:
        attrs = crs.to_cf()
    except KeyError:
        attrs = {}
    return wkt, attrs, crs


def _axes(
    gt: tuple, rows: int, cols: int, geographic: Optional[bool], projected_units: Optional[str]
):
    """The cells' centres along x and y (a north-up transform), as rioxarray computes
    them (the transform moved half a cell, then the index times the step)."""
    x0, dx, rx, y0, ry, dy = gt
    cx = dx * 0.5 + rx * 0.5 + x0
    cy = ry * 0.5 + dy * 0.5 + y0
    x = np.arange(cols) * dx + np.zeros(cols) * rx + cx
    y = np.zeros(rows) * ry + np.arange(rows) * dy + cy
    xa: dict = {"axis": "X"}
    ya: dict = {"axis": "Y"}
    if geographic:
        xa.update(long_name="longitude", standard_name="longitude", units="degrees_east")
        ya.update(long_name="latitude", standard_name="latitude", units="degrees_north")
    elif geographic is False:
        xa.update(long_name="x coordinate of projection", standard_name="projection_x_coordinate")
        ya.update(long_name="y coordinate of projection", standard_name="projection_y_coordinate")
        if projected_units:
            xa["units"] = ya["units"] = projected_units
    return xr.Variable("x", x, xa), xr.Variable("y", y, ya)


def _kind(crs: Any) -> tuple[Optional[bool], Optional[str]]:
    """(geographic?, linear units) of a pyproj CRS; (None, None) without one."""
    if crs is None:
        return None, None
    if crs.is_geographic:
        return True, None
    units = None
    try:
        factor = crs.axis_info[0].unit_conversion_factor
        units = "metre" if factor == 1 else f"{factor} metre"
    except (IndexError, AttributeError):
        pass
    return False, units


def _preferred_chunks(reader: Any, level: int) -> dict:
    """The tiles' rows and columns (their sizes down and across), at level 0; at an
    overview level, one chunk a side (overviews are small)."""
    if level > 0:
        rows, cols = reader.overview_size(level)
        return {"y": rows, "x": cols}
    tiles = reader.tiles
    heights = tuple(t[2] for t in tiles if t[1] == 0)
    widths = tuple(t[3] for t in tiles if t[0] == 0)
    return {
        "y": heights if len(heights) > 1 else heights[0],
        "x": widths if len(widths) > 1 else widths[0],
    }


def open_reader(filename_or_obj: Any, max_cells: Optional[int] = None) -> Any:
    """An ``odetlap.Reader`` of a path, bytes or a binary file object."""
    if isinstance(filename_or_obj, (bytes, bytearray, memoryview)):
        data = bytes(filename_or_obj)
    elif hasattr(filename_or_obj, "read"):
        data = filename_or_obj.read()
    else:
        with open(os.fspath(filename_or_obj), "rb") as f:
            data = f.read()
    return _odetlap.Reader(data, max_cells)


def open_odetlap_dataset(
    filename_or_obj: Any,
    *,
    mask_and_scale: bool = True,
    decode_coords: Any = True,
    drop_variables: Optional[Iterable[str]] = None,
    overview_level: Optional[int] = None,
    max_cells: Optional[int] = None,
) -> xr.Dataset:
    """The dataset of an odetlap file (what ``engine="odetlap"`` opens)."""
    reader = open_reader(filename_or_obj, max_cells)
    level = 0 if overview_level is None else int(overview_level) + 1
    if level > reader.overview_count:
        raise ValueError(
            f"overview_level {overview_level}: the file has {reader.overview_count} "
            f"overview levels (0 to {reader.overview_count - 1})"
        )
    rows, cols = reader.overview_size(level)
    attrs: dict = {"AREA_OR_POINT": reader.area_or_point}
    encoding: dict = {
        "preferred_chunks": _preferred_chunks(reader, level),
        "dtype": np.dtype(reader.dtype),
    }
    if reader.nodata is not None:
        attrs["_FillValue"] = np.dtype(reader.dtype).type(reader.nodata)
    for key, value in reader.figures.items():
        if value is not None:
            attrs[f"odetlap_{key}"] = value
    coords: dict = {}
    gt = reader.geotransform
    wkt, cf, crs = _crs(reader)
    if gt is not None and level > 0:
        # An overview's cells are larger by the grid's size over the level's, as GDAL
        # gives an overview's transform.
        full_rows, full_cols = reader.shape
        sx, sy = full_cols / cols, full_rows / rows
        gt = (gt[0], gt[1] * sx, gt[2] * sy, gt[3], gt[4] * sx, gt[5] * sy)
    if gt is not None and gt[2] == 0 and gt[4] == 0:
        geographic, units = _kind(crs)
        coords["x"], coords["y"] = _axes(gt, rows, cols, geographic, units)
    if wkt is not None or gt is not None:
        ref = dict(cf)
        if wkt is not None:
            ref["spatial_ref"] = wkt
            ref["crs_wkt"] = wkt
        if gt is not None:
            ref["GeoTransform"] = " ".join(str(float(v)) for v in gt)
        coords["spatial_ref"] = xr.Variable((), np.int64(0), ref)
        attrs["grid_mapping"] = "spatial_ref"
    data = indexing.LazilyIndexedArray(OdetlapArray(reader, level))
    var = xr.Variable(("y", "x"), data, attrs, encoding)
    ds = xr.Dataset({VARIABLE: var}, coords=coords)
    ds = xr.decode_cf(ds, mask_and_scale=mask_and_scale, decode_coords=decode_coords)
    if drop_variables:
        ds = ds.drop_vars(list(drop_variables), errors="ignore")
    return ds


class OdetlapBackendEntrypoint(BackendEntrypoint):
    """``xr.open_dataset(path, engine="odetlap")``: see the module's documentation."""

    description = "Open odetlap (.odtl) terrain files: lazily, a tile at a time"
    url = "https://github.com/odetlap/odetlap"
    open_dataset_parameters = (
        "filename_or_obj",
        "mask_and_scale",
        "decode_coords",
        "drop_variables",
        "overview_level",
        "max_cells",
    )

    def open_dataset(self, filename_or_obj: Any, **kwargs: Any) -> xr.Dataset:
        # xarray passes only the parameters named above.
        return open_odetlap_dataset(filename_or_obj, **kwargs)

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        if isinstance(filename_or_obj, (bytes, bytearray, memoryview)):
            return bytes(filename_or_obj[:8]) == _MAGIC
        try:
            path = os.fspath(filename_or_obj)
        except TypeError:
            return False
        if str(path).lower().endswith(".odtl"):
            return True
        try:
            with open(path, "rb") as f:
                return f.read(8) == _MAGIC
        except OSError:
            return False
