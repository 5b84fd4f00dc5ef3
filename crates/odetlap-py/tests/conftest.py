import os
import pathlib

import numpy as np
import pytest


def terrain(rows=150, cols=170, seed=3):
    """A smooth synthetic terrain with ridges, in metres (float64)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:rows, 0:cols].astype(float)
    z = 600 + 150 * np.sin(x / 19) * np.cos(y / 27) + 60 * np.sin((x + y) / 9)
    return z + rng.normal(0, 0.5, size=z.shape)


@pytest.fixture
def data_dir():
    """The shared DEM corpus (ODETLAP_DATA); the test is skipped, and says so, without it."""
    d = os.environ.get("ODETLAP_DATA")
    if not d or not pathlib.Path(d).is_dir():
        pytest.skip("SKIPPED: ODETLAP_DATA does not name the shared DEM corpus")
    return pathlib.Path(d)


@pytest.fixture
def cli():
    """The CLI binary (ODETLAP_CLI, or target/debug/odetlap, which `cargo test --workspace`
    builds); the test is skipped, and says so, without it."""
    root = pathlib.Path(__file__).resolve().parents[3]
    exe = pathlib.Path(os.environ.get("ODETLAP_CLI", root / "target" / "debug" / "odetlap"))
    if not exe.is_file():
        pytest.skip(f"SKIPPED: no odetlap binary at {exe} (build it, or set ODETLAP_CLI)")
    return exe
