import cv2
import numpy as np
import pytest
from assocvae import data
from assocvae.imageio import load_image, load_letter_images, preprocess_image, training_stroke_width


def _letter_strokes(n=4, seed=0):
    hs = data.HandwritingSet.from_samples(data.generate_synthetic(1, classes=list("2aco")[:n], seed=seed))
    return hs.strokes, hs.images


def _rotate(stroke, angle):
    a = np.deg2rad(angle)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return stroke @ rot.T


def _photo(stroke, *, size=320, width=9, grey=0.75, blur=1.5, noise=0.02, seed=0):
    """A letter photographed-like: dark pen on grey paper, blurred, noisy, unevenly lit."""
    rng = np.random.default_rng(seed)
    img = np.full((size, size), grey, np.float32)
    pts = (stroke * np.array([1, -1]) / 3.0 * 0.6 * size + size / 2).astype(np.int32)
    cv2.polylines(img, [pts], False, 0.1, width, cv2.LINE_AA)
    img = cv2.GaussianBlur(img, (0, 0), blur)
    img += rng.normal(0, noise, img.shape).astype(np.float32)
    # uneven lighting
    img *= np.linspace(0.9, 1.05, size, dtype=np.float32)[None, :]
    return np.clip(img, 0, 1)


def _corr(a, b):
    a = a - a.mean()
    b = b - b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


def test_stroke_width_matches_renderer():
    w = training_stroke_width(28)
    # 12 px on a 400 px canvas spanning the letter box, reduced to 28 px
    assert 0.5 < w < 1.5


def test_photo_like_letters_match_training_images(tmp_path):
    strokes, _ = _letter_strokes()
    for i, s in enumerate(strokes):
        for angle, width in [(0.0, 9), (4.0, 15), (-3.0, 5)]:
            turned = _rotate(s, angle)  # a letter written a little askew
            ref = data.render(turned)
            photo = _photo(turned, width=width, seed=i)
            out = preprocess_image(photo)
            assert out.shape == (784,) and out.dtype == np.float32
            assert 0.0 <= out.min() and out.max() <= 1.0
            c = _corr(
                cv2.GaussianBlur(out.reshape(28, 28), (0, 0), 1.0), cv2.GaussianBlur(ref.reshape(28, 28), (0, 0), 1.0)
            )
            assert c > 0.8, (i, angle, width, c)
            # the ink fills the frame along its longer side, like the training crops
            ys, xs = np.nonzero(out.reshape(28, 28) > 0.05)
            assert max(np.ptp(ys), np.ptp(xs)) >= 24


def test_files_and_polarity(tmp_path):
    strokes, images = _letter_strokes(1)
    photo = _photo(strokes[0])
    p1 = tmp_path / "letter.png"
    cv2.imwrite(str(p1), (photo * 255).astype(np.uint8))
    p2 = tmp_path / "chalk.jpg"
    cv2.imwrite(str(p2), ((1 - photo) * 255).astype(np.uint8))
    out = load_letter_images([p1, p2])
    assert out.shape == (2, 784)
    assert _corr(out[0], out[1]) > 0.9


def test_bad_images(tmp_path):
    with pytest.raises(ValueError, match="no ink"):
        preprocess_image(np.full((50, 50), 0.8, np.float32))
    with pytest.raises(ValueError, match="image"):
        preprocess_image(np.zeros((5, 5)))
    with pytest.raises(ValueError, match="NaN"):
        preprocess_image(np.full((50, 50), np.nan))
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(ValueError, match="not a readable image"):
        load_image(bad)
    with pytest.raises(FileNotFoundError):
        load_image(tmp_path / "missing.png")


def test_image_size_reads_png_and_jpeg_headers():
    from assocvae.imageio import image_size

    img = np.zeros((37, 53), np.uint8)
    for ext in (".png", ".jpg"):
        ok, buf = cv2.imencode(ext, img)
        assert ok and image_size(buf.tobytes()) == (53, 37)
    assert image_size(b"GIF89a" + bytes(30)) is None
    assert image_size(b"\xff\xd8\xff") is None  # truncated JPEG


def test_large_photos_are_reduced_and_huge_ones_refused(tmp_path):
    from assocvae.imageio import MAX_PIXELS, decode_image

    # a phone-sized photo of an 'o': decoded reduced, the same letter as a small copy of it
    w, h = 4000, 3000
    page = np.full((h, w), 200, np.uint8)
    cv2.circle(page, (w // 2, h // 2), 500, 30, 60)
    small = cv2.resize(page, (w // 8, h // 8), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(tmp_path / "big.jpg"), page)
    cv2.imwrite(str(tmp_path / "small.png"), small)
    big, ref = load_letter_images([tmp_path / "big.jpg", tmp_path / "small.png"])
    inter = np.minimum(big > 0.3, ref > 0.3).sum()
    assert inter / np.maximum(big > 0.3, ref > 0.3).sum() > 0.7
    # over MAX_PIXELS: refused from the header, before decoding
    side = int(np.sqrt(MAX_PIXELS)) + 10
    ok, buf = cv2.imencode(".png", np.zeros((side, side), np.uint8))
    with pytest.raises(ValueError, match="megapixels"):
        decode_image(buf.tobytes())
    (tmp_path / "huge.png").write_bytes(buf.tobytes())
    with pytest.raises(ValueError, match="megapixels"):
        load_letter_images([tmp_path / "huge.png"])
    with pytest.raises(ValueError, match="megapixels"):
        preprocess_image(np.zeros((side, side), np.uint8))
