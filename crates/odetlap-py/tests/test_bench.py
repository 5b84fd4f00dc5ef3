"""`python -m odetlap.bench`: every codec timed in one process, the bounds kept."""

import csv

import numpy as np
import pytest

from conftest import terrain

pytest.importorskip("imagecodecs")


def test_the_bench_times_every_level_and_peer_within_the_bound(tmp_path):
    from odetlap import bench

    dem = terrain()[:121, :121].astype(">i2")
    path = tmp_path / "N00E000.hgt"
    dem.tofile(path)
    out = tmp_path / "speed.csv"
    assert (
        bench.main([f"{path}:4", "--levels", "1,3", "--repeat", "1", "--csv", str(out)])
        == 0
    )
    rows = list(csv.DictReader(open(out)))
    codecs = [(r["codec"], r["threads"]) for r in rows]
    assert codecs == [
        ("odetlap L1", "2"),
        ("odetlap L3", "2"),
        ("odetlap L3", "1"),
        ("JPEG 2000", "2"),
        ("SZ3", "1"),
        ("SPERR", "1"),
        ("LERC", "1"),
    ]
    for r in rows:
        assert int(r["bytes"]) > 0 and float(r["compress_s"]) > 0, r
        if r["codec"] != "JPEG 2000":
            assert float(r["max"]) <= 4 + 1e-9, r
    # JPEG 2000 is matched to the default level's bytes.
    j2k = next(r for r in rows if r["codec"] == "JPEG 2000")
    assert int(j2k["bytes"]) <= int(rows[1]["bytes"])
    assert np.isfinite(float(j2k["rms"]))
