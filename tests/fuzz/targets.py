"""Fuzz targets for the Python-level readers: one ``one_input(data: bytes)`` each.

A target feeds the bytes to a reader and returns normally when the reader
either succeeds or refuses the input with the error it documents
(``ValueError`` and subclasses such as ``FileFormatError``/``URDFError``,
``TypeError``); anything else propagates and is a finding. Used by
``run_atheris.py`` (coverage-guided, atheris) and by ``tests/test_fuzz.py``
(replays the seed corpora in ``corpus/<target>/``).

Targets
-------
uji          UJI Pen Characters text (``data.load_uji`` on a file holding the bytes)
unipen       UniPen text through the Python binding (``data.parse_unipen``)
urdf         URDF XML (``robot.read_chain`` between links ``base`` and ``tip``)
bundle       raw bytes as a versioned ``.npz`` bundle (``_io.load_bundle``)
model_header the JSON header of a well-formed bundle (valid checksum) holding a
             small model of each kind, loaded by that kind's ``load``
model_arrays one array of such a bundle replaced by fuzzer-chosen dtype, shape
             and bytes (checksum recomputed), loaded by that kind's ``load``
png          byte 0 picks a block size 1-8, the rest is a picture file: the large-PNG
             fast path (``imageio._png_reduced``, engine ``PngRowReducer``) returns
             None or a grey picture of the header's size reduced, and
             ``imageio.decode_image`` decodes or refuses it
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

EXPECTED = (ValueError, TypeError)
_TMP = Path(tempfile.mkdtemp(prefix="assocvae-fuzz-"))
_FILE = _TMP / "input.bin"


def _write(data: bytes) -> Path:
    _FILE.write_bytes(data)
    return _FILE


def uji(data: bytes) -> None:
    from assocvae import data as d

    try:
        out = d.load_uji(_write(data))
    except EXPECTED:
        return
    for s in out:
        for st in s.strokes:
            assert st.ndim == 2 and st.shape[1] == 2 and np.all(np.isfinite(st))


def unipen(data: bytes) -> None:
    from assocvae import data as d

    try:
        out = d.parse_unipen(data, "fuzz", _TMP / "no-includes")
    except EXPECTED:
        return
    for s in out:
        for st in s.strokes:
            assert st.ndim == 2 and st.shape[1] == 2 and np.all(np.isfinite(st))


def urdf(data: bytes) -> None:
    from assocvae import robot

    try:
        chain = robot.read_chain(_write(data), "base", "tip")
    except EXPECTED:
        return
    for seg in chain.segments:
        assert np.all(np.isfinite(seg.rotation)) and np.all(np.isfinite(seg.translation))


def bundle(data: bytes) -> None:
    from assocvae import _io

    try:
        _io.load_bundle(_write(data), kind="fuzz", versions=(1,))
    except EXPECTED:
        return


# ------------------------------------------------------------ model files
def _model_kinds() -> dict:
    """name -> (save small model into path, loader); built once."""
    from assocvae.baselines import PaperBaseline, fit_paper_baselines
    from assocvae.data import HandwritingSet
    from assocvae.gmm import PCA, GaussianMixture
    from assocvae.motion import Standardizer
    from assocvae.vae import AssociativeVAE

    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 3))
    vae = AssociativeVAE(image_dim=6, motion_dim=4, latent_dim=2, image_hidden=(3,), motion_hidden=(3,), threads=1)
    vae.fit(rng.random((8, 6), dtype=np.float32), rng.normal(size=(8, 4)), epochs=1, batch_size=4, progress=False)
    hs = HandwritingSet(
        rng.normal(size=(3, 5, 2)), rng.random((3, 4), dtype=np.float32), ["a", "b", "a"], ["w1", "w2", "w1"]
    )
    base = fit_paper_baselines(
        rng.random((30, 4)),
        rng.normal(size=(30, 2)),
        variants=("full",),
        candidates_full=(2,),
        candidates_diag=(2,),
        progress=False,
        threads=1,
    )["full"]
    return {
        "vae": (vae.save, AssociativeVAE.load),
        "gmm": (GaussianMixture(2, seed=0, threads=1).fit(X).save, GaussianMixture.load),
        "pca": (PCA(n_components=2).fit(X).save, PCA.load),
        "standardizer": (Standardizer().fit(X).save, Standardizer.load),
        "handwriting": (hs.save, HandwritingSet.load),
        "baseline": (base.save, PaperBaseline.load),
    }


_SEEDS: dict = {}


def _seed_bundles() -> dict:
    """name -> (arrays, header, loader) of each small model's file."""
    if not _SEEDS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for name, (save, load) in _model_kinds().items():
                p = _TMP / f"seed-{name}.npz"
                save(p)
                with np.load(p, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files if k != "__header__"}
                    header = json.loads(bytes(z["__header__"]).decode())
                _SEEDS[name] = (arrays, header, load)
    return _SEEDS


def _resave(arrays: dict, header: dict | bytes) -> Path:
    from assocvae import _io

    payload = dict(arrays)
    if isinstance(header, dict):
        header = dict(header, sha256=_io._digest(arrays))
        header = json.dumps(header).encode()
    payload["__header__"] = np.frombuffer(header, dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **payload)
    return _write(buf.getvalue())


def _load(load, path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            load(path)
        except EXPECTED:
            return


def model_header(data: bytes) -> None:
    """Byte 0 picks the model kind; the rest is its JSON header (checksum kept valid)."""
    if not data:
        return
    seeds = _seed_bundles()
    names = sorted(seeds)
    arrays, header, load = seeds[names[data[0] % len(names)]]
    from assocvae import _io

    try:
        h = json.loads(data[1:].decode("utf-8"))
    except (ValueError, UnicodeDecodeError):
        h = data[1:]  # raw bytes: the loader must refuse them itself
    if isinstance(h, dict):
        h = dict(h, sha256=_io._digest(arrays))
        path = _resave(arrays, json.dumps(h).encode())
    elif isinstance(h, bytes):
        path = _resave(arrays, h)
    else:
        path = _resave(arrays, json.dumps(h).encode())
    _load(load, path)


_DTYPES = (
    np.float32,
    np.float64,
    np.int64,
    np.int32,
    np.uint8,
    np.bool_,
    np.int8,
    np.float16,
    np.complex64,
    np.uint64,
    np.dtype("<U2"),
    np.dtype("S3"),
)


def model_arrays(data: bytes) -> None:
    """Bytes 0-4 pick kind, array, dtype and shape; the rest become the array's bytes."""
    if len(data) < 5:
        return
    seeds = _seed_bundles()
    names = sorted(seeds)
    arrays, header, load = seeds[names[data[0] % len(names)]]
    keys = sorted(arrays)
    key = keys[data[1] % len(keys)]
    dtype = np.dtype(_DTYPES[data[2] % len(_DTYPES)])
    body = data[5:]
    n = len(body) // dtype.itemsize
    old = arrays[key]
    mode = data[3] % 4
    if mode == 0 and n == old.size:  # same shape, new contents
        shape = old.shape
    elif mode == 1:  # flat
        shape = (n,)
    elif mode == 2 and data[4] and n % data[4] == 0:  # 2-D with fuzzer-chosen rows
        shape = (data[4], n // data[4])
    else:  # scalar or empty
        shape = () if n else (0,)
    count = int(np.prod(shape)) if shape else 1
    if count * dtype.itemsize > len(body):
        return
    new = np.frombuffer(body[: count * dtype.itemsize], dtype=dtype).reshape(shape)
    mutated = dict(arrays)
    mutated[key] = new
    _load(load, _resave(mutated, header))


def png(data: bytes) -> None:
    if len(data) < 2:
        return
    from assocvae import imageio

    factor = 1 + data[0] % 8
    body = data[1:]
    out = imageio._png_reduced(io.BytesIO(body), factor)
    if out is not None:
        w, h = int.from_bytes(body[16:20], "big"), int.from_bytes(body[20:24], "big")
        assert out.shape == (-(-h // factor), -(-w // factor)) and out.dtype == np.float32
        assert np.all((out >= 0) & (out <= 1))
    try:
        img = imageio.decode_image(body, "fuzz")
    except EXPECTED:
        return
    assert img.ndim == 2 and img.dtype == np.float32 and np.all(np.isfinite(img))


TARGETS = {
    "uji": uji,
    "unipen": unipen,
    "urdf": urdf,
    "bundle": bundle,
    "model_header": model_header,
    "model_arrays": model_arrays,
    "png": png,
}

CORPUS = Path(__file__).resolve().parent / "corpus"


def corpus_files(name: str) -> list[Path]:
    """The seed files of target ``name`` (the C++ target ``unipen`` shares its corpus)."""
    folder = CORPUS / name
    return sorted(p for p in folder.iterdir() if p.is_file()) if folder.is_dir() else []


if __name__ == "__main__":  # pragma: no cover - debugging helper: replay one file
    import sys

    TARGETS[sys.argv[1]](Path(sys.argv[2]).read_bytes())
    print("ok", os.path.basename(sys.argv[2]))
