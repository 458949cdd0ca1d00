"""The ASGI app behind ``assocvae serve``: the page, its static files and the JSON API.

Endpoints (also on the OpenAPI page ``/docs``, schema ``/openapi.json``):

* ``GET /`` -- the page; ``GET /static/{name}`` -- its script and style sheet
  (held in memory; the name is looked up in a fixed table, never used as a path).
* ``GET /api/info`` -- the model and the arm.
* ``POST /api/motion`` -- image -> motion. Body: the PNG/JPEG bytes
  (``Content-Type: image/png``, ``image/jpeg`` or ``application/octet-stream``)
  or JSON ``{"image": "<base64 or data: URL>"}``.
* ``POST /api/complete`` -- image + mask -> CEM completion + motion. Body: JSON
  ``{"image": "<base64>", "mask": [[28 x 28 of 0/1]], "iterations": 20, "samples": 20, "seed": 0}``.

``?csv=true`` adds the joint trajectory and pen path as the CSV text
``assocvae infer`` writes. Every error is JSON ``{"error": "...", "status": N}``.
Bodies above ``max_body`` bytes are refused with 413 from the Content-Length
header, or as soon as the streamed body passes the limit. The work runs in a
thread pool, off the event loop, at most ``workers`` requests at once (first
come, first served); each request is logged in one line.
"""

from __future__ import annotations

import asyncio
import base64
import binascii
import logging
import os
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any, Optional

import orjson
from fastapi import FastAPI, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .service import CEM_LIMITS, EmptyDrawingError, MotionService

__all__ = ["create_app", "MAX_BODY_BYTES", "ApiError"]

#: Default limit on a request body (bytes): a drawn letter as PNG is a few kB.
MAX_BODY_BYTES = 2 * 1024 * 1024
log = logging.getLogger("assocvae.serve")

_STATIC = {"app.js": "text/javascript; charset=utf-8", "style.css": "text/css; charset=utf-8"}
_IMAGE_TYPES = ("image/png", "image/jpeg", "application/octet-stream")
_COMPLETE_FIELDS = {"image", "mask", "iterations", "samples", "seed"}


class ApiError(Exception):
    """An error answered as JSON ``{"error": message, "status": status}``."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


# ---------------------------------------------------------------- response schemas (OpenAPI)
class ErrorResponse(BaseModel):
    error: str = Field(description="what was wrong, naming the field")
    status: int


class Timings(BaseModel):
    preprocess: float = Field(description="decode the upload and preprocess it to 28x28 (ms), as assocvae infer")
    motion: Optional[float] = Field(None, description="encode, decode, basis functions, pen-tip kinematics (ms)")
    completion_and_motion: Optional[float] = Field(None, description="CEM completion, then the motion (ms)")
    links: float = Field(description="forward kinematics of every link for the stick figure (ms)")
    total: float = Field(description="server time of the request's work (ms)")


class CsvFiles(BaseModel):
    joints: str = Field(description="<name>_joints.csv as assocvae infer writes it: phase,q0..q6")
    path: str = Field(description="<name>_path.csv: x,y,z of the pen tip (m, base frame)")


class MotionResponse(BaseModel):
    image: list[float] = Field(description="the 28x28 input the model received, row-major (784)")
    q: list[list[float]] = Field(description="joint angles (T, 7) in rad")
    path: list[list[float]] = Field(description="pen-tip path (T, 3) in m, base frame")
    links: list[list[list[float]]] = Field(description="origins of every link frame per step (T, S + 2, 3), m")
    dt: float = Field(description="seconds per step")
    duration_s: float
    timings_ms: Timings
    csv: Optional[CsvFiles] = None


class CompletionResponse(MotionResponse):
    occluded: list[float] = Field(description="the input with its hidden pixels cleared (784)")
    mask: list[float] = Field(description="the mask (784), 1 = visible")
    recovered: list[float] = Field(description="the completed input: hidden pixels from the decoder (784)")
    iteration_images: list[list[float]] = Field(description="decoded proposal mean after each CEM iteration")
    cost_history: list[float]
    iterations_run: int
    cost: float


class InfoResponse(BaseModel):
    model: Optional[str]
    latent_dim: int
    image_hidden: list[int]
    motion_hidden: list[int]
    assoc_weight: float
    image_side: int
    n_steps: int
    n_basis: int
    dt: float
    duration_s: float
    joints: list[str]
    links: list[str]
    lower: list[float]
    upper: list[float]
    cem_limits: dict
    cem_defaults: dict


_ERRORS: dict[int | str, dict[str, Any]] = {
    400: {
        "model": ErrorResponse,
        "description": "malformed body (not an image, not JSON, bad base64)",
    },
    413: {"model": ErrorResponse, "description": "body larger than the server's limit"},
    415: {"model": ErrorResponse, "description": "unsupported Content-Type"},
    422: {
        "model": ErrorResponse,
        "description": "well-formed but invalid (empty drawing, mask shape, ranges)",
    },
}

_MOTION_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "image/png": {"schema": {"type": "string", "format": "binary"}},
            "image/jpeg": {"schema": {"type": "string", "format": "binary"}},
            "application/json": {
                "schema": {
                    "type": "object",
                    "required": ["image"],
                    "properties": {
                        "image": {
                            "type": "string",
                            "description": "PNG/JPEG bytes, base64 (a data: URL is accepted)",
                        }
                    },
                }
            },
        },
    }
}

_COMPLETE_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {
                    "type": "object",
                    "required": ["image", "mask"],
                    "properties": {
                        "image": {
                            "type": "string",
                            "description": "PNG/JPEG bytes, base64 (a data: URL is accepted)",
                        },
                        "mask": {
                            "type": "array",
                            "description": "visibility of the 28x28 input: 28 rows of 28 (or 784) 0/1, 1 = visible",
                            "items": {},
                        },
                        "iterations": {
                            "type": "integer",
                            "minimum": CEM_LIMITS["iterations"][0],
                            "maximum": CEM_LIMITS["iterations"][1],
                            "default": 20,
                        },
                        "samples": {
                            "type": "integer",
                            "minimum": CEM_LIMITS["samples"][0],
                            "maximum": CEM_LIMITS["samples"][1],
                            "default": 20,
                        },
                        "seed": {"type": "integer", "minimum": 0, "default": 0},
                    },
                }
            }
        },
    }
}


# ---------------------------------------------------------------- helpers
def _json(obj: object, status: int = 200, headers: dict | None = None) -> Response:
    return Response(
        orjson.dumps(obj, option=orjson.OPT_SERIALIZE_NUMPY),
        status_code=status,
        media_type="application/json",
        headers=headers,
    )


def _error(status: int, message: str) -> Response:
    return _json({"error": message, "status": status}, status)


async def _read_body(request: Request, limit: int) -> bytes:
    """The body, refused with 413 from Content-Length or as soon as the stream passes ``limit``."""
    length = request.headers.get("content-length")
    if length is not None:
        try:
            n = int(length)
        except ValueError:
            raise ApiError(400, f"Content-Length: not a number ({length[:40]!r})") from None
        if n > limit:
            raise ApiError(413, f"body: {n} bytes, the limit is {limit} bytes")
    chunks, n = [], 0
    async for chunk in request.stream():
        n += len(chunk)
        if n > limit:
            raise ApiError(413, f"body: more than the limit of {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


def _json_object(body: bytes) -> dict:
    if not body:
        raise ApiError(400, "body: empty; expected a JSON object")
    try:
        obj = orjson.loads(body)
    except orjson.JSONDecodeError as exc:
        raise ApiError(400, f"body: not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise ApiError(422, f"body: expected a JSON object, got a JSON {type(obj).__name__}")
    return obj


def _b64_image(value: object) -> bytes:
    if not isinstance(value, str):
        raise ApiError(
            422,
            f"image: expected a base64 string (or data: URL), got a JSON {type(value).__name__}",
        )
    if value.startswith("data:"):
        head, sep, value = value.partition(",")
        if not sep or ";base64" not in head:
            raise ApiError(400, "image: a data: URL must be base64 (data:image/png;base64,...)")
    try:
        return base64.b64decode(value, validate=True)
    except (binascii.Error, ValueError) as exc:
        raise ApiError(400, f"image: not valid base64 ({exc})") from None


def _media_type(request: Request) -> str:
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


def _status_of(exc: Exception) -> int:
    if isinstance(exc, EmptyDrawingError):
        return 422
    msg = str(exc)
    if msg.startswith("image:"):  # unreadable or not an image
        return 400
    return 422


def _timing_header(timings: dict) -> dict:
    return {"Server-Timing": ", ".join(f"{k};dur={v:.3f}" for k, v in timings.items())}


class _RequestLog:
    """ASGI middleware: one log line per HTTP request (client, method, path, status, bytes, ms)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()
        state = {"status": 0, "bytes": 0}

        async def send_logged(message: Message) -> None:
            if message["type"] == "http.response.start":
                state["status"] = message["status"]
            elif message["type"] == "http.response.body":
                state["bytes"] += len(message.get("body", b""))
            await send(message)

        try:
            await self.app(scope, receive, send_logged)
        finally:
            client = scope.get("client") or ("-", 0)
            log.info(
                "%s %s %s %d %dB %.1fms",
                client[0],
                scope["method"],
                scope["path"],
                state["status"],
                state["bytes"],
                1000 * (time.perf_counter() - t0),
            )


# ---------------------------------------------------------------- the app
def create_app(
    service: MotionService | str | Path,
    *,
    max_body: int = MAX_BODY_BYTES,
    warm_up: bool = True,
    workers: int | None = None,
) -> FastAPI:
    """The FastAPI app for ``service`` (a :class:`MotionService` or a model path).

    ``workers``: requests computed at once (default: the number of CPUs); the
    others wait their turn first come, first served, so that under load no
    request starves while many threads share the cores.
    """
    if not isinstance(service, MotionService):
        service = MotionService(service)
    workers = (os.cpu_count() or 1) if workers is None else workers
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ValueError(f"workers: expected an int >= 1, got {workers!r}")
    if warm_up:
        service.warm_up()
    turns = asyncio.Semaphore(workers)
    if not isinstance(max_body, int) or isinstance(max_body, bool) or max_body < 1024:
        raise ValueError(f"max_body: expected an int >= 1024 bytes, got {max_body!r}")
    pkg = resources.files("assocvae.app") / "static"
    page = (pkg / "index.html").read_bytes()
    static = {name: ((pkg / name).read_bytes(), media) for name, media in _STATIC.items()}

    app = FastAPI(
        title="assocvae",
        version=_version(),
        description=(
            "Draw a letter, get the Baxter arm motion that writes it (associative VAE, AAAI-17); hide part of "
            "the 28x28 input and the cross-entropy method completes it. Errors are JSON {error, status}."
        ),
    )
    app.state.service = service
    app.add_middleware(_RequestLog)

    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError) -> Response:
        return _error(exc.status, exc.message)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> Response:
        return _error(exc.status_code, str(exc.detail))

    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError) -> Response:
        parts = [f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg')}" for e in exc.errors()]
        return _error(422, "; ".join(parts) or "invalid request")

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> Response:
        log.exception("internal error on %s %s", request.method, request.url.path)
        return _error(500, f"internal error ({type(exc).__name__}); the server goes on serving")

    async def run(fn: Callable[..., Any], *args: Any, **kw: Any) -> Any:
        try:
            async with turns:
                return await run_in_threadpool(fn, *args, **kw)
        except (ValueError, TypeError) as exc:
            raise ApiError(_status_of(exc), str(exc)) from None

    @app.get("/", include_in_schema=False)
    async def index() -> Response:
        return Response(page, media_type="text/html; charset=utf-8")

    @app.get("/static/{name}", include_in_schema=False)
    async def static_file(name: str) -> Response:
        if name not in static:
            raise ApiError(404, f"no static file {name[:60]!r}")
        body, media = static[name]
        return Response(body, media_type=media, headers={"Cache-Control": "no-cache"})

    @app.get("/api/info", response_model=InfoResponse, summary="The model and the arm")
    async def info() -> Response:
        return _json(service.info())

    @app.post(
        "/api/motion",
        response_model=MotionResponse,
        responses=_ERRORS,
        openapi_extra=_MOTION_BODY,
        summary="Image -> motion (preprocessed as assocvae infer does)",
    )
    async def motion(
        request: Request, csv: bool = Query(False, description="add the CSV files infer writes")
    ) -> Response:
        media = _media_type(request)
        if media != "application/json" and media not in _IMAGE_TYPES:
            raise ApiError(
                415,
                f"Content-Type: {media or 'missing'} is not supported; send image/png, "
                'image/jpeg or application/json {"image": base64}',
            )
        body = await _read_body(request, max_body)
        if media == "application/json":
            obj = _json_object(body)
            extra = set(obj) - {"image"}
            if extra:
                raise ApiError(422, f'body: unknown field(s) {sorted(extra)}; expected {{"image": base64}}')
            if "image" not in obj:
                raise ApiError(422, 'image: missing (expected {"image": base64})')
            data = _b64_image(obj["image"])
        else:
            data = body
        out = await run(service.motion, data, csv=csv)
        return _json(out, headers=_timing_header(out["timings_ms"]))

    @app.post(
        "/api/complete",
        response_model=CompletionResponse,
        responses=_ERRORS,
        openapi_extra=_COMPLETE_BODY,
        summary="Image + mask -> CEM completion of the hidden pixels -> motion",
    )
    async def complete(
        request: Request, csv: bool = Query(False, description="add the CSV files infer writes")
    ) -> Response:
        media = _media_type(request)
        if media != "application/json":
            raise ApiError(415, f"Content-Type: {media or 'missing'} is not supported; send application/json")
        obj = _json_object(await _read_body(request, max_body))
        extra = set(obj) - _COMPLETE_FIELDS
        if extra:
            raise ApiError(422, f"body: unknown field(s) {sorted(extra)}; expected {sorted(_COMPLETE_FIELDS)}")
        for key in ("image", "mask"):
            if key not in obj:
                raise ApiError(422, f"{key}: missing")
        data = _b64_image(obj["image"])
        kw = {k: obj[k] for k in ("iterations", "samples", "seed") if k in obj}
        out = await run(service.complete, data, obj["mask"], csv=csv, **kw)
        return _json(out, headers=_timing_header(out["timings_ms"]))

    return app


def _version() -> str:
    from .. import __version__

    return __version__ or "dev"
