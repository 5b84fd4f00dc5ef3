"""The second decoder, `spec/decode.py` (numpy only, from `docs/format.md`), gives the
grids the Rust decoder gives: on every golden file and on files the package writes.

Conformance as `docs/format.md` states it (*Conformance*): NaN exactly where the voids
are; integer and float32 grids identical; float64 grids within 2^-40·(1 + M) of the
reference, M the largest magnitude of its values.
"""

import pathlib
import subprocess
import sys

import numpy as np
import pytest

import odetlap
from conftest import terrain

ROOT = pathlib.Path(__file__).resolve().parents[3]
SPEC = ROOT / "spec" / "decode.py"
GOLDEN = ROOT / "crates" / "odetlap" / "tests" / "golden"


def spec_decode(path: pathlib.Path, tmp_path: pathlib.Path) -> np.ndarray:
    out = tmp_path / (path.stem + ".npy")
    r = subprocess.run(
        [sys.executable, str(SPEC), str(path), str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr
    return np.load(out)


def assert_conforms(spec: np.ndarray, ref: np.ndarray, dtype: str, what: str) -> None:
    assert spec.shape == ref.shape, what
    assert spec.dtype == np.float64
    assert np.array_equal(np.isnan(spec), np.isnan(ref)), f"{what}: voids differ"
    valid = ~np.isnan(ref)
    if dtype == "float64":
        tol = 2.0**-40 * (1.0 + float(np.abs(ref[valid]).max(initial=0.0)))
        worst = float(np.abs(spec[valid] - ref[valid]).max(initial=0.0))
        assert worst <= tol, f"{what}: {worst} past {tol}"
    else:
        differ = int(np.sum(spec[valid] != ref[valid]))
        assert differ == 0, f"{what}: {differ} cells differ"


def reference(data: bytes) -> np.ndarray:
    """The Rust decoder's grid as float64, NaN for voids."""
    i = odetlap.info(data)
    a = odetlap.decompress(data).astype(np.float64)
    if i["nodata"] is not None:
        a[a == i["nodata"]] = np.nan
    return a


@pytest.mark.parametrize("name", sorted(p.stem for p in GOLDEN.glob("*.odtl")))
def test_every_golden_file_decodes_to_its_values(name, tmp_path):
    path = GOLDEN / f"{name}.odtl"
    want = np.loadtxt(GOLDEN / f"{name}.txt")
    got = spec_decode(path, tmp_path)
    dtype = odetlap.info(path.read_bytes())["dtype"]
    assert_conforms(got, want.reshape(got.shape), dtype, name)


def written_cases():
    """(label, array, compress keywords): what the package writes."""
    dem = terrain(150, 170)
    voids = dem.astype(np.int16)
    voids[20:45, 30:70] = -32768
    rough = (terrain(90, 100) + np.random.default_rng(5).normal(0, 30, (90, 100))).astype(np.int32)
    nan = dem.copy()
    nan[100:120, 10:160] = np.nan
    return [
        ("int16 voids within 1", voids, dict(max_error=1, nodata=-32768)),
        ("int16 voids under 3000 bytes", voids, dict(bytes=3000, nodata=-32768)),
        ("int16 by default", dem.astype(np.int16), {}),
        ("uint16 within 2", (dem + 100).astype(np.uint16), dict(max_error=2)),
        ("int32 rough within 5", rough, dict(max_error=5)),
        ("float32 within 0.05", dem.astype(np.float32), dict(max_error=0.05)),
        ("float64 NaN voids RMS 0.5", nan, dict(max_rms=0.5)),
        ("tiled int16 within 4", terrain(1100, 90).astype(np.int16), dict(max_error=4)),
    ]


@pytest.mark.parametrize("label,array,kw", written_cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_files_the_package_writes_decode_alike(label, array, kw, tmp_path):
    data = odetlap.compress(array, **kw)
    path = tmp_path / "f.odtl"
    path.write_bytes(data)
    assert_conforms(spec_decode(path, tmp_path), reference(data), str(array.dtype), label)


@pytest.mark.parametrize(
    "name,kw",
    [
        ("tiles400/hill1.tif", dict(bytes=2750)),
        ("tiles400/mtn3.tif", {}),
        ("tiles400/mtn1.tif", dict(max_error=1)),
        ("tiles400/hill3.tif", dict(max_error=20)),
        ("float/lidar_dem_1m.tif", dict(max_error=0.1)),
        ("float/topobathy_pnw.tif", dict(max_error=5)),
    ],
)
def test_corpus_dems_decode_alike(name, kw, data_dir, tmp_path):
    rasterio = pytest.importorskip("rasterio")
    with rasterio.open(data_dir / name) as src:
        a = src.read(1)
        nodata = src.nodata
    if nodata is not None:
        kw = dict(kw, nodata=nodata)
    data = odetlap.compress(a, **kw)
    path = tmp_path / "f.odtl"
    path.write_bytes(data)
    assert_conforms(spec_decode(path, tmp_path), reference(data), str(a.dtype), name)
