"""compress, decompress and info on numpy arrays: every dtype, voids, windows, errors."""

import numpy as np
import pytest

import odetlap
from conftest import terrain


def max_error(a, b, void):
    a, b = a.astype(float), b.astype(float)
    return float(np.abs(a - b)[~void].max())


@pytest.mark.parametrize("dtype", ["int16", "uint16", "int32", "float32", "float64"])
def test_every_dtype_round_trips_within_the_bound(dtype):
    dem = terrain().astype(dtype)
    data = odetlap.compress(dem, max_error=1.5)
    back = odetlap.decompress(data)
    assert back.dtype == dem.dtype and back.shape == dem.shape
    assert max_error(dem, back, np.zeros(dem.shape, bool)) <= 1.5
    assert len(data) < 2 * dem.size / 25  # over 25:1 against 2 bytes a cell


def test_int16_voids_come_back_as_nodata_and_float32_nans_as_nan():
    dem = terrain().astype(np.int16)
    dem[40:60, 30:90] = -32768
    data = odetlap.compress(dem, max_error=2, nodata=-32768)
    back = odetlap.decompress(data)
    void = dem == -32768
    assert np.array_equal(back == -32768, void)
    assert max_error(dem, back, void) <= 2
    assert odetlap.info(data)["nodata"] == -32768

    dem = terrain().astype(np.float32)
    dem[10:30, 100:140] = np.nan
    back = odetlap.decompress(odetlap.compress(dem, max_error=0.5))
    void = np.isnan(dem)
    assert np.array_equal(np.isnan(back), void)
    assert max_error(dem, back, void) <= 0.5


def test_a_float_nodata_value_comes_back_and_mixing_it_with_nan_is_refused():
    dem = terrain().astype(np.float32)
    dem[0:5, 0:5] = -9999.0
    back = odetlap.decompress(odetlap.compress(dem, max_error=1, nodata=-9999))
    assert np.array_equal(back == -9999.0, dem == -9999.0)
    dem[100, 100] = np.nan
    with pytest.raises(ValueError, match="NaN cells and cells of nodata"):
        odetlap.compress(dem, max_error=1, nodata=-9999)


def test_targets_and_methods():
    dem = terrain().astype(np.int16)
    default = odetlap.compress(dem)
    lo, hi = int(dem.min()), int(dem.max())
    assert max_error(dem, odetlap.decompress(default), np.zeros(dem.shape, bool)) <= 0.01 * (hi - lo)
    budget = odetlap.compress(dem, bytes=3000)
    assert len(budget) <= 3000
    rms = odetlap.compress(dem, max_rms=3.0)
    back = odetlap.decompress(rms).astype(float)
    assert np.sqrt(np.mean((back - dem) ** 2)) <= 3.0
    data = odetlap.compress(dem, max_error=2, method="lattice")
    assert odetlap.info(data)["method"] == "lattice"
    assert odetlap.info(data)["format_version"] == "1.0"
    assert max_error(dem, odetlap.decompress(data), np.zeros(dem.shape, bool)) <= 2
    # The research methods are not in the package: refused by name.
    for research in ["paper", "fitted"]:
        with pytest.raises(ValueError, match="research"):
            odetlap.compress(dem, method=research)


def test_the_same_bytes_for_any_thread_count():
    dem = terrain().astype(np.float32)
    one = odetlap.compress(dem, max_error=0.7, threads=1)
    assert one == odetlap.compress(dem, max_error=0.7, threads=2)
    assert one == odetlap.compress(dem, max_error=0.7)


def test_window_and_out():
    dem = terrain(260, 300).astype(np.int16)
    data = odetlap.compress(dem, max_error=1)
    whole = odetlap.decompress(data)
    part = odetlap.decompress(data, window=(17, 40, 100, 120))
    assert np.array_equal(part, whole[17:117, 40:160])
    out = np.empty_like(dem)
    assert odetlap.decompress(data, out=out) is out
    assert np.array_equal(out, whole)
    with pytest.raises(ValueError):
        odetlap.decompress(data, window=(250, 0, 20, 10))
    with pytest.raises(TypeError):
        odetlap.decompress(data, out=np.empty(dem.shape, np.float32))
    with pytest.raises(ValueError):
        odetlap.decompress(data, out=np.empty((3, 3), np.int16))


def test_info_tells_shape_dtype_method_and_sections():
    dem = terrain().astype(np.float32)
    data = odetlap.compress(dem, max_error=0.5)
    i = odetlap.info(data)
    assert i["shape"] == dem.shape and i["dtype"] == "float32"
    assert i["method"] == "lattice" and i["bytes"] == len(data)
    assert i["format_version"] == "1.0" and "correction" in i["layers"]
    assert i["encoder"] == f"odetlap {odetlap.__version__}"
    assert sum(i["sections"].values()) < len(data)
    assert i["lattice"] and all(step > 0 for _, _, step in i["lattice"])
    # The bound asked and the errors measured, the largest as decompress gives it.
    back = odetlap.decompress(data)
    worst = float(np.abs(back.astype(np.float64) - dem).max())
    rms = float(np.sqrt(np.mean((back.astype(np.float64) - dem) ** 2)))
    assert i["max_error_asked"] == 0.5 and i["max_rms_asked"] is None
    assert worst <= i["max_error"] <= 0.5 and i["max_error"] - worst < 1e-6
    assert abs(i["rms"] - rms) <= 1e-6 * max(rms, 1e-3)
    # Under a byte budget the size is what was asked: nothing else is stored.
    j = odetlap.info(odetlap.compress(dem, bytes=len(data)))
    assert j["max_error_asked"] is None and j["max_error"] is None and j["rms"] is None


def test_bad_arguments_are_value_or_type_errors():
    dem = terrain().astype(np.int16)
    for kwargs in [
        {"max_error": -1},
        {"max_error": float("nan")},
        {"bytes": 0},
        {"max_rms": float("inf")},
        {"method": "wavelet"},
        {"method": "paper", "max_error": 2},
        {"method": "fitted"},
        {"threads": 0},
        {"nodata": 1e9},
        {"max_rms": 2, "bytes": 900},
    ]:
        with pytest.raises(ValueError):
            odetlap.compress(dem, **kwargs)
    with pytest.raises(TypeError):
        odetlap.compress(dem.astype(np.int8))
    with pytest.raises(TypeError):
        odetlap.compress(np.zeros((4, 5, 6), np.float32))
    with pytest.raises(ValueError):
        odetlap.compress(np.full((20, 20), np.nan))
    with pytest.raises(ValueError):
        odetlap.compress(np.array([[1.0, np.inf], [2.0, 3.0]] * 8))


def test_damaged_data_is_a_decode_error():
    data = bytearray(odetlap.compress(terrain().astype(np.int16), max_error=2))
    assert issubclass(odetlap.DecodeError, ValueError)
    for bad in [b"", b"not odetlap", bytes(data[: len(data) // 2])]:
        with pytest.raises(odetlap.DecodeError):
            odetlap.decompress(bad)
        with pytest.raises(odetlap.DecodeError):
            odetlap.info(bad)
    data[len(data) // 2] ^= 0x20
    with pytest.raises(odetlap.DecodeError):
        odetlap.decompress(bytes(data))


def test_the_gil_is_released_while_compressing():
    # While a thread compresses, this one keeps running Python: it counts. Were the GIL
    # held, the count would stop for the whole compression (a few tenths of a second).
    import threading

    dem = terrain(300, 300).astype(np.float32)
    result = []
    worker = threading.Thread(target=lambda: result.append(odetlap.compress(dem, max_error=0.5)))
    count = 0
    worker.start()
    while worker.is_alive():
        count += 1
    worker.join()
    assert result and odetlap.decompress(result[0]).shape == dem.shape
    assert count > 100_000, count


def test_the_cell_limit_is_the_callers_and_an_unexpected_grid_is_refused():
    dem = terrain(60, 70).astype(np.int16)
    data = odetlap.compress(dem, max_error=2)
    with pytest.raises(odetlap.DecodeError, match="max_cells"):
        odetlap.decompress(data, max_cells=60 * 70 - 1)
    assert np.array_equal(
        odetlap.decompress(data, max_cells=60 * 70), odetlap.decompress(data)
    )
    assert np.array_equal(
        odetlap.decompress(data, threads=1), odetlap.decompress(data, threads=2)
    )
    assert odetlap.decompress(data, shape=(60, 70), dtype="int16").shape == (60, 70)
    with pytest.raises(odetlap.DecodeError, match="60x70 grid where 70x60"):
        odetlap.decompress(data, shape=(70, 60))
    with pytest.raises(odetlap.DecodeError, match="int16 where float32"):
        odetlap.decompress(data, dtype="float32")


def test_tags_are_kept_in_the_stream():
    dem = terrain().astype(np.int16)
    tags = {"source": "synthetic", "datum": "EGM96 ✓"}
    data = odetlap.compress(dem, max_error=2, tags=tags)
    i = odetlap.info(data)
    assert i["tags"] == tags and list(i["tags"]) == list(tags)
    assert odetlap.info(odetlap.compress(dem, max_error=2))["tags"] == {}
    budget = odetlap.compress(dem, bytes=1500, tags=tags)
    assert len(budget) <= 1500 and odetlap.info(budget)["tags"] == tags
    for bad in [{"": "x"}, {"k": 3}]:
        with pytest.raises((ValueError, TypeError)):
            odetlap.compress(dem, tags=bad)


def test_effort_levels_meet_the_bound_and_are_recorded():
    dem = terrain().astype(np.int16)
    for level in (1, 3, 9):
        data = odetlap.compress(dem, max_error=2, effort=level)
        assert odetlap.info(data)["effort"] == level
        back = odetlap.decompress(data, threads=1)
        assert np.abs(back.astype(int) - dem).max() <= 2
        assert np.array_equal(back, odetlap.decompress(data, threads=2))
    assert odetlap.info(odetlap.compress(dem, max_error=2))["effort"] == 3
    for bad in (0, 10):
        with pytest.raises(ValueError, match="effort"):
            odetlap.compress(dem, max_error=2, effort=bad)
