"""Letters per second of the motion generation: local threads vs a local Ray instance vs two Ray nodes.

All three on the same cores of this machine (``--cpus``, default 2): the
local path with that many solver threads, a local Ray instance with that
many CPUs (one single-threaded task per chunk), and a two-node cluster on
loopback (``ray start --head`` and ``ray start --address``, ``--cpus``/2 CPUs
each). Each run solves the same synthetic letters into a fresh folder; the
outputs are compared with the local one array by array. Also the per-task
overhead: the round trip of an empty task, and the chunk-size sweep.

    PYTHONPATH=python python benchmarks/bench_cluster.py --letters 4200

Prints one table (and the machine's load average before and after); the
issue's target is at most 10 % overhead at 4,200 letters.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "python"))
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import machine  # noqa: E402  benchmarks/machine.py: processor, load, ISA path, BLAS peaks
from assocvae.data import build_set  # noqa: E402
from assocvae.motions_gen import MotionPairs, generate_motions  # noqa: E402


def letters(n: int):
    from assocvae.data._synthetic import SYNTHETIC_CLASSES as classes

    hs = build_set("synthetic", per_class=int(np.ceil(n / len(classes))), classes=classes, seed=0, progress=False)
    return hs.subset(np.arange(min(n, len(hs))))


def same(a: MotionPairs, b: MotionPairs) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("q", "qd", "xm", "path", "index", "failed_index"))


def timed(fn) -> tuple[float, Any]:
    t0 = time.perf_counter()
    r = fn()
    return time.perf_counter() - t0, r


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_node(args: list, cpus: int) -> subprocess.Popen:
    temp = tempfile.mkdtemp(prefix="rb-", dir="/tmp")
    cmd = [str(Path(sys.executable).with_name("ray")), "start", "--block", "--disable-usage-stats"]
    cmd += ["--num-cpus", str(cpus), "--temp-dir", temp, "--node-ip-address", "127.0.0.1", *args]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parent / "python"), os.environ.get("PYTHONPATH", "")])}
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    p.temp = temp  # type: ignore[attr-defined]
    return p


def stop_node(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
    shutil.rmtree(p.temp, ignore_errors=True)  # type: ignore[attr-defined]


def task_overhead(ray, n: int = 200) -> float:
    noop = ray.remote(num_cpus=1)(lambda: None)
    ray.get([noop.remote() for _ in range(10)])  # workers started
    t0 = time.perf_counter()
    ray.get([noop.remote() for _ in range(n)])
    return (time.perf_counter() - t0) / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--letters", type=int, default=4200)
    ap.add_argument("--cpus", type=int, default=2)
    ap.add_argument("--chunk-size", type=int, default=64)
    ap.add_argument("--no-two-nodes", action="store_true")
    args = ap.parse_args(argv)
    import ray
    from assocvae.cluster import generate_motions_ray

    print(machine.header((1, args.cpus)))
    hs = letters(args.letters)
    work = Path(tempfile.mkdtemp(prefix="bench-cluster-"))
    rows = []
    try:
        t, ref = timed(
            lambda: generate_motions(
                hs, out=work / "local.npz", threads=args.cpus, chunk_size=args.chunk_size, progress=False
            )
        )
        rows.append(("local threads", t, True))
        ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
        try:
            over = task_overhead(ray)
            t, got = timed(
                lambda: generate_motions_ray(hs, out=work / "ray.npz", chunk_size=args.chunk_size, progress=False)
            )
            rows.append(("local Ray instance (started)", t, same(ref, got)))
            t8, got8 = timed(lambda: generate_motions_ray(hs, out=work / "ray8.npz", chunk_size=8, progress=False))
            rows.append(("local Ray instance, chunk 8", t8, same(ref, got8)))
        finally:
            ray.shutdown()
        if not args.no_two_nodes:
            port = free_port()
            nodes = [start_node(["--head", "--port", str(port)], args.cpus // 2)]
            try:
                time.sleep(5)
                nodes.append(start_node(["--address", f"127.0.0.1:{port}"], args.cpus - args.cpus // 2))
                ray.init(address=f"127.0.0.1:{port}", log_to_driver=False, _node_ip_address="127.0.0.1")
                try:
                    deadline = time.time() + 120
                    while ray.cluster_resources().get("CPU", 0) < args.cpus and time.time() < deadline:
                        time.sleep(0.5)
                    over2 = task_overhead(ray)
                    t, got = timed(
                        lambda: generate_motions_ray(
                            hs, out=work / "two.npz", chunk_size=args.chunk_size, progress=False
                        )
                    )
                    rows.append(("two Ray nodes on loopback", t, same(ref, got)))
                finally:
                    ray.shutdown()
            finally:
                for p in reversed(nodes):
                    stop_node(p)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    base = rows[0][1]
    print(f"\n{len(hs)} letters, {args.cpus} CPUs, chunk size {args.chunk_size}\n")
    print("| run | seconds | letters/s | vs local threads | same output |")
    print("| --- | --- | --- | --- | --- |")
    for name, t, ok in rows:
        print(f"| {name} | {t:.1f} | {len(hs) / t:.1f} | {100 * (t / base - 1):+.1f} % | {ok} |")
    print(f"\nempty-task round trip: local instance {1000 * over:.2f} ms", end="")
    print(f", two nodes {1000 * over2:.2f} ms" if not args.no_two_nodes else "")
    print(machine.load_line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
