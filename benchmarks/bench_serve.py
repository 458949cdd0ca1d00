#!/usr/bin/env python
"""Speed of the web app (``assocvae serve``) on loopback, against the targets of issue 14.

    PYTHONPATH=python python benchmarks/bench_serve.py [--model report/models/vae.npz] [--browser] [--out FILE]

1. Server time per request, read from the ``timings_ms`` of sequential HTTP
   requests to a live server (a separate ``assocvae serve`` process):
   image -> motion (preprocess as ``infer``, encode, decode, basis functions,
   kinematics; target: median <= 5 ms) and image + quarter mask -> CEM 20 x 20
   completion -> motion (target: median <= 15 ms); client round trips beside them.
2. Load: 32 concurrent clients (asyncio + httpx, one process), 2,000 image ->
   motion requests: throughput, p50 and p99 latency, errors (target: 0).
3. With ``--browser``: the end-to-end test in headless Chromium, which measures
   stroke end -> path drawn through the page's Performance API (target: median
   <= 50 ms).

Printed with the processor, the load average before and after (the machine may
be shared) and numpy's float32 matmul rate as the machine's BLAS peak. The
images are PNGs of 128 x 128 px, the size the page sends.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"motion_median_ms": 5.0, "cem_median_ms": 15.0, "browser_median_ms": 50.0}


def processor() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def blas_gflops(n: int = 1024, repeats: int = 5) -> float:
    a = np.random.default_rng(0).random((n, n), dtype=np.float32)
    b = np.random.default_rng(1).random((n, n), dtype=np.float32)
    a @ b
    best = min(_timed(lambda: a @ b) for _ in range(repeats))
    return 2 * n**3 / best / 1e9


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def letter_png(side: int = 128) -> bytes:
    import cv2

    img = np.full((side, side), 255, np.uint8)
    a = np.linspace(0.4 * np.pi, 2.2 * np.pi, 100)
    pts = np.stack([0.5 + 0.3 * np.cos(a), 0.5 + 0.36 * np.sin(a)], 1) * side * 16
    cv2.polylines(img, [pts.astype(np.int32)], False, 0, 3, cv2.LINE_AA, shift=4)
    return cv2.imencode(".png", img)[1].tobytes()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(model: Path, port: int, log: Path) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "python"), *filter(None, [env.get("PYTHONPATH")])])
    proc = subprocess.Popen(
        [sys.executable, "-m", "assocvae", "serve", "--model", str(model), "--port", str(port)],
        env=env,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
    )
    import httpx

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"assocvae serve exited with {proc.returncode}: {log.read_text()[-2000:]}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/info", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("assocvae serve did not answer within 60 s")


def pct(v, q) -> float:
    return float(np.percentile(np.asarray(v), q))


def sequential(url: str, png: bytes, n_motion: int, n_cem: int) -> dict:
    import base64

    import httpx
    from assocvae.cem import quarter_mask

    out = {}
    with httpx.Client(base_url=url, timeout=60) as c:
        for _ in range(10):  # warm-up
            c.post("/api/motion", content=png, headers={"content-type": "image/png"}).raise_for_status()
        server, rtt, stages = [], [], {}
        for _ in range(n_motion):
            t0 = time.perf_counter()
            r = c.post("/api/motion", content=png, headers={"content-type": "image/png"})
            rtt.append(1000 * (time.perf_counter() - t0))
            r.raise_for_status()
            t = r.json()["timings_ms"]
            server.append(t["total"])
            for k, v in t.items():
                stages.setdefault(k, []).append(v)
        out["motion"] = {
            "n": n_motion,
            "server_median_ms": statistics.median(server),
            "server_p90_ms": pct(server, 90),
            "round_trip_median_ms": statistics.median(rtt),
            "stage_medians_ms": {k: statistics.median(v) for k, v in stages.items()},
        }
        body = {
            "image": base64.b64encode(png).decode(),
            "mask": quarter_mask(1).astype(int).tolist(),
            "iterations": 20,
            "samples": 20,
        }
        server, rtt, stages = [], [], {}
        for _ in range(n_cem):
            t0 = time.perf_counter()
            r = c.post("/api/complete", json=body)
            rtt.append(1000 * (time.perf_counter() - t0))
            r.raise_for_status()
            t = r.json()["timings_ms"]
            server.append(t["total"])
            for k, v in t.items():
                stages.setdefault(k, []).append(v)
        out["cem_20x20"] = {
            "n": n_cem,
            "server_median_ms": statistics.median(server),
            "server_p90_ms": pct(server, 90),
            "round_trip_median_ms": statistics.median(rtt),
            "stage_medians_ms": {k: statistics.median(v) for k, v in stages.items()},
        }
    return out


async def _load(url: str, png: bytes, clients: int, requests: int) -> dict:
    import httpx
    import orjson

    latencies, errors, server = [], [], []
    next_id = iter(range(requests))

    async def client(c):
        for _ in next_id:
            t0 = time.perf_counter()
            try:
                r = await c.post("/api/motion", content=png, headers={"content-type": "image/png"})
                if r.status_code != 200:
                    errors.append(f"HTTP {r.status_code}: {r.text[:100]}")
                else:
                    server.append(orjson.loads(r.content)["timings_ms"]["total"])
            except httpx.HTTPError as exc:
                errors.append(f"{type(exc).__name__}: {exc}")
            latencies.append(1000 * (time.perf_counter() - t0))

    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=url, timeout=120, limits=limits) as c:
        t0 = time.perf_counter()
        await asyncio.gather(*(client(c) for _ in range(clients)))
        wall = time.perf_counter() - t0
    return {
        "clients": clients,
        "requests": len(latencies),
        "errors": len(errors),
        "first_errors": errors[:3],
        "wall_s": wall,
        "throughput_per_s": len(latencies) / wall,
        "p50_ms": pct(latencies, 50),
        "p99_ms": pct(latencies, 99),
        "max_ms": max(latencies),
        "server_work_p50_ms": pct(server, 50),
        "server_work_p99_ms": pct(server, 99),
    }


def browser() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "timings.json"
        env = dict(os.environ, ASSOCVAE_BROWSER_TIMINGS=str(out))
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "python"), *filter(None, [env.get("PYTHONPATH")])])
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                str(ROOT / "tests" / "test_app_browser.py"),
            ],
            env=env,
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        if not out.exists():
            return {"error": (proc.stdout + proc.stderr)[-1500:]}
        return json.loads(out.read_text())["summary"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--model",
        default="report/models/vae.npz",
        help="a trained model (default report/models/vae.npz)",
    )
    p.add_argument("--motion-requests", type=int, default=300)
    p.add_argument("--cem-requests", type=int, default=100)
    p.add_argument("--clients", type=int, default=32)
    p.add_argument("--load-requests", type=int, default=2000)
    p.add_argument(
        "--browser",
        action="store_true",
        help="also run the headless-Chromium test and report its timings",
    )
    p.add_argument("--out", help="write the figures as JSON here")
    args = p.parse_args(argv)
    model = Path(args.model)
    if not model.is_file():
        print(
            f"no model at {model}: make one with `assocvae run` (or `assocvae run --quick`), or pass --model",
            file=sys.stderr,
        )
        return 2
    sys.path.insert(0, str(ROOT / "python"))
    from assocvae.pipeline import load_skill

    cfg = load_skill(model)[0].config
    res = {
        "processor": processor(),
        "cpus": os.cpu_count(),
        "load_before": os.getloadavg(),
        "blas_float32_gflops": blas_gflops(),
        "model": str(model),
        "architecture": f"784-{'-'.join(map(str, cfg['image_hidden']))}-{cfg['latent_dim']} / "
        f"147-{'-'.join(map(str, cfg['motion_hidden']))}-{cfg['latent_dim']}",
    }
    png = letter_png()
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "serve.log"
        server = start_server(model, port, log)
        try:
            res.update(sequential(url, png, args.motion_requests, args.cem_requests))
            res["load"] = asyncio.run(_load(url, png, args.clients, args.load_requests))
        finally:
            server.terminate()
            server.wait(10)
        lines = log.read_text().splitlines()
        res["server_log_lines"] = sum(" POST /api/" in s or " GET /api/" in s for s in lines)
    if args.browser:
        res["browser"] = browser()
    res["load_after"] = os.getloadavg()

    m, c, ld = res["motion"], res["cem_20x20"], res["load"]
    print(
        f"processor: {res['processor']} ({res['cpus']} CPUs); numpy float32 matmul (BLAS peak): "
        f"{res['blas_float32_gflops']:.1f} GFLOP/s"
    )
    print(f"load average (1, 5, 15 min): before {_la(res['load_before'])}, after {_la(res['load_after'])}")
    print(f"model: {res['model']} ({res['architecture']})")
    print(
        f"image -> motion, server time: median {m['server_median_ms']:.2f} ms, p90 {m['server_p90_ms']:.2f} ms "
        f"(target <= {TARGETS['motion_median_ms']:g} ms: "
        f"{_verdict(m['server_median_ms'], TARGETS['motion_median_ms'])}); "
        f"round trip median {m['round_trip_median_ms']:.2f} ms; stages {_stages(m)}"
    )
    print(
        f"image + mask -> CEM 20 x 20 -> motion, server time: median {c['server_median_ms']:.2f} ms, "
        f"p90 {c['server_p90_ms']:.2f} ms (target <= {TARGETS['cem_median_ms']:g} ms: "
        f"{_verdict(c['server_median_ms'], TARGETS['cem_median_ms'])}); round trip median "
        f"{c['round_trip_median_ms']:.2f} ms; stages {_stages(c)}"
    )
    print(
        f"load: {ld['clients']} clients, {ld['requests']} requests in {ld['wall_s']:.2f} s: "
        f"{ld['throughput_per_s']:.0f} requests/s, p50 {ld['p50_ms']:.1f} ms, p99 {ld['p99_ms']:.1f} ms, "
        f"max {ld['max_ms']:.1f} ms, errors {ld['errors']} (target 0: {'met' if ld['errors'] == 0 else 'MISSED'}); "
        f"server work per request under load p50 {ld['server_work_p50_ms']:.1f} ms, "
        f"p99 {ld['server_work_p99_ms']:.1f} ms" + (f" {ld['first_errors']}" if ld["errors"] else "")
    )
    print(f"server log: {res['server_log_lines']} one-line request records")
    if args.browser:
        b = res["browser"]
        if "error" in b:
            print(f"browser: not measured ({b['error'][-300:]})")
        else:
            s = b["stroke_to_path_ms"]
            f = b.get("stroke_to_frame_ms", {})
            print(
                f"browser: stroke end -> path drawn median {s['median']:.1f} ms over {s['n']} strokes, max "
                f"{s['max']:.1f} ms (target <= {TARGETS['browser_median_ms']:g} ms: "
                f"{_verdict(s['median'], TARGETS['browser_median_ms'])}); to the next frame median "
                f"{f.get('median', float('nan')):.1f} ms"
            )
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=2, default=float))
    return 0


def _la(v) -> str:
    return ", ".join(f"{x:.2f}" for x in v)


def _verdict(value: float, target: float) -> str:
    return "met" if value <= target else f"MISSED by {value - target:.2f} ms ({100 * (value / target - 1):.0f} %)"


def _stages(r) -> str:
    return ", ".join(f"{k} {v:.2f}" for k, v in r["stage_medians_ms"].items() if k != "total")


if __name__ == "__main__":
    sys.exit(main())
