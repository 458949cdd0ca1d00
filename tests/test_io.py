import numpy as np
import pytest
from assocvae._io import FileFormatError, load_bundle, save_bundle
from assocvae._validate import as_array, check_float, check_int


def test_bundle_round_trip(tmp_path):
    p = tmp_path / "x.npz"
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    save_bundle(p, {"a": a, "labels": np.array(["a", "ñ"])}, kind="test", version=1, meta={"k": 2})
    arrays, header = load_bundle(p, kind="test", versions=(1,))
    np.testing.assert_array_equal(arrays["a"], a)
    assert list(arrays["labels"]) == ["a", "ñ"]
    assert header["meta"] == {"k": 2}
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("damage", ["truncate", "flip", "kind", "version"])
def test_bundle_refuses_damaged_files(tmp_path, damage):
    p = tmp_path / "x.npz"
    save_bundle(p, {"a": np.ones((50, 50))}, kind="test", version=1)
    kind, versions = "test", (1,)
    if damage == "truncate":
        p.write_bytes(p.read_bytes()[:-100])
    elif damage == "flip":
        raw = bytearray(p.read_bytes())
        raw[2000] ^= 0xFF  # inside the array payload of an uncompressed npz
        p.write_bytes(bytes(raw))
    elif damage == "kind":
        kind = "other"
    else:
        versions = (2,)
    with pytest.raises(FileFormatError):
        load_bundle(p, kind=kind, versions=versions)


def _declare_size(data: bytes, size: int) -> bytes:
    """The same zip with every member's uncompressed size (local and central
    headers) overwritten: what a zip bomb or a corrupted directory declares."""
    import struct

    buf = bytearray(data)
    for sig, off in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        i = buf.find(sig)
        while i >= 0:
            buf[i + off : i + off + 4] = struct.pack("<I", size)
            i = buf.find(sig, i + 4)
    return bytes(buf)


def test_bundle_refuses_zip_bombs_before_inflating(tmp_path):
    p = tmp_path / "a.npz"
    save_bundle(p, {"x": np.zeros(1000, np.float32)}, kind="test", version=1, compress=True)
    p.write_bytes(_declare_size(p.read_bytes(), 0xFFFFFFF0))  # ~4 GiB from a few hundred bytes
    with pytest.raises(FileFormatError, match="inflate to .* MiB .*zip bomb"):
        load_bundle(p, kind="test", versions=(1,))
    # sparse arrays compress well and still load (under the 256 MiB floor)
    q = tmp_path / "b.npz"
    save_bundle(q, {"x": np.zeros((2000, 1000), np.float32)}, kind="test", version=1, compress=True)
    assert q.stat().st_size * 100 < 8_000_000
    arrays, _ = load_bundle(q, kind="test", versions=(1,))
    assert arrays["x"].shape == (2000, 1000)


def test_train_cli_refuses_zip_bomb(tmp_path, capsys):
    from assocvae.cli import main

    p = tmp_path / "pairs.npz"
    np.savez_compressed(p, images=np.zeros((10, 784), np.float32), xm=np.zeros((10, 147), np.float32))
    p.write_bytes(_declare_size(p.read_bytes(), 0xFFFFFFF0))
    assert main(["train", str(p), "--out", str(tmp_path / "m.npz"), "--epochs", "1"]) == 1
    assert "zip bomb" in capsys.readouterr().err
    assert not (tmp_path / "m.npz").exists()


def test_failed_save_keeps_previous_file(tmp_path):
    p = tmp_path / "x.npz"
    save_bundle(p, {"a": np.ones(3)}, kind="test", version=1)
    with pytest.raises(TypeError):
        save_bundle(p, {"a": np.array([object()])}, kind="test", version=1)
    arrays, _ = load_bundle(p, kind="test", versions=(1,))
    np.testing.assert_array_equal(arrays["a"], np.ones(3))


def test_as_array_messages():
    with pytest.raises(ValueError, match="images: expected shape \\(N, 784\\)"):
        as_array(np.zeros((2, 3)), "images", shape=(None, 784))
    with pytest.raises(ValueError, match="x: contains NaN"):
        as_array([1.0, np.nan], "x")
    with pytest.raises(TypeError, match="x: expected a real numeric array"):
        as_array(np.array(["a"]), "x")
    with pytest.raises(ValueError, match="x: is empty"):
        as_array(np.zeros((0, 3)), "x")
    with pytest.raises(ValueError, match="float32"):
        as_array([1e300], "x", dtype=np.float32)
    f = np.asfortranarray(np.ones((3, 4)))
    out = as_array(f[:, ::2], "x", dtype=np.float32)
    assert out.flags.c_contiguous and out.dtype == np.float32
    with pytest.raises(TypeError):
        check_int(True, "n")
    with pytest.raises(ValueError, match="n: must be >= 1"):
        check_int(0, "n", min_value=1)
    with pytest.raises(ValueError, match="finite"):
        check_float(float("inf"), "eta")
