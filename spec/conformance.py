#!/usr/bin/env python3
"""The second decoder against the Rust decoder on the shared DEM corpus: every DEM under
the default, --bytes 2750, --max-error 1 and --max-error 20, compressed by the CLI,
decoded by `odetlap.decompress` and by `spec/decode.py`, held to docs/format.md's
*Conformance*. One line a file; exit 1 if any fails.

    ODETLAP_DATA=../shared/data ODETLAP_CLI=target/release/odetlap \\
        python3 spec/conformance.py      # needs numpy and the odetlap package

About 20 minutes on 2 cores (the 4.4-megacell GEBCO grid within 1 m: 3 minutes).
"""

import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

import odetlap

DATA = pathlib.Path(os.environ.get("ODETLAP_DATA", "../shared/data"))
CLI = os.environ.get("ODETLAP_CLI", "target/release/odetlap")
SPEC = pathlib.Path(__file__).resolve().parent / "decode.py"
FILES = [
    "tiles400/hill1.tif", "tiles400/hill2.tif", "tiles400/hill3.tif", "tiles400/mtn1.tif",
    "tiles400/mtn2.tif", "tiles400/mtn3.tif", "voids/N22W160.tif", "native/N44W072.hgt",
    "native/n44w072.dt1", "native/srtmgl3_boulder_co.asc", "native/gabilan_lidar_1m.bil",
    "native/tujunga_subset_utm11.dem", "float/lidar_dem_1m.tif", "float/topobathy_pnw.tif",
    "large/gebco2023_kyrgyz_west.tif",
]
TARGETS = [[], ["--bytes", "2750"], ["--max-error", "1"], ["--max-error", "20"]]


def main() -> int:
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        odtl, npy = pathlib.Path(tmp, "f.odtl"), pathlib.Path(tmp, "f.npy")
        for f in FILES:
            for t in TARGETS:
                subprocess.run([CLI, "compress", str(DATA / f), "-o", str(odtl), "--force",
                                "-q", *t], check=True)
                data = odtl.read_bytes()
                info = odetlap.info(data)
                ref = odetlap.decompress(data).astype(np.float64)
                if info["nodata"] is not None:
                    ref[ref == info["nodata"]] = np.nan
                t0 = time.time()
                subprocess.run([sys.executable, str(SPEC), str(odtl), str(npy)], check=True)
                seconds = time.time() - t0
                got = np.load(npy)
                valid = ~np.isnan(ref)
                voids = np.array_equal(np.isnan(got), np.isnan(ref))
                differ = int((got[valid] != ref[valid]).sum())
                worst = float(np.abs(got[valid] - ref[valid]).max(initial=0.0))
                tol = 2.0**-40 * (1.0 + float(np.abs(ref[valid]).max(initial=0.0)))
                ok = voids and (differ == 0 or (info["dtype"] == "float64" and worst <= tol))
                failed += not ok
                print(f"{f:36s} {' '.join(t) or 'default':15s} {info['dtype']:8s} "
                      f"{len(data):9d} B  differ {differ}  max {worst:.3g}  "
                      f"{seconds:6.1f} s  {'ok' if ok else 'FAILED'}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
