"""The xarray backend (`engine="odetlap"`) and `odetlap.Reader`: values, coordinates and
CRS as rioxarray gives them for the decoded GeoTIFF (corpus DEMs, with the CLI), lazy
reads that decode only the tiles a selection reaches, overview levels, voids as NaN or as
_FillValue, pickling for dask workers."""

import pickle
import subprocess
import sys

import numpy as np
import pytest

from conftest import terrain

xr = pytest.importorskip("xarray")
import odetlap  # noqa: E402
import odetlap.xarray as ox  # noqa: E402


@pytest.fixture
def readers(monkeypatch):
    """Every Reader the backend opens, in order (to count the tiles each decoded)."""
    opened = []
    real = ox.open_reader

    def spy(*args, **kwargs):
        r = real(*args, **kwargs)
        opened.append(r)
        return r

    monkeypatch.setattr(ox, "open_reader", spy)
    return opened


def tiled(tmp_path, nodata=False):
    """A 1300x300 int16 terrain of two tiles (rows 0-649, 650-1299), written to a file;
    with `nodata`, a block of voids of -9999."""
    z = np.round(terrain(1300, 300)).astype(np.int16)
    kwargs = {}
    if nodata:
        z[40:60, 100:130] = -9999
        kwargs["nodata"] = -9999
    path = tmp_path / "t.odtl"
    path.write_bytes(odetlap.compress(z, max_error=2, **kwargs))
    return path


def test_the_engine_is_registered_and_recognises_files_by_name_and_magic(tmp_path):
    assert "odetlap" in xr.backends.list_engines()
    path = tiled(tmp_path)
    entry = ox.OdetlapBackendEntrypoint()
    other = tmp_path / "renamed.bin"
    other.write_bytes(path.read_bytes())
    assert entry.guess_can_open(path) and entry.guess_can_open(other)
    assert entry.guess_can_open(path.read_bytes())
    text = tmp_path / "x.txt"
    text.write_text("not a DEM")
    assert not entry.guess_can_open(text) and not entry.guess_can_open(b"GIF89a..")
    # Found without naming the engine.
    assert xr.open_dataset(other)["elevation"].shape == (1300, 300)


def test_values_equal_decompress_lazily_a_tile_a_chunk(tmp_path, readers):
    path = tiled(tmp_path)
    whole = odetlap.decompress(path.read_bytes())
    ds = xr.open_dataset(path, engine="odetlap", chunks={})
    reader = readers[-1]
    assert reader.tiles == [(0, 0, 650, 300), (650, 0, 650, 300)]
    da = ds["elevation"]
    assert da.dims == ("y", "x") and da.dtype == np.int16
    assert da.chunks == ((650, 650), (300,))
    assert reader.tiles_solved == 0  # opening decodes nothing
    part = da.isel(y=slice(700, 740), x=slice(10, 50)).values
    assert np.array_equal(part, whole[700:740, 10:50])
    assert reader.tiles_solved == 1  # the second tile alone
    assert np.array_equal(da.values, whole)
    assert reader.tiles_solved == 2
    # The dask graph pickles (as the file's bytes): a process or distributed worker
    # computes it on its own reader.
    again = pickle.loads(pickle.dumps(da.data[600:700, :]))
    assert np.array_equal(again.compute(), whole[600:700, :])
    # No coordinates without georeferencing; the encoder's figures as attributes.
    assert "x" not in ds.coords and "spatial_ref" not in ds.coords
    assert da.attrs["odetlap_max_error_asked"] == 2.0 and da.attrs["odetlap_max_error"] <= 2.0


def test_steps_reversals_points_and_empty_selections_without_dask(tmp_path):
    path = tiled(tmp_path)
    whole = odetlap.decompress(path.read_bytes())
    da = xr.open_dataarray(path, engine="odetlap")
    assert da.name == "elevation"
    assert np.array_equal(da[::-97, 5::40].values, whole[::-97, 5::40])
    assert np.array_equal(da[1299, 3:9].values, whole[1299, 3:9])
    assert int(da[-1, -1]) == whole[-1, -1]
    assert da[5:5, :].shape == (0, 300)
    idx = [3, 900, 640]
    assert np.array_equal(da.isel(y=idx, x=[7, 2]).values, whole[np.ix_(idx, [7, 2])])


def test_voids_are_nan_or_the_fill_value(tmp_path):
    path = tiled(tmp_path, nodata=True)
    masked = xr.open_dataarray(path, engine="odetlap")
    assert masked.dtype == np.float32 and masked.encoding["_FillValue"] == -9999
    assert int(masked.isnull().sum()) == 20 * 30
    raw = xr.open_dataarray(path, engine="odetlap", mask_and_scale=False)
    assert raw.dtype == np.int16 and raw.attrs["_FillValue"] == -9999
    assert int((raw == -9999).sum()) == 20 * 30
    back = odetlap.decompress(path.read_bytes())
    assert np.array_equal(raw.values, back)
    assert np.array_equal(np.isnan(masked.values), back == -9999)


def test_overview_levels_are_the_reader_s(tmp_path):
    path = tiled(tmp_path)
    r = odetlap.Reader(path.read_bytes())
    # 1300 -> 650 -> 325 -> 163 (at most 256): three levels; rioxarray counts from 0.
    assert r.overview_count == 3 and r.overview_size(3) == (163, 38)
    ov = xr.open_dataarray(path, engine="odetlap", overview_level=2)
    assert ov.shape == (163, 38)
    assert np.array_equal(ov.values, r.read(level=3))
    # Lazily too, a chunk for the level; nothing of the grid's tiles solved (the
    # terrain has a detail layer: its overview comes from the lattice and that layer).
    r2 = odetlap.Reader(path.read_bytes())
    lazy = xr.open_dataarray(path, engine="odetlap", overview_level=0, chunks={})
    assert lazy.shape == r2.overview_size(1) == (650, 150) and lazy.chunks == ((650,), (150,))
    assert np.array_equal(lazy[10:20, 5:9].values, r2.read((10, 5, 10, 4), level=1))
    assert r.tiles_solved == 0 and "detail" in odetlap.info(path.read_bytes())["layers"]
    with pytest.raises(ValueError, match="overview_level 3: the file has 3"):
        xr.open_dataset(path, engine="odetlap", overview_level=3)


def test_reader_windows_errors_and_pickling(tmp_path):
    data = tiled(tmp_path).read_bytes()
    r = odetlap.Reader(data, cache_bytes=0)
    whole = odetlap.decompress(data)
    assert (r.shape, r.dtype, r.nodata, r.geotransform, r.epsg) == (
        (1300, 300),
        "int16",
        None,
        None,
        None,
    )
    assert r.georef_geotiff() is None and r.area_or_point == "Area"
    assert r.tiles_meeting((640, 0, 20, 5)) == [0, 1]
    out = np.empty((20, 5), np.int16)
    assert r.read((640, 0, 20, 5), out=out) is out
    assert np.array_equal(out, whole[640:660, :5])
    assert r.tiles_solved == 2
    r.read((641, 0, 20, 5))
    assert r.tiles_solved == 4  # no cache: solved again
    with pytest.raises(ValueError):
        r.read((1290, 0, 20, 5))
    with pytest.raises(ValueError):
        r.read((0, 0, 10, 10), level=4)
    again = pickle.loads(pickle.dumps(r))
    assert again.tiles_solved == 0 and np.array_equal(again.read(), whole)
    with pytest.raises(odetlap.DecodeError):
        odetlap.Reader(data[:-3])
    with pytest.raises(odetlap.DecodeError, match="max_cells"):
        odetlap.Reader(data, max_cells=1000)


# The corpus: what rioxarray gives for the GeoTIFF the CLI decodes the file to.


@pytest.mark.parametrize(
    "name",
    [
        "large/gebco2023_kyrgyz_west.tif",  # 6 tiles, int16, geographic
        "voids/N22W160.tif",  # voids (nodata -32768)
        "float/lidar_dem_1m.tif",  # float32, UTM
        "native/N44W072.hgt",  # PixelIsPoint
    ],
)
def test_equals_rioxarray_of_the_decoded_geotiff(cli, data_dir, tmp_path, readers, name):
    rioxarray = pytest.importorskip("rioxarray")
    odtl, tif = tmp_path / "x.odtl", tmp_path / "x.tif"
    subprocess.run(
        [str(cli), "compress", str(data_dir / name), "-o", str(odtl), "--max-error", "20", "-q"],
        check=True,
    )
    subprocess.run([str(cli), "decompress", str(odtl), "-o", str(tif), "-q"], check=True)
    for masked in (True, False):
        ref = rioxarray.open_rasterio(tif, masked=masked).squeeze("band", drop=True)
        ds = xr.open_dataset(odtl, engine="odetlap", chunks={}, mask_and_scale=masked)
        da = ds["elevation"]
        assert da.shape == ref.shape
        assert np.array_equal(da.values, ref.values, equal_nan=True)
        assert np.array_equal(da["x"].values, ref["x"].values)
        assert np.array_equal(da["y"].values, ref["y"].values)
        assert da.rio.crs == ref.rio.crs and da.rio.crs is not None
        assert ds["spatial_ref"].attrs["crs_wkt"] == ref["spatial_ref"].attrs["crs_wkt"]
        assert ds["spatial_ref"].attrs["GeoTransform"] == ref["spatial_ref"].attrs["GeoTransform"]
        assert da.rio.transform() == ref.rio.transform()
        assert da.attrs["AREA_OR_POINT"] == ref.attrs["AREA_OR_POINT"]
        if not masked and "_FillValue" in ref.attrs:
            assert da.attrs["_FillValue"] == ref.attrs["_FillValue"]
        if masked:
            assert da.rio.nodata == ref.rio.nodata or (
                np.isnan(da.rio.nodata) and np.isnan(ref.rio.nodata)
            )
    if name.startswith("large"):
        # A 256x256 window across four tiles decodes those four alone.
        ds = xr.open_dataset(odtl, engine="odetlap", chunks={})
        reader = readers[-1]
        window = ds["elevation"].isel(y=slice(1000, 1256), x=slice(700, 956))
        assert reader.tiles_solved == 0
        ref = rioxarray.open_rasterio(tif).squeeze("band", drop=True)
        assert np.array_equal(window.values, ref.values[1000:1256, 700:956])
        assert reader.tiles_solved == len(reader.tiles_meeting((1000, 700, 256, 256))) == 4


def test_without_rasterio_the_crs_comes_from_the_epsg_code(cli, data_dir, tmp_path, monkeypatch):
    pytest.importorskip("pyproj")
    rioxarray = pytest.importorskip("rioxarray")
    odtl, tif = tmp_path / "x.odtl", tmp_path / "x.tif"
    src = data_dir / "float" / "lidar_dem_1m.tif"
    subprocess.run([str(cli), "compress", str(src), "-o", str(odtl), "-q"], check=True)
    subprocess.run([str(cli), "decompress", str(odtl), "-o", str(tif), "-q"], check=True)
    ref = rioxarray.open_rasterio(tif).squeeze("band", drop=True)
    monkeypatch.setitem(sys.modules, "rasterio", None)
    monkeypatch.setitem(sys.modules, "rasterio.io", None)
    ds = xr.open_dataset(odtl, engine="odetlap")
    assert ds["elevation"].rio.crs == ref.rio.crs and ref.rio.crs.to_epsg() == 26915
    assert ds["x"].attrs["units"] == "metre"
