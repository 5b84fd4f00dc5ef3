"""The GEBCO DEM through a Dask cluster of 2 worker processes into a zarr store, 512x512
chunks with the odetlap codec, read back within the bound (skipped without ODETLAP_DATA)."""

import numpy as np
import pytest

zarr = pytest.importorskip("zarr")
da = pytest.importorskip("dask.array")
distributed = pytest.importorskip("distributed")
rasterio = pytest.importorskip("rasterio")


def test_gebco_through_two_dask_workers_within_the_bound(data_dir, tmp_path):
    from odetlap.zarr import OdetlapCodec

    with rasterio.open(data_dir / "large" / "gebco2023_kyrgyz_west.tif") as src:
        dem = src.read(1)
    bound = 10.0
    store = str(tmp_path / "gebco.zarr")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        z = zarr.create_array(
            store,
            shape=dem.shape,
            chunks=(512, 512),
            dtype=dem.dtype,
            fill_value=0,
            serializer=OdetlapCodec(max_error=bound, threads=1),
            compressors=None,
        )
        with distributed.get_task_stream(client) as stream:
            da.store(da.from_array(dem, chunks=(512, 512)), z, lock=False, compute=True)
        # Both workers compressed chunks.
        assert len({t["worker"] for t in stream.data}) == 2
    back = zarr.open_array(store, mode="r")[:]
    assert back.dtype == dem.dtype and back.shape == dem.shape
    assert np.abs(back.astype(int) - dem).max() <= bound
    # 1,088,428 bytes measured (8.1:1; the CLI writes 748,459 within 20 m untiled).
    stored = sum(p.stat().st_size for p in (tmp_path / "gebco.zarr").rglob("c/*/*"))
    assert stored < dem.nbytes / 7
