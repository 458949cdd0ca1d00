"""The fast path for large PNG photos (assocvae.imageio, engine data/png_rows.cpp): every colour
type, bit depth and row filter it reads gives OpenCV's decoding, averaged in blocks; everything
else -- palettes, colour keys, corrupt or truncated files -- goes to OpenCV, which decodes it or
says why it cannot."""

import io
import zlib

import cv2
import numpy as np
import pytest
from assocvae._core import data as core_data
from assocvae.imageio import WORK_SIDE, _gray, _png_reduced, decode_image, load_image

CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}


def _chunk(kind: bytes, body: bytes) -> bytes:
    return len(body).to_bytes(4, "big") + kind + body + zlib.crc32(body, zlib.crc32(kind)).to_bytes(4, "big")


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))


def _filtered(rows: np.ndarray, bpp: int, filters) -> bytes:
    """The rows (h, stride) of raw bytes, each filtered with its type (PNG specification, 9.2)."""
    out = bytearray()
    prev = np.zeros(rows.shape[1], np.int32)
    for y, raw in enumerate(rows.astype(np.int32)):
        f = filters[y % len(filters)]
        left = np.concatenate([np.zeros(bpp, np.int32), raw[:-bpp]])
        upleft = np.concatenate([np.zeros(bpp, np.int32), prev[:-bpp]])
        pred = {0: 0, 1: left, 2: prev, 3: (left + prev) // 2, 4: _paeth(left, prev, upleft)}[f]
        out.append(f)
        out += ((raw - pred) % 256).astype(np.uint8).tobytes()
        prev = raw
    return bytes(out)


def _png(pixels, colour, filters=(0, 1, 2, 3, 4), *, idat=997, extra=(), stream=None) -> bytes:
    """A PNG of ``pixels`` (h, w, samples), uint8 or uint16 in PNG order (RGB(A)), written by this
    test's own encoder so that every filter type is used; ``idat`` bytes a chunk."""
    h, w = pixels.shape[:2]
    depth = 16 if pixels.dtype == np.uint16 else 8
    raw = pixels.astype(">u2" if depth == 16 else np.uint8).reshape(h, -1).view(np.uint8)
    data = zlib.compress(_filtered(raw, CHANNELS[colour] * depth // 8, filters), 6) if stream is None else stream
    ihdr = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([depth, colour, 0, 0, 0])
    body = b"".join(_chunk(b"IDAT", data[i : i + idat]) for i in range(0, len(data), idat))
    return b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + b"".join(extra) + body + _chunk(b"IEND", b"")


def _pixels(h, w, samples, depth, seed=0):
    """Smooth gradients plus noise, so that every Paeth branch and carries of every filter occur."""
    rng = np.random.default_rng(seed)
    top = 65535 if depth == 16 else 255
    yy, xx = np.mgrid[0:h, 0:w]
    base = (xx * 7 + yy * 3)[..., None] * (np.arange(samples) + 1)
    px = (base * top / base.max() + rng.normal(0, top * 0.08, (h, w, samples))).clip(0, top)
    return px.astype(np.uint16 if depth == 16 else np.uint8)


def _block_means(img, k):
    h, w = img.shape
    pad = np.pad(img.astype(np.float64), ((0, -h % k), (0, -w % k)))
    ones = np.pad(np.ones_like(img, np.float64), ((0, -h % k), (0, -w % k)))
    shape = (pad.shape[0] // k, k, pad.shape[1] // k, k)
    return pad.reshape(shape).sum(axis=(1, 3)) / ones.reshape(shape).sum(axis=(1, 3))


@pytest.mark.parametrize("depth", [8, 16])
@pytest.mark.parametrize("colour", [0, 2, 4, 6])
def test_every_colour_type_depth_and_filter_gives_opencvs_pixels(tmp_path, colour, depth):
    w, h = 2 * WORK_SIDE + 37, 23  # reduced by 2; a partial block column and row
    px = _pixels(h, w, CHANNELS[colour], depth, seed=colour + depth)
    raw = _png(px, colour)
    decoded = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED)
    # the test's encoder is right: OpenCV reads back the pixels (in BGR(A) order)
    want = px[..., 0] if px.shape[2] == 1 else px
    if px.shape[2] >= 3:
        want = np.concatenate([px[..., 2::-1], px[..., 3:]], axis=2)
    if colour == 4:  # grey + alpha comes back as BGRA
        want = np.stack([px[..., 0]] * 3 + [px[..., 1]], axis=2)
    np.testing.assert_array_equal(decoded, want)
    path = tmp_path / "big.png"
    path.write_bytes(raw)
    with open(path, "rb") as f:
        fast = _png_reduced(f, 2)
    assert fast is not None, "the fast path must read this file"
    np.testing.assert_allclose(fast, _block_means(_gray(decoded), 2), atol=2e-6)
    np.testing.assert_array_equal(load_image(path), fast)
    np.testing.assert_array_equal(decode_image(raw), fast)


def test_rows_fed_in_any_pieces_give_the_same_picture():
    px = _pixels(31, 300, 3, 8)
    raw = np.frombuffer(_filtered(px.reshape(31, -1), 3, (4, 1, 3, 2, 0)), np.uint8)
    whole = core_data.PngRowReducer(300, 31, 3, 8, 7)
    whole.feed(raw)
    assert whole.complete and whole.result().shape == (5, 43)
    rng = np.random.default_rng(1)
    cuts = np.sort(rng.choice(np.arange(1, raw.size), 40, replace=False))
    pieces = core_data.PngRowReducer(300, 31, 3, 8, 7)
    for piece in np.split(raw, cuts):
        pieces.feed(piece)
        done = pieces.rows_done
        assert pieces.result().shape[0] == (-(-done // 7) if pieces.complete else done // 7)
    np.testing.assert_array_equal(pieces.result(), whole.result())


def test_the_row_reducer_refuses_what_it_cannot_read():
    r = core_data.PngRowReducer(4, 2, 1, 8, 2)
    with pytest.raises(ValueError, match="unknown filter type 5"):
        r.feed(bytes([5, 0, 0, 0, 0]))
    r = core_data.PngRowReducer(4, 1, 1, 8, 2)
    with pytest.raises(ValueError, match="more image data"):
        r.feed(bytes(5 + 1))
    for args, what in (((0, 4, 1, 8, 2), "width"), ((4, 4, 5, 8, 2), "samples"), ((4, 4, 1, 4, 2), "bits")):
        with pytest.raises(ValueError, match=what):
            core_data.PngRowReducer(*args)
    with pytest.raises(ValueError, match="contiguous bytes"):
        r.feed(np.zeros(4, np.float32))


def test_other_and_broken_pngs_go_to_opencv(tmp_path):
    w, h = 2 * WORK_SIDE + 5, 9
    grey = _pixels(h, w, 1, 8)
    good = _png(grey, 0)
    cases = {}
    # a palette picture (colour type 3): OpenCV's
    plte = _chunk(b"PLTE", bytes(np.repeat(np.arange(256, dtype=np.uint8), 3)))
    ihdr = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([8, 3, 0, 0, 0])
    data = zlib.compress(_filtered(grey.reshape(h, w), 1, (1,)))
    cases["palette"] = (
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + plte + _chunk(b"IDAT", data) + _chunk(b"IEND", b"")
    )
    # a colour key makes a pixel value transparent: OpenCV's
    cases["tRNS"] = _png(grey, 0, extra=[_chunk(b"tRNS", b"\x00\x07")])
    for name, raw in cases.items():
        assert _png_reduced(io.BytesIO(raw), 2) is None, name
        assert decode_image(raw).shape == (h, w), name  # decoded whole by OpenCV
    # broken files: OpenCV refuses them, with the message of every unreadable file
    at = good.index(b"IDAT") + 40
    broken = {
        "CRC": good[:at] + bytes([good[at] ^ 1]) + good[at + 1 :],
        "truncated": good[: len(good) // 2],
        "filter byte": _png(
            grey, 0, stream=zlib.compress(b"\x07" + bytes(w) + _filtered(grey[1:].reshape(h - 1, w), 1, (0,)))
        ),
        "zlib stream": _png(grey, 0, stream=zlib.compress(_filtered(grey.reshape(h, w), 1, (0,)))[:-9]),
    }
    for name, raw in broken.items():
        assert _png_reduced(io.BytesIO(raw), 2) is None, name
        with pytest.raises(ValueError, match="not a readable image"):
            decode_image(raw, name)
        (tmp_path / "b.png").write_bytes(raw)
        with pytest.raises(ValueError, match="not a readable image"):
            load_image(tmp_path / "b.png")


def test_zlib_inflates_the_same_where_isal_is_missing(monkeypatch):
    import zlib as stdlib_zlib

    from assocvae import imageio

    px = _pixels(20, 2 * WORK_SIDE + 3, 4, 8, seed=3)
    raw = _png(px, 6, filters=(4, 3))
    with_isal = decode_image(raw)
    monkeypatch.setattr(imageio, "_inflate", stdlib_zlib)
    monkeypatch.setattr(imageio, "_InflateError", stdlib_zlib.error)
    np.testing.assert_array_equal(decode_image(raw), with_isal)
    broken = raw[: raw.index(b"IEND") - 20] + raw[raw.index(b"IEND") - 4 :]
    assert imageio._png_reduced(io.BytesIO(broken), 2) is None


def test_one_idat_chunk_larger_than_a_read_and_a_lying_length():
    px = _pixels(500, 2 * WORK_SIDE + 1, 3, 8, seed=5)  # about 3 MB of noisy pixels in one chunk
    raw = _png(px, 2, idat=1 << 30)
    assert raw.count(b"IDAT") == 1 and len(raw) > 2 << 20
    decoded = cv2.imdecode(np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED)
    fast = _png_reduced(io.BytesIO(raw), 2)
    assert fast is not None
    np.testing.assert_allclose(fast, _block_means(_gray(decoded), 2), atol=2e-6)
    # a chunk that says it is 2 GB long in a file of 3 MB: refused without reading that much
    at = raw.index(b"IDAT") - 4
    lying = raw[:at] + (0x7FFFFFF0).to_bytes(4, "big") + raw[at + 4 :]
    assert _png_reduced(io.BytesIO(lying), 2) is None
    with pytest.raises(ValueError, match="not a readable image"):
        decode_image(lying)
