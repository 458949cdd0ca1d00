"""Shared by the web-app tests: a small trained model, letter images, a live uvicorn server.

The model is an associative VAE trained for a few epochs on images of
synthetic letters paired with smooth joint motions around the writing pose
(basis weights fitted to them), saved with :func:`assocvae.pipeline.save_skill`
like ``assocvae run`` saves ``models/vae.npz``; built once per process (about a second).
"""

from __future__ import annotations

import contextlib
import functools
import socket
import tempfile
import threading
import time
from pathlib import Path

import cv2
import numpy as np


@functools.lru_cache(maxsize=1)
def model_path() -> Path:
    from assocvae import data
    from assocvae.motion import BasisFeatures
    from assocvae.pipeline import save_skill
    from assocvae.robot import WRITING_Q0
    from assocvae.vae import AssociativeVAE

    samples = data.generate_synthetic(6, classes="aco", n_writers=3, n_times=60, threads=1)
    hs = data.HandwritingSet.from_samples(samples, progress=False, threads=1)
    x = np.asarray(hs.images, dtype=np.float32).reshape(len(hs), -1)
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 100)[None, :, None]
    amp = rng.normal(scale=0.05, size=(len(x), 1, 7))
    freq = rng.integers(1, 3, size=(len(x), 1, 7))
    q = WRITING_Q0[None, None, :] + amp * np.sin(2 * np.pi * freq * t)
    features = BasisFeatures()
    xm = features.fit(q, threads=1)
    vae = AssociativeVAE(
        latent_dim=2,
        image_hidden=(32,),
        motion_hidden=(16,),
        motion_dim=xm.shape[1],
        threads=1,
        seed=0,
    )
    vae.fit(x, xm, epochs=5, batch_size=8, progress=False)
    out = Path(tempfile.mkdtemp(prefix="assocvae-app-")) / "vae.npz"
    save_skill(vae, out, basis=features.to_config())
    return out


def letter_png(kind: str = "o", side: int = 128, width: int = 4) -> bytes:
    """A drawn letter as the page sends it: black ink on white, PNG."""
    img = np.full((side, side), 255, np.uint8)
    t = np.linspace(0.0, 1.0, 120)
    if kind == "o":
        a = 1.85 * np.pi * t
        pts = np.stack([0.5 + 0.28 * np.cos(a), 0.5 + 0.34 * np.sin(a)], 1)
    elif kind == "c":
        a = 0.3 * np.pi + 1.4 * np.pi * t
        pts = np.stack([0.5 + 0.3 * np.cos(a), 0.5 - 0.32 * np.sin(a)], 1)
    else:  # "l": a vertical bar with a hook
        pts = np.stack([0.5 + 0.1 * t**3, 0.15 + 0.7 * t], 1)
    cv2.polylines(img, [(pts * side * 16).astype(np.int32)], False, 0, width, cv2.LINE_AA, shift=4)
    return cv2.imencode(".png", img)[1].tobytes()


class LiveServer:
    """A uvicorn server on a free loopback port, in a thread."""

    def __init__(self, app):
        import uvicorn

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off"))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)

    def __enter__(self):
        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(10)
        with contextlib.suppress(OSError):
            self.sock.close()
