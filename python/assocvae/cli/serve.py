"""``assocvae serve [--model PATH] [--host 127.0.0.1] [--port 8765]``: the browser demonstration.

Starts the web app of :mod:`assocvae.app` on uvicorn: draw a letter, see the
28x28 input, the pen path and the arm writing it, hide part of the input and
watch CEM complete it. Needs the ``app`` extra (``pip install 'assocvae[app]'``).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

__all__ = ["register", "serve", "DEFAULT_MODEL"]

#: Where ``assocvae run`` (default ``--out report``) leaves the associative VAE.
DEFAULT_MODEL = Path("report") / "models" / "vae.npz"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("serve", help="the browser demonstration: draw a letter, watch the arm write it")
    p.add_argument("--model", help=f"a trained model (default {DEFAULT_MODEL}, made by `assocvae run`)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765, help="port (default 8765)")
    p.add_argument("--threads", type=int, default=1, help="engine threads per request (default 1)")
    p.add_argument("--max-body", type=int, default=None, help="largest request body in bytes (default 2 MiB)")
    p.set_defaults(func=serve)


def serve(args: argparse.Namespace) -> int:
    model = Path(args.model) if args.model else DEFAULT_MODEL
    if not model.is_file():
        if args.model:
            raise FileNotFoundError(f"{model}: no such model file")
        print(
            f"assocvae serve: no model at {DEFAULT_MODEL}; make one with `assocvae run` (about ten minutes; "
            "`assocvae run --quick` in about a minute), or pass --model PATH",
            file=sys.stderr,
        )
        return 1
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port: expected 0..65535, got {args.port}")
    try:
        import uvicorn

        from ..app.server import MAX_BODY_BYTES, create_app
    except ImportError as exc:
        print(
            f"assocvae serve: the web app needs its extra ({exc.name} is missing): pip install 'assocvae[app]'",
            file=sys.stderr,
        )
        return 1
    from ..app import MotionService

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    _quiet_opencv()
    service = MotionService(model, threads=args.threads)
    app = create_app(service, max_body=args.max_body or MAX_BODY_BYTES)
    print(
        f"assocvae serve: model {model}; open http://{args.host}:{args.port}/ (API docs at /docs)",
        flush=True,
    )
    # keep idle connections 30 s (uvicorn's default is 5 s): fewer requests meet a connection the
    # server is just closing
    uvicorn.run(
        app,
        host=args.host,
        port=args.port,
        access_log=False,
        log_level="info",
        timeout_keep_alive=30,
    )
    return 0


def _quiet_opencv() -> None:
    """OpenCV prints its own lines for every corrupt upload; the request log already has one per request."""
    import cv2

    log = getattr(getattr(cv2, "utils", None), "logging", None)
    if log is not None:
        log.setLogLevel(log.LOG_LEVEL_SILENT)
