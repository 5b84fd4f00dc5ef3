"""Speed against the peer codecs, in one process: ``python -m odetlap.bench DEM:BOUND ...``.

For each DEM and error bound it times ``odetlap.compress(max_error=BOUND, effort=L)`` at
every level asked and ``odetlap.decompress`` of its file, on ``--threads`` threads (and,
at the default level, on one thread), and in the same run the peers a DEM user would
pick instead: JPEG 2000 (OpenJPEG through imagecodecs, irreversible 9/7, at about the
bytes of odetlap's default-level file, its quality bisected; on as many threads) and
SZ3, SPERR and LERC at the same bound (their own max-error modes; one thread, as
imagecodecs runs them). Each time is the fastest of ``--repeat`` runs. The table is
printed as markdown and, with ``--csv``, written as CSV.

Needs numpy, imagecodecs and rasterio (``pip install "./crates/odetlap-py[bench]"``).
DEMs: anything rasterio opens (GeoTIFF, EHdr ``.bil``, ...), or SRTM ``.hgt``. Float
DEMs go to JPEG 2000 stretched to uint16 over their range (2 bytes of side information
not counted); integer ones as int16.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from functools import partial
from typing import Any, Callable, Optional

import numpy as np

import odetlap


def load(path: str) -> tuple[np.ndarray, Optional[float]]:
    """The DEM's first band and its nodata value."""
    if path.lower().endswith(".hgt"):
        raw = np.fromfile(path, ">i2")
        side = math.isqrt(raw.size)
        return raw.reshape(side, side).astype(np.int16), -32768.0
    import rasterio

    with rasterio.open(path) as r:
        return r.read(1), r.nodata


def fastest(f: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """The fastest of `repeat` runs of `f` (seconds) and its last result."""
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def errors(dem: np.ndarray, back: np.ndarray, valid: np.ndarray) -> tuple[float, float]:
    """RMS and max error of `back` against `dem` over the valid cells."""
    d = back.astype(np.float64)[valid] - dem.astype(np.float64)[valid]
    return float(np.sqrt(np.mean(d * d))), float(np.abs(d).max())


def jpeg2000(
    ic: Any, dem: np.ndarray, target: int, threads: int
) -> tuple[Callable[[], bytes], Callable[[bytes], np.ndarray]]:
    """Encoder and decoder of JPEG 2000 at the largest quality within `target` bytes."""
    if dem.dtype.kind == "f":
        lo, hi = float(np.nanmin(dem)), float(np.nanmax(dem))
        scale = 65535.0 / max(hi - lo, 1e-12)
        img = np.round((np.nan_to_num(dem, nan=lo) - lo) * scale).astype(np.uint16)

        def post(a: np.ndarray) -> np.ndarray:
            return a.astype(np.float64) / scale + lo
    else:
        img = dem.astype(np.int16)

        def post(a: np.ndarray) -> np.ndarray:
            return a

    def enc(q: float) -> bytes:
        return ic.jpeg2k_encode(
            img, level=q, codecformat="J2K", reversible=False, numthreads=threads
        )

    lo_q, hi_q = 20.0, 160.0
    for _ in range(28):
        mid = (lo_q + hi_q) / 2
        if len(enc(mid)) <= target:
            lo_q = mid
        else:
            hi_q = mid
    return (lambda: enc(lo_q)), (
        lambda b: post(ic.jpeg2k_decode(b, numthreads=threads))
    )


def peers_at_bound(
    ic: Any, dem: np.ndarray, bound: float
) -> dict[str, tuple[Callable[[], bytes], Callable[[bytes], np.ndarray]]]:
    """SZ3, SPERR and LERC at the max-error bound `bound`."""
    f64 = np.ascontiguousarray(np.nan_to_num(dem.astype(np.float64)))
    shape = f64.shape
    return {
        "SZ3": (
            lambda: ic.sz3_encode(f64, mode="abs", abs=bound),
            lambda b: ic.sz3_decode(b, shape, np.float64),
        ),
        "SPERR": (
            lambda: ic.sperr_encode(f64, bound, "pwe"),
            lambda b: ic.sperr_decode(b),
        ),
        "LERC": (
            lambda: ic.lerc_encode(dem, level=bound),
            lambda b: ic.lerc_decode(b),
        ),
    }


def measure(
    ic: Any, path: str, bound: float, levels: list[int], a: argparse.Namespace
) -> list[dict[str, Any]]:
    """The rows of one DEM within `bound`: odetlap at `levels`, then the peers."""
    dem, nodata = load(path)
    valid = ~np.isnan(dem) if dem.dtype.kind == "f" else np.ones(dem.shape, bool)
    if nodata is not None:
        valid &= dem != nodata
    name = os.path.basename(path)
    rows: list[dict[str, Any]] = []

    def timed(
        codec: str,
        threads: int,
        enc: Callable[[], bytes],
        dec: Callable[[bytes], np.ndarray],
    ) -> int:
        enc_s, data = fastest(enc, a.repeat)
        dec_s, back = fastest(partial(dec, data), a.repeat)
        rms, mx = errors(dem, back, valid)
        rows.append(
            {
                "dem": name,
                "cells": dem.size,
                "bound": bound,
                "codec": codec,
                "threads": threads,
                "bytes": len(data),
                "compress_s": enc_s,
                "decompress_s": dec_s,
                "rms": rms,
                "max": mx,
            }
        )
        print(
            f"{name} {bound:g} {codec} x{threads}: {len(data):,} B, "
            f"{enc_s:.3f} s / {dec_s:.4f} s, RMS {rms:.3g}, max {mx:.3g}",
            file=sys.stderr,
        )
        return len(data)

    target = 0
    for level in sorted(levels):
        for threads in [a.threads, 1] if level == a.default else [a.threads]:
            enc = partial(
                odetlap.compress,
                dem,
                max_error=bound,
                nodata=nodata,
                effort=level,
                threads=threads,
            )
            n = timed(
                f"odetlap L{level}",
                threads,
                enc,
                partial(decompress_on, threads=threads),
            )
            if level == a.default and threads == a.threads:
                target = n
    timed("JPEG 2000", a.threads, *jpeg2000(ic, dem, target, a.threads))
    for codec, (enc, dec) in peers_at_bound(ic, dem, bound).items():
        timed(codec, 1, enc, dec)
    return rows


def decompress_on(data: bytes, threads: int) -> np.ndarray:
    """`odetlap.decompress` on `threads` threads."""
    return odetlap.decompress(data, threads=threads)


def main(argv: Optional[list[str]] = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m odetlap.bench", description=__doc__.split("\n")[0]
    )
    p.add_argument(
        "cases", nargs="+", metavar="DEM:BOUND", help="a DEM and a max error"
    )
    p.add_argument("--levels", default="1,3,6,9", help="effort levels, comma-separated")
    p.add_argument(
        "--default", type=int, default=3, help="the level peers are matched to"
    )
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--csv", help="write the rows here too")
    a = p.parse_args(argv)
    import imagecodecs as ic

    levels = [int(x) for x in a.levels.split(",")]
    if a.default not in levels:
        levels.append(a.default)
    rows: list[dict[str, Any]] = []
    for case in a.cases:
        path, _, bound_text = case.rpartition(":")
        rows.extend(measure(ic, path, float(bound_text), levels, a))
    print(
        "| DEM | bound | codec | threads | bytes | compress s | decompress s | "
        "compress / JPEG 2000 | decompress / JPEG 2000 | RMS | max |"
    )
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        j2k = next(
            x
            for x in rows
            if x["dem"] == r["dem"]
            and x["bound"] == r["bound"]
            and x["codec"] == "JPEG 2000"
        )
        print(
            f"| {r['dem']} | {r['bound']:g} | {r['codec']} | {r['threads']} | "
            f"{r['bytes']:,} | {r['compress_s']:.3f} | {r['decompress_s']:.4f} | "
            f"{r['compress_s'] / j2k['compress_s']:.1f}x | "
            f"{r['decompress_s'] / j2k['decompress_s']:.1f}x | "
            f"{r['rms']:.3g} | {r['max']:.3g} |"
        )
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
