"""The image front end on phone-sized photos: file -> 28x28 training image.

Writes photos of one letter (a thick pen stroke under uneven light, grey
paper, sensor noise; grey and in colour) at several sizes as JPEG and PNG into a temporary
folder, then times ``assocvae.imageio.load_letter_images`` (decode,
background, threshold, redraw, reduce) on each, best of ``--repeats``, and
the 50-megapixel colour PNG's decoding alone in our streamed reader, OpenCV
and Pillow, with the inflation of its zlib stream alone (zlib, ISA-L);
a picture over 50 megapixels must be refused. The target: at most 0.5 s for
any photo up to 50 megapixels.

    PYTHONPATH=python .venv/bin/python benchmarks/bench_photo.py
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from machine import header, load_line  # noqa: E402

SIZES = [(4000, 3000), (6000, 6000), (8160, 6120), (8200, 6200)]


def photo(w: int, h: int, seed: int = 0) -> np.ndarray:
    """A grey, unevenly lit page with a letter 'a' written across its middle third, and noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h:64, 0:w:64].astype(np.float32)
    light = 0.75 + 0.15 * (xx / w) - 0.1 * (yy / h)
    page = cv2.resize(light, (w, h), interpolation=cv2.INTER_LINEAR)
    t = np.linspace(0, 2 * np.pi, 200)
    cx, cy, r = w / 2, h / 2, min(w, h) / 6
    pts = np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], 1)
    pts = np.vstack([pts, np.stack([np.full(50, cx + r), np.linspace(cy - r, cy + 1.3 * r, 50)], 1)])
    ink = np.zeros((h, w), np.uint8)
    cv2.polylines(ink, [pts.astype(np.int32)], False, 255, max(3, min(w, h) // 80), cv2.LINE_AA)
    img = page * (1 - 0.8 * ink.astype(np.float32) / 255)
    img += rng.normal(0, 0.04, img.shape).astype(np.float32)
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def _peak_rss_mb(decoder: str, path: Path) -> float:
    """Peak resident memory of a new Python process that imports the package and reads ``path``
    with ``decoder`` (ours or OpenCV's), less that of one that only imports it."""
    import subprocess

    read = (
        "assocvae.imageio.load_image(p)"
        if decoder.startswith("assocvae")
        else "cv2.imdecode(np.fromfile(p, np.uint8), cv2.IMREAD_UNCHANGED)"
    )
    peaks = []
    for work in (read, "None"):
        # VmHWM, not ru_maxrss: a child's ru_maxrss starts at its parent's peak (it survives exec)
        code = (
            "import sys, cv2, numpy as np, assocvae.imageio, assocvae._core; p = sys.argv[1]; "
            f"{work}; print([l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')][0])"
        )
        out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True)
        peaks.append(int(out.stdout.split()[-1]) / 1024.0)
    return peaks[0] - peaks[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    from assocvae.imageio import MAX_PIXELS, load_letter_images

    print(header(threads=(2,)))
    print(f"| picture | format | file size | megapixels | file -> 28x28 [s] (best of {args.repeats}) | within 0.5 s |")
    print("| --- | --- | --- | --- | --- | --- |")
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in SIZES:
            grey = photo(w, h)
            colour = np.stack([grey, (grey * 0.95).astype(np.uint8), (grey * 0.9).astype(np.uint8)], axis=2)
            for ext, img in ((".jpg", grey), (".jpg", colour), (".png", grey), (".png", colour)):
                kind = "colour" if img.ndim == 3 else "grey"
                path = Path(tmp) / f"letter_{w}x{h}_{kind}{ext}"
                cv2.imwrite(str(path), img)
                mp = w * h / 1e6
                if w * h > MAX_PIXELS:
                    try:
                        load_letter_images(path)
                    except ValueError as exc:
                        print(
                            f"| {w} x {h} | {ext[1:]}, {kind} | {path.stat().st_size / 1e6:.1f} MB | {mp:.1f} | "
                            f"refused: {exc} | - |"
                        )
                        continue
                    print(f"| {w} x {h} | {ext[1:]}, {kind} | | {mp:.1f} | NOT refused | no |")
                    worst = float("inf")
                    continue
                best = float("inf")
                for _ in range(args.repeats):
                    t = time.perf_counter()
                    x = load_letter_images(path)
                    best = min(best, time.perf_counter() - t)
                assert x.shape == (1, 784) and x.max() > 0.5
                worst = max(worst, best)
                print(
                    f"| {w} x {h} | {ext[1:]}, {kind} | {path.stat().st_size / 1e6:.1f} MB | {mp:.1f} | {best:.3f} | "
                    f"{'yes' if best <= 0.5 else 'no'} |",
                    flush=True,
                )
        # what the slowest kind costs to decode alone, in each PNG decoder at hand: the floor under it
        w, h = SIZES[-2]
        g = photo(w, h)
        colour = np.stack([g, (g * 0.95).astype(np.uint8), (g * 0.9).astype(np.uint8)], axis=2)
        path = Path(tmp) / "decoders.png"
        cv2.imwrite(str(path), colour)
        raw = path.read_bytes()
        from assocvae.imageio import decode_image, load_image

        decoders = {
            "assocvae decode_image (bytes -> grey reduced by 7, streamed)": lambda: decode_image(raw),
            "assocvae load_image (file -> grey reduced by 7, streamed)": lambda: load_image(path),
            "OpenCV cv2.imdecode (whole picture)": lambda: cv2.imdecode(
                np.frombuffer(raw, np.uint8), cv2.IMREAD_UNCHANGED
            ),
        }
        try:
            import io

            from PIL import Image

            decoders["Pillow Image.load"] = lambda: Image.open(io.BytesIO(raw)).load()
        except ImportError:
            pass
        try:
            import pyspng  # type: ignore[import-not-found]

            decoders["libspng (pyspng)"] = lambda: pyspng.load(raw)
        except ImportError:
            pass
        # the floor: inflating the picture's zlib stream alone (the IDAT chunks joined beforehand)
        import zlib

        stream, i = bytearray(), 8
        while i < len(raw):
            n = int.from_bytes(raw[i : i + 4], "big")
            if raw[i + 4 : i + 8] == b"IDAT":
                stream += raw[i + 8 : i + 8 + n]
            i += 12 + n
        decoders["inflating alone, zlib"] = lambda: zlib.decompress(stream)
        try:
            from isal import isal_zlib

            decoders["inflating alone, ISA-L (isal)"] = lambda: isal_zlib.decompress(stream)
        except ImportError:
            pass
        for dname, fn in decoders.items():
            best = float("inf")
            for _ in range(args.repeats):
                t = time.perf_counter()
                fn()
                best = min(best, time.perf_counter() - t)
            print(f"decoding alone, {w} x {h} colour PNG ({len(raw) / 1e6:.0f} MB), {dname}: {best:.3f} s")
            if dname.startswith("assocvae load_image") or dname.startswith("OpenCV"):
                print(f"  peak memory of a fresh process reading the file: {_peak_rss_mb(dname, path):.0f} MB")
    print(f"worst accepted picture: {worst:.3f} s (target 0.5 s)")
    print(load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
