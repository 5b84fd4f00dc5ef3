"""The numcodecs codec and the zarr 3 codec: registered, configured, pickled, chunked."""

import pickle

import numpy as np
import pytest

import odetlap
from conftest import terrain

numcodecs = pytest.importorskip("numcodecs")
zarr = pytest.importorskip("zarr")


def test_numcodecs_finds_the_codec_by_its_id_and_it_round_trips():
    codec = numcodecs.get_codec({"id": "odetlap", "max_error": 1.0})
    assert isinstance(codec, odetlap.numcodecs.Odetlap)
    assert codec.get_config() == {"id": "odetlap", "max_error": 1.0}
    dem = terrain().astype(np.int16)
    back = codec.decode(codec.encode(dem))
    assert back.dtype == np.int16
    assert np.abs(back.astype(int) - dem).max() <= 1
    out = np.empty_like(dem)
    codec.decode(codec.encode(dem), out=out)
    assert np.array_equal(out, back)
    with pytest.raises(ValueError):
        codec.encode(np.zeros(100, np.float32))
    # A chunk whose stream says another shape or dtype is refused before it is decoded.
    with pytest.raises(odetlap.DecodeError, match="expected"):
        codec.decode(codec.encode(dem), out=np.empty((dem.shape[1], dem.shape[0]), np.int16))
    with pytest.raises(odetlap.DecodeError, match="int16 where float32"):
        codec.decode(codec.encode(dem), out=np.empty(dem.shape, np.float32))
    with pytest.raises(odetlap.DecodeError, match="max_cells"):
        codec.decode(codec.encode(dem), out=np.empty(dem.size - 1, np.int16))


def test_the_codecs_pickle_and_rebuild_from_their_config():
    import odetlap.numcodecs
    import odetlap.zarr

    c = odetlap.numcodecs.Odetlap(max_error=0.25, threads=1)
    again = pickle.loads(pickle.dumps(c))
    assert again.get_config() == c.get_config()
    assert numcodecs.get_codec(c.get_config()).get_config() == c.get_config()
    z = odetlap.zarr.OdetlapCodec(max_error=0.25, nodata=-32768)
    assert pickle.loads(pickle.dumps(z)) == z
    assert odetlap.zarr.OdetlapCodec.from_dict(z.to_dict()) == z
    # The effort level goes into the config and reaches each chunk's stream.
    fast = numcodecs.get_codec({"id": "odetlap", "max_error": 1.0, "effort": 1})
    assert fast.get_config() == {"id": "odetlap", "max_error": 1.0, "effort": 1}
    assert odetlap.info(fast.encode(terrain().astype(np.int16)))["effort"] == 1
    zf = odetlap.zarr.OdetlapCodec(max_error=1.0, effort=9)
    assert odetlap.zarr.OdetlapCodec.from_dict(zf.to_dict()).effort == 9


def test_a_zarr3_array_chunked_512_round_trips_within_the_bound(tmp_path):
    import odetlap.zarr

    dem = terrain(700, 900).astype(np.float32)
    dem[550:650, 100:800] = np.nan
    store = str(tmp_path / "dem.zarr")
    a = zarr.create_array(
        store,
        shape=dem.shape,
        chunks=(512, 512),
        dtype="float32",
        fill_value=np.nan,
        serializer=odetlap.zarr.OdetlapCodec(max_error=0.5),
        compressors=None,
    )
    a[:] = dem
    # Opened again from the metadata alone: the codec is found by its name.
    b = zarr.open_array(store, mode="r")
    back = b[:]
    void = np.isnan(dem)
    assert np.array_equal(np.isnan(back), void)
    assert np.abs(back - dem)[~void].max() <= 0.5
    # Each chunk decodes on its own.
    chunk = b[512:1024, 0:512]
    assert np.array_equal(chunk, back[512:1024, 0:512], equal_nan=True)
    stored = sum(p.stat().st_size for p in (tmp_path / "dem.zarr").rglob("c/*/*"))
    assert 0 < stored < dem.nbytes / 20
    # A chunk whose stream holds another shape is refused, and so is one of another dtype.
    chunk_file = tmp_path / "dem.zarr" / "c" / "0" / "0"
    chunk_file.write_bytes(odetlap.compress(terrain(100, 120).astype(np.float32), max_error=1))
    with pytest.raises(odetlap.DecodeError, match="100x120 grid where 512x512"):
        zarr.open_array(store, mode="r")[0:512, 0:512]
    chunk_file.write_bytes(odetlap.compress(terrain(512, 512).astype(np.int16), max_error=1))
    with pytest.raises(odetlap.DecodeError, match="int16 where float32"):
        zarr.open_array(store, mode="r")[0:512, 0:512]
