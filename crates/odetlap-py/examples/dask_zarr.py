"""A DEM to a zarr store through a Dask cluster, one odetlap stream a chunk, and back.

    python examples/dask_zarr.py DEM.tif STORE.zarr [--max-error E] [--chunk 512]
        [--workers 1 2]

Reads the DEM with rasterio, writes it to a zarr 3 store in CHUNK x CHUNK chunks with the
odetlap codec from a `distributed.LocalCluster` of N worker processes (one thread each,
one codec thread each), reads it back, checks every valid cell within E, and prints the
time and the throughput (cells a second, per worker) for each N. The same code runs on a
real cluster: give `Client` its scheduler's address and a store every worker reaches.
"""

import argparse
import shutil
import time

import dask.array as da
import numpy as np
import rasterio
import zarr
from distributed import Client, LocalCluster

from odetlap.zarr import OdetlapCodec


def write(dem, store, chunk, codec, workers):
    """Writes `dem` to `store` on a cluster of `workers` processes; seconds taken."""
    with LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, Client(cluster):
        z = zarr.create_array(
            store,
            shape=dem.shape,
            chunks=(chunk, chunk),
            dtype=dem.dtype,
            fill_value=codec.nodata if codec.nodata is not None else 0,
            serializer=codec,
            compressors=None,
            overwrite=True,
        )
        source = da.from_array(dem, chunks=(chunk, chunk))
        start = time.perf_counter()
        da.store(source, z, lock=False, compute=True)
        return time.perf_counter() - start


def check(dem, store, bound, nodata):
    """The largest error over the valid cells of what `store` holds (raises past `bound`)."""
    back = zarr.open_array(store, mode="r")[:]
    void = (dem == nodata) if nodata is not None else np.zeros(dem.shape, bool)
    if not np.array_equal(back == nodata, void) and nodata is not None:
        raise AssertionError("the voids did not come back as they went in")
    err = float(np.abs(back.astype(float) - dem)[~void].max())
    if err > bound:
        raise AssertionError(f"a cell off by {err}, past the bound {bound}")
    return err


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dem")
    p.add_argument("store")
    p.add_argument("--max-error", type=float, default=10.0)
    p.add_argument("--chunk", type=int, default=512)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    a = p.parse_args()
    with rasterio.open(a.dem) as src:
        dem = src.read(1)
        nodata = src.nodata
    codec = OdetlapCodec(max_error=a.max_error, nodata=nodata, threads=1)
    print(f"{a.dem}: {dem.shape[0]}x{dem.shape[1]} {dem.dtype}, chunks {a.chunk}, within {a.max_error}")
    print(f"{'workers':>7} {'seconds':>8} {'cells/s per worker':>19} {'bytes':>10} {'max error':>9}")
    for n in a.workers:
        shutil.rmtree(a.store, ignore_errors=True)
        seconds = write(dem, a.store, a.chunk, codec, n)
        err = check(dem, a.store, a.max_error, nodata)
        stored = sum(f.stat().st_size for f in __import__("pathlib").Path(a.store).rglob("c/*/*"))
        print(f"{n:>7} {seconds:>8.2f} {dem.size / seconds / n:>19,.0f} {stored:>10,} {err:>9.3f}")


if __name__ == "__main__":
    main()
