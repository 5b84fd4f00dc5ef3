"""The CLI's files as GDAL reads them (rasterio): DEMs in the formats odetlap reads but
does not write come back as GeoTIFFs with the source's CRS, geotransform and nodata, and
`decompress --cog` writes GDAL's Cloud-Optimized GeoTIFF layout. Needs the shared DEM
corpus (ODETLAP_DATA) and the CLI binary (ODETLAP_CLI, or target/debug/odetlap, which
`cargo test --workspace` builds); skipped, and says so, without them."""

import subprocess

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")



def run(cli, *args):
    subprocess.run([str(cli), *map(str, args)], check=True, capture_output=True)


@pytest.mark.parametrize(
    "name,bound",
    [("n44w072.dt1", 5), ("tujunga_subset_utm11.dem", 5), ("gabilan_lidar_1m.bil", 0.1)],
)
def test_read_only_formats_decompress_to_geotiffs_gdal_reads_as_the_source(
    cli, data_dir, tmp_path, name, bound
):
    src_path = data_dir / "native" / name
    odtl, out = tmp_path / "x.odtl", tmp_path / "x.tif"
    run(cli, "compress", src_path, "-o", odtl, "--max-error", bound, "-q")
    run(cli, "decompress", odtl, "-o", out, "-q")
    with rasterio.open(src_path) as src, rasterio.open(out) as dst:
        assert dst.crs == src.crs and dst.crs.to_epsg() == src.crs.to_epsg()
        assert dst.transform.almost_equals(src.transform, precision=1e-9)
        assert (dst.width, dst.height, dst.nodata, dst.dtypes) == (
            src.width,
            src.height,
            src.nodata,
            src.dtypes,
        )
        a, b = src.read(1, masked=True), dst.read(1, masked=True)
        assert (a.mask == b.mask).all()
        assert float(np.abs(a.astype(float) - b.astype(float)).max()) <= bound
        assert dst.tags().get("AREA_OR_POINT") == src.tags().get("AREA_OR_POINT", "Area")


def first_block_offset(ds):
    rows, cols = ds.block_shapes[0]
    for y in range(-(-ds.height // rows)):
        for x in range(-(-ds.width // cols)):
            o = ds.get_tag_item(f"BLOCK_OFFSET_{x}_{y}", "TIFF", bidx=1)
            if o:
                return int(o)
    return 0


def cog_layout_errors(path):
    """The checks of GDAL's validate_cloud_optimized_geotiff.py, through rasterio."""
    errors = []
    with rasterio.open(path) as ds:
        overviews = ds.overviews(1)
        levels = [(ds.width, ds.height, ds.block_shapes[0])]
        ifds = [int(ds.get_tag_item("IFD_OFFSET", "TIFF", bidx=1))]
        data = [first_block_offset(ds)]
    if (levels[0][0] > 512 or levels[0][1] > 512) and not overviews:
        errors.append("no overviews on a grid over 512 cells")
    for i in range(len(overviews)):
        with rasterio.open(path, OVERVIEW_LEVEL=i) as o:
            levels.append((o.width, o.height, o.block_shapes[0]))
            ifds.append(int(o.get_tag_item("IFD_OFFSET", "TIFF", bidx=1)))
            data.append(first_block_offset(o))
    for k, (w, h, block) in enumerate(levels):
        if block[1] == w and w > 1024:
            errors.append(f"level {k} is not tiled")
        if k and (w > levels[k - 1][0] or h > levels[k - 1][1]):
            errors.append(f"level {k} is larger than level {k - 1}")
    with open(path, "rb") as f:
        head = f.read(1024).decode("latin1")
    expected = 8
    line = "GDAL_STRUCTURAL_METADATA_SIZE=000000 bytes\n"
    if head[8:].startswith(line[:30]):
        size = int(head[38:44])
        expected += len(line) + size
        expected += expected % 2
    if ifds[0] != expected:
        errors.append(f"the main IFD is at {ifds[0]}, not {expected}")
    errors += [f"IFD {k} before IFD {k - 1}" for k in range(1, len(ifds)) if ifds[k] < ifds[k - 1]]
    if data[-1] and data[-1] < ifds[-1]:
        errors.append("the smallest level's tiles before its IFD")
    errors += [
        f"level {k} tiles before level {k + 1}'s"
        for k in range(len(data) - 1)
        if data[k] and data[k] < data[k + 1]
    ]
    return errors


def test_cog_from_gebco_has_gdals_cog_layout(cli, data_dir, tmp_path):
    src_path = data_dir / "large" / "gebco2023_kyrgyz_west.tif"
    odtl, cog, plain = tmp_path / "g.odtl", tmp_path / "g.cog.tif", tmp_path / "g.tif"
    run(cli, "compress", src_path, "-o", odtl, "--max-error", 50, "-q")
    run(cli, "decompress", odtl, "-o", cog, "--cog", "-q")
    run(cli, "decompress", odtl, "-o", plain, "-q")
    assert cog_layout_errors(cog) == []
    with rasterio.open(cog) as c, rasterio.open(plain) as p, rasterio.open(src_path) as s:
        # GDAL recognises the layout, tiles and overviews.
        assert c.tags(ns="IMAGE_STRUCTURE").get("LAYOUT") == "COG"
        assert c.block_shapes[0] == (256, 256)
        assert c.overviews(1) == [2, 4, 8, 16]
        assert c.compression.name.lower() == "deflate"
        assert (c.crs, c.transform, c.nodata) == (s.crs, s.transform, s.nodata)
        assert np.array_equal(c.read(1), p.read(1))
        # The first overview averages 2x2 blocks.
        full = c.read(1).astype(float)
        with rasterio.open(cog, OVERVIEW_LEVEL=0) as o:
            ov = o.read(1).astype(float)
        h, w = full.shape
        pad = np.full((ov.shape[0] * 2, ov.shape[1] * 2), np.nan)
        pad[:h, :w] = full
        mean = np.nanmean(pad.reshape(ov.shape[0], 2, ov.shape[1], 2), axis=(1, 3))
        assert float(np.abs(ov - np.round(mean)).max()) <= 1.0


def test_no_options_give_the_cli_s_file(cli, tmp_path):
    """The same grid with no options: the same bytes from Python and the command line
    (and so from Rust's two tiers, which the CLI's tests compare)."""
    import warnings

    import odetlap

    y, x = np.mgrid[0:70, 0:90]
    a = (300 + 40 * np.sin(y / 9) * np.cos(x / 13) + (y * x % 7) * 0.1).astype(np.float64)
    tif, odtl = tmp_path / "a.tif", tmp_path / "a.odtl"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # not georeferenced, on purpose
        with rasterio.open(tif, "w", driver="GTiff", height=70, width=90, count=1,
                           dtype="float64") as dst:
            dst.write(a, 1)
    run(cli, "compress", tif, "-o", odtl, "-q")
    assert odetlap.compress(a) == odtl.read_bytes()
    assert odetlap.info(odtl.read_bytes())["method"] == "lattice"
