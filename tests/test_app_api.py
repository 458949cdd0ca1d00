"""The web app's JSON API (``assocvae serve``) with FastAPI's in-process client, and on a live server.

Results equal :func:`assocvae.pipeline.image_to_motion` on the image ``assocvae
infer`` would read; the CSV text equals the files ``infer`` writes; every bad
input gets its status and message, and the server keeps serving.
"""

from __future__ import annotations

import base64
import json
import logging
import socket
import struct
import zlib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

pytest.importorskip("fastapi", reason="the web app needs its extra: pip install 'assocvae[app]'")
pytest.importorskip("uvicorn", reason="the web app needs its extra: pip install 'assocvae[app]'")

from app_support import LiveServer, letter_png, model_path  # noqa: E402
from assocvae.app import MotionService, create_app  # noqa: E402
from assocvae.app.service import APP_ILQR_ITERATIONS  # noqa: E402
from assocvae.cem import quarter_mask  # noqa: E402
from assocvae.imageio import decode_image, preprocess_image  # noqa: E402
from assocvae.inference.follow import DEFAULT_ITERATIONS as TRACE_ITERATIONS  # noqa: E402
from assocvae.pipeline import image_to_motion, load_skill  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402

PNG = "image/png"


@pytest.fixture(scope="module")
def service():
    return MotionService(model_path())


@pytest.fixture(scope="module")
def client(service):
    with TestClient(create_app(service)) as c:
        yield c


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode()


def _expected(data: bytes, mask=None):
    """What the pipeline gives for the image infer would read (and, with a mask, infer --occluded-mask)."""
    model, features, arm = load_skill(model_path())
    x = preprocess_image(decode_image(data))[None]
    if mask is None:
        return image_to_motion(
            x,
            model,
            features=features,
            arm=arm,
            ink_match=0,
            trace=TRACE_ITERATIONS,
            ilqr_iterations=APP_ILQR_ITERATIONS,
        ), x
    m = np.asarray(mask, np.float32).reshape(1, -1)
    return image_to_motion(
        x * m,
        model,
        features=features,
        arm=arm,
        masks=m,
        ink_match=0,
        trace=TRACE_ITERATIONS,
        ilqr_iterations=APP_ILQR_ITERATIONS,
    ), x


def test_info(client):
    r = client.get("/api/info")
    assert r.status_code == 200
    info = r.json()
    assert info["joints"][0] == "right_s0" and len(info["joints"]) == 7
    assert info["n_steps"] == 100 and info["dt"] == 0.01 and info["duration_s"] == pytest.approx(1.0)
    assert info["model"] == "vae.npz" and info["image_side"] == 28
    assert info["links"][0] == "base" and info["links"][-1] == "pen tip"


def test_motion_equals_image_to_motion(client):
    data = letter_png("o")
    r = client.post("/api/motion", content=data, headers={"content-type": PNG})
    assert r.status_code == 200, r.text
    out = r.json()
    ref, x = _expected(data)
    np.testing.assert_array_equal(np.asarray(out["image"], np.float32), x[0])
    np.testing.assert_array_equal(np.asarray(out["q"]), ref.q[0])
    np.testing.assert_array_equal(np.asarray(out["path"]), ref.path[0])
    links = np.asarray(out["links"])
    assert links.shape == (100, len(client.get("/api/info").json()["links"]), 3)
    np.testing.assert_allclose(links[:, -1], ref.path[0], atol=1e-12)  # the stick figure ends at the pen
    t = out["timings_ms"]
    assert 0 < t["preprocess"] <= t["total"] and t["motion"] > 0
    assert "preprocess;dur=" in r.headers["server-timing"]
    # a different letter gives a different motion (the comparison can fail)
    other = client.post("/api/motion", content=letter_png("l"), headers={"content-type": PNG}).json()
    assert not np.array_equal(np.asarray(other["path"]), ref.path[0])


def test_json_base64_and_data_url_give_the_same_motion(client):
    data = letter_png("c")
    raw = client.post("/api/motion", content=data, headers={"content-type": "application/octet-stream"}).json()
    b64 = client.post("/api/motion", json={"image": _b64(data)}).json()
    url = client.post("/api/motion", json={"image": "data:image/png;base64," + _b64(data)}).json()
    for k in ("image", "q", "path", "links"):
        assert raw[k] == b64[k] == url[k]


def test_csv_is_what_infer_writes(client, tmp_path):
    from assocvae.cli import main

    data = letter_png("c")
    (tmp_path / "letter.png").write_bytes(data)
    assert (
        main(
            [
                "infer",
                str(tmp_path / "letter.png"),
                "--model",
                str(model_path()),
                "--out",
                str(tmp_path / "plain"),
                "--no-plot",
                "--ink-match",
                "0",
                "--trace",
                str(TRACE_ITERATIONS),
                "--ilqr-iterations",
                str(APP_ILQR_ITERATIONS),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "infer",
                str(tmp_path / "letter.png"),
                "--model",
                str(model_path()),
                "--out",
                str(tmp_path / "occluded"),
                "--no-plot",
                "--ink-match",
                "0",
                "--trace",
                str(TRACE_ITERATIONS),
                "--ilqr-iterations",
                str(APP_ILQR_ITERATIONS),
                "--occluded-mask",
                "q1",
            ]
        )
        == 0
    )
    plain = client.post("/api/motion?csv=true", content=data, headers={"content-type": PNG}).json()["csv"]
    occ = client.post("/api/complete?csv=true", json={"image": _b64(data), "mask": quarter_mask(1).tolist()})
    assert occ.status_code == 200, occ.text
    occ = occ.json()["csv"]
    for folder, files in (("plain", plain), ("occluded", occ)):
        for kind in ("joints", "path"):
            assert files[kind] == (tmp_path / folder / f"letter_{kind}.csv").read_text(), (
                folder,
                kind,
            )
    assert plain["path"] != occ["path"]


def test_completion_equals_image_to_motion_with_mask(client):
    data = letter_png("o")
    mask = np.ones((28, 28))
    mask[4:12, 10:26] = 0
    r = client.post(
        "/api/complete",
        json={
            "image": _b64(data),
            "mask": mask.astype(int).tolist(),
            "iterations": 7,
            "samples": 12,
            "seed": 3,
        },
    )
    assert r.status_code == 200, r.text
    out = r.json()
    model, features, arm = load_skill(model_path())
    x = preprocess_image(decode_image(data))[None]
    m = mask.reshape(1, -1).astype(np.float32)
    ref = image_to_motion(
        x * m,
        model,
        features=features,
        arm=arm,
        masks=m,
        cem_iterations=7,
        cem_samples=12,
        ink_match=0,
        trace=TRACE_ITERATIONS,
        ilqr_iterations=APP_ILQR_ITERATIONS,
        seed=3,
    )
    np.testing.assert_array_equal(np.asarray(out["path"]), ref.path[0])
    np.testing.assert_array_equal(np.asarray(out["q"]), ref.q[0])
    its = np.asarray(out["iteration_images"], np.float32)
    assert its.shape == (7, 784) and out["iterations_run"] == 7
    np.testing.assert_array_equal(its, ref.completions[0].iteration_images.reshape(7, -1))
    rec, occ = np.asarray(out["recovered"], np.float32), np.asarray(out["occluded"], np.float32)
    vis = m[0] == 1
    np.testing.assert_array_equal(rec[vis], x[0][vis])  # visible pixels kept exactly
    assert np.all(occ[~vis] == 0)
    assert out["timings_ms"]["completion_and_motion"] > 0


# --------------------------------------------------------------------------- bad input
def _png_header(width: int, height: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", len(ihdr)) + chunk + struct.pack(">I", zlib.crc32(chunk))


def _blank_png() -> bytes:
    import cv2

    return cv2.imencode(".png", np.full((120, 120), 255, np.uint8))[1].tobytes()


def _tiny_png() -> bytes:
    import cv2

    return cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1].tobytes()


GOOD = letter_png("o")
Q = quarter_mask(0).astype(int).tolist()

# (label, method, url, request kwargs, status, words in the message)
BAD = [
    (
        "garbage bytes",
        "post",
        "/api/motion",
        dict(content=b"hello, not an image", headers={"content-type": PNG}),
        400,
        "not a PNG or JPEG",
    ),
    (
        "truncated PNG",
        "post",
        "/api/motion",
        dict(content=GOOD[:60], headers={"content-type": PNG}),
        400,
        "not a readable image",
    ),
    (
        "PNG header only",
        "post",
        "/api/motion",
        dict(content=GOOD[:20], headers={"content-type": PNG}),
        400,
        "truncated PNG",
    ),
    (
        "PNG of 100000 x 100000 px",
        "post",
        "/api/motion",
        dict(content=_png_header(100000, 100000), headers={"content-type": PNG}),
        400,
        "4096",
    ),
    (
        "corrupt JPEG",
        "post",
        "/api/motion",
        dict(content=b"\xff\xd8\xff\xe0" + bytes(200), headers={"content-type": "image/jpeg"}),
        400,
        "not a readable",
    ),
    (
        "empty body",
        "post",
        "/api/motion",
        dict(content=b"", headers={"content-type": PNG}),
        400,
        "empty",
    ),
    (
        "empty canvas",
        "post",
        "/api/motion",
        dict(content=_blank_png(), headers={"content-type": PNG}),
        422,
        "draw something first",
    ),
    (
        "4 x 4 image",
        "post",
        "/api/motion",
        dict(content=_tiny_png(), headers={"content-type": PNG}),
        400,
        "at least 8 x 8",
    ),
    (
        "text/plain",
        "post",
        "/api/motion",
        dict(content=b"abc", headers={"content-type": "text/plain"}),
        415,
        "Content-Type",
    ),
    (
        "no Content-Type",
        "post",
        "/api/motion",
        dict(content=b"abc", headers={"content-type": ""}),
        415,
        "Content-Type",
    ),
    (
        "oversized (Content-Length)",
        "post",
        "/api/motion",
        dict(content=b"x" * (2 * 1024 * 1024 + 1), headers={"content-type": PNG}),
        413,
        "limit",
    ),
    (
        "JSON not valid",
        "post",
        "/api/motion",
        dict(content=b'{"image": ', headers={"content-type": "application/json"}),
        400,
        "not valid JSON",
    ),
    ("JSON list", "post", "/api/motion", dict(json=[1, 2]), 422, "expected a JSON object"),
    ("JSON without image", "post", "/api/motion", dict(json={}), 422, "image: missing"),
    ("JSON image a number", "post", "/api/motion", dict(json={"image": 5}), 422, "base64 string"),
    (
        "JSON unknown field",
        "post",
        "/api/motion",
        dict(json={"image": _b64(GOOD), "path": "/etc/passwd"}),
        422,
        "unknown field",
    ),
    (
        "bad base64",
        "post",
        "/api/motion",
        dict(json={"image": "%%%not base64%%%"}),
        400,
        "not valid base64",
    ),
    (
        "data URL not base64",
        "post",
        "/api/motion",
        dict(json={"image": "data:image/png,abc"}),
        400,
        "base64",
    ),
    (
        "csv=maybe",
        "post",
        "/api/motion?csv=maybe",
        dict(content=GOOD, headers={"content-type": PNG}),
        422,
        "csv",
    ),
    (
        "mask 28 x 27",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": [[1] * 27] * 28}),
        422,
        "mask: expected shape (28, 28) or (784,)",
    ),
    (
        "mask of 783",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": [1] * 783}),
        422,
        "mask: expected shape",
    ),
    (
        "mask ragged",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": [[1] * 28, [1]]}),
        422,
        "mask",
    ),
    (
        "mask values 2",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": [[2] * 28] * 28}),
        422,
        "entries must be 0",
    ),
    (
        "mask strings",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": [["a"] * 28] * 28}),
        422,
        "mask",
    ),
    (
        "mask a string",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": "q1"}),
        422,
        "mask",
    ),
    (
        "mask hides all",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": [[0] * 28] * 28}),
        422,
        "every pixel is hidden",
    ),
    (
        "mask missing",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD)}),
        422,
        "mask: missing",
    ),
    (
        "iterations 0",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": Q, "iterations": 0}),
        422,
        "iterations",
    ),
    (
        "iterations 10**9",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": Q, "iterations": 10**9}),
        422,
        "iterations",
    ),
    (
        "samples a string",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": Q, "samples": "20"}),
        422,
        "samples",
    ),
    (
        "iterations 2.5",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": Q, "iterations": 2.5}),
        422,
        "iterations",
    ),
    (
        "seed -1",
        "post",
        "/api/complete",
        dict(json={"image": _b64(GOOD), "mask": Q, "seed": -1}),
        422,
        "seed",
    ),
    (
        "completion of an empty canvas",
        "post",
        "/api/complete",
        dict(json={"image": _b64(_blank_png()), "mask": Q}),
        422,
        "draw something first",
    ),
    (
        "completion as PNG body",
        "post",
        "/api/complete",
        dict(content=GOOD, headers={"content-type": PNG}),
        415,
        "application/json",
    ),
    ("unknown page", "get", "/nothing", {}, 404, "Not Found"),
    ("static outside the table", "get", "/static/server.py", {}, 404, "no static file"),
    ("static path traversal", "get", "/static/..%2F__init__.py", {}, 404, ""),
    ("GET on a POST endpoint", "get", "/api/motion", {}, 405, "Method Not Allowed"),
]


@pytest.mark.parametrize("label,method,url,kw,status,words", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_and_the_server_goes_on(client, label, method, url, kw, status, words):
    r = getattr(client, method)(url, **kw)
    assert r.status_code == status, (label, r.status_code, r.text[:300])
    body = r.json()
    assert body["status"] == status and words in body["error"], (label, body)
    ok = client.post("/api/motion", content=GOOD, headers={"content-type": PNG})
    assert ok.status_code == 200


def test_each_request_is_logged_in_one_line(client, caplog):
    with caplog.at_level(logging.INFO, logger="assocvae.serve"):
        client.get("/api/info")
        client.post("/api/motion", content=b"nope", headers={"content-type": PNG})
    lines = [r.getMessage() for r in caplog.records if r.name == "assocvae.serve"]
    assert len(lines) == 2, lines
    assert "GET /api/info 200" in lines[0] and "POST /api/motion 400" in lines[1]
    assert all("\n" not in s and s.endswith("ms") for s in lines)


def test_openapi_documents_the_endpoints(client):
    spec = client.get("/openapi.json").json()
    assert {"/api/info", "/api/motion", "/api/complete"} <= set(spec["paths"])
    motion = spec["paths"]["/api/motion"]["post"]
    assert {"image/png", "image/jpeg", "application/json"} <= set(motion["requestBody"]["content"])
    assert {"200", "400", "413", "415", "422"} <= set(motion["responses"])
    body = spec["paths"]["/api/complete"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    assert {"image", "mask"} <= set(body["required"])
    assert client.get("/docs").status_code == 200


def test_page_and_static_files(client):
    page = client.get("/")
    assert page.status_code == 200 and '<script src="/static/app.js">' in page.text
    import re

    refs = re.findall(r'(?:src|href)="([^"]*)"', page.text)
    assert refs and all(r.startswith(("/static/", "data:")) for r in refs), refs  # nothing from elsewhere (no CDN)
    js = client.get("/static/app.js")
    assert js.status_code == 200 and js.headers["content-type"].startswith("text/javascript")
    assert "/api/motion" in js.text and "/api/complete" in js.text
    assert client.get("/static/style.css").status_code == 200


# --------------------------------------------------------------------------- a live server
@pytest.fixture(scope="module")
def live(service):
    with LiveServer(create_app(service, max_body=64 * 1024, warm_up=False)) as srv:
        yield srv


def _raw_request(port: int, head: bytes, body_parts, timeout: float = 10.0) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(head)
        for part in body_parts:
            try:
                s.sendall(part)
            except (BrokenPipeError, ConnectionResetError):
                break
        chunks = []
        try:
            while True:
                b = s.recv(65536)
                if not b:
                    break
                chunks.append(b)
                if b"\r\n\r\n" in b"".join(chunks):
                    break
        except (ConnectionResetError, socket.timeout):
            pass
    return b"".join(chunks)


def test_oversized_bodies_are_refused_before_they_are_read_whole(live):
    # a Content-Length of 100 MB with only 1 kB sent: the answer comes without the rest
    head = b"POST /api/motion HTTP/1.1\r\nHost: x\r\nContent-Type: image/png\r\nContent-Length: 100000000\r\n\r\n"
    reply = _raw_request(live.port, head, [b"x" * 1024])
    assert reply.startswith(b"HTTP/1.1 413"), reply[:200]
    # chunked, no length: refused once past the limit (64 kB), though the body never ends
    head = b"POST /api/motion HTTP/1.1\r\nHost: x\r\nContent-Type: image/png\r\nTransfer-Encoding: chunked\r\n\r\n"
    chunk = b"%x\r\n" % 16384 + b"y" * 16384 + b"\r\n"
    reply = _raw_request(live.port, head, [chunk] * 6)
    assert reply.startswith(b"HTTP/1.1 413"), reply[:200]
    assert b"limit" in reply or b"413" in reply
    import httpx

    assert httpx.post(live.url + "/api/motion", content=GOOD, headers={"content-type": PNG}).status_code == 200


def test_concurrent_requests_equal_sequential_ones(live):
    import httpx

    letters = [letter_png(k) for k in "ocl"]
    body = {"image": _b64(letters[0]), "mask": Q, "iterations": 5, "samples": 8}
    with httpx.Client(base_url=live.url, timeout=60) as c:
        ref = [c.post("/api/motion", content=d, headers={"content-type": PNG}).json()["path"] for d in letters]
        ref_c = c.post("/api/complete", json=body).json()["path"]

    def one(i):
        with httpx.Client(base_url=live.url, timeout=60) as c:
            if i % 4 == 3:
                r = c.post("/api/complete", json=body)
                return "c", r.status_code, r.json()["path"]
            r = c.post("/api/motion", content=letters[i % 3], headers={"content-type": PNG})
            return i % 3, r.status_code, r.json()["path"]

    with ThreadPoolExecutor(16) as pool:
        results = list(pool.map(one, range(48)))
    for kind, status, path in results:
        assert status == 200
        assert path == (ref_c if kind == "c" else ref[kind])


# --------------------------------------------------------------------------- the command line
def test_serve_without_a_model_names_the_command_that_makes_one(tmp_path, monkeypatch, capsys):
    from assocvae.cli import build_parser, main

    monkeypatch.chdir(tmp_path)
    assert main(["serve"]) == 1
    err = capsys.readouterr().err
    assert "report/models/vae.npz" in err and "assocvae run" in err
    assert main(["serve", "--model", str(tmp_path / "missing.npz")]) == 1
    assert "no such model file" in capsys.readouterr().err
    args = build_parser().parse_args(["serve"])
    assert (args.host, args.port) == ("127.0.0.1", 8765)


def test_service_refuses_what_is_not_a_model():
    with pytest.raises(TypeError, match="model"):
        MotionService(object())
    with pytest.raises(ValueError, match="max_body"):
        create_app(MotionService(model_path()), max_body=10, warm_up=False)


def test_info_is_json_serialisable(service):
    json.dumps(service.info())


def test_serve_command_starts_answers_and_logs_one_line_per_request(tmp_path):
    import os
    import subprocess
    import sys
    import time

    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    log = tmp_path / "serve.log"
    cmd = [sys.executable, "-m", "assocvae", "serve", "--model", str(model_path()), "--port", str(port)]
    with log.open("w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=dict(os.environ))
        try:
            deadline = time.monotonic() + 60
            while True:
                assert proc.poll() is None, log.read_text()
                try:
                    info = httpx.get(f"http://127.0.0.1:{port}/api/info", timeout=2)
                    break
                except httpx.HTTPError:
                    assert time.monotonic() < deadline, log.read_text()
                    time.sleep(0.1)
            assert info.status_code == 200
            bad = httpx.post(
                f"http://127.0.0.1:{port}/api/motion", content=b"\x89PNG\r\n\x1a\nbroken", headers={"content-type": PNG}
            )
            assert bad.status_code == 400
            ok = httpx.post(f"http://127.0.0.1:{port}/api/motion", content=GOOD, headers={"content-type": PNG})
            assert ok.status_code == 200
        finally:
            proc.terminate()
            proc.wait(20)
    text = log.read_text()
    assert f"open http://127.0.0.1:{port}/" in text
    lines = [s for s in text.splitlines() if "assocvae.serve 127.0.0.1" in s]
    assert len(lines) == 3, text
    assert " POST /api/motion 400 " in lines[1] and " POST /api/motion 200 " in lines[2]
    assert "IHDR" not in text and "grfmt_png" not in text  # OpenCV's own messages are silenced


def test_an_internal_error_is_answered_and_the_server_goes_on(service, monkeypatch):
    app = create_app(service, warm_up=False)
    calls = {"n": 0}
    real = service.motion

    def flaky(data, **kw):
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("engine hiccup")
        return real(data, **kw)

    monkeypatch.setattr(service, "motion", flaky)
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.post("/api/motion", content=GOOD, headers={"content-type": PNG})
        assert r.status_code == 500 and r.json() == {
            "error": "internal error (RuntimeError); the server goes on serving",
            "status": 500,
        }
        assert c.post("/api/motion", content=GOOD, headers={"content-type": PNG}).status_code == 200
