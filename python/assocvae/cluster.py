"""Motion generation on a Ray cluster (the optional extra ``cluster``).

``generate_motions(..., ray=ADDRESS)`` (``assocvae motions generate --ray``,
``assocvae run --ray``) cuts the letters into the chunks of the local path,
sends every chunk that is not on disk yet as one Ray task running the C++
batch solver (``assocvae._motion_pairs._solve_chunk``) with the CPUs Ray
gave that task, and saves each chunk into ``<out>.parts/chunk-NNNNN.npz`` as
soon as it comes back, with the local path's keys (the settings' fingerprint,
the chunk's bounds and the digest of its strokes). The pairs are then
assembled by the local path itself from those chunks, so the result is the
local run's for any cluster and chunk size, and a Ray run and a local run
resume each other's chunks.

``ADDRESS``: ``"local"`` (or ``True``) starts a Ray instance on this machine
for the run and stops it after; ``"auto"`` joins the cluster this machine is
part of (``ray start``); ``"HOST:PORT"`` (the head node's GCS port, 6379 by
default) or ``"ray://HOST:PORT"`` (Ray Client) joins that cluster. When the
program has already called ``ray.init``, that session is used as it is.

Failures: a task whose worker or node dies is run again by Ray (``max_retries``);
a letter whose solve fails is listed in ``failed_index``/``failed_reason`` as
in a local run; a stopped driver started again reuses every saved chunk.
"""

from __future__ import annotations

import os
import socket
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from collections.abc import Mapping

    import numpy as np
    from numpy.typing import ArrayLike

    from ._motion_pairs import MotionPairs, _Plan
    from .data import HandwritingSet
    from .ilqr import SolverOptions, WritingCost
    from .robot import Arm

__all__ = ["ClusterError", "require_ray", "ray_session", "generate_motions_ray", "INSTALL_HINT"]

INSTALL_HINT = "pip install 'assocvae[cluster]'  (from a checkout: pip install '.[cluster]')"

#: Ray's own retries of a task whose worker process or node died.
TASK_RETRIES = 5


class ClusterError(RuntimeError):
    """Ray is missing, the cluster cannot be reached, or its workers cannot run assocvae."""


def require_ray(what: str = "this command") -> Any:
    """Import and return :mod:`ray`; :class:`ClusterError` saying how to install it when it is missing."""
    try:
        import ray
    except ImportError as exc:
        raise ClusterError(
            f"{what} needs Ray, which is not installed ({exc}); install the optional extra: {INSTALL_HINT}"
        ) from None
    return ray


def _address(address: str | bool | None) -> str | None:
    """None for a local instance, else the address to join."""
    if address is None or address is True or address == "local" or address == "":
        return None
    if not isinstance(address, str):
        raise TypeError(f"ray: expected an address string, 'local', 'auto' or True, got {address!r}")
    return address


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A plain ``HOST:PORT`` must accept a TCP connection (Ray itself waits a minute before it gives up)."""
    if address == "auto":
        return
    hostport = address[len("ray://") :] if address.startswith("ray://") else address
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(
            f"ray address {address!r}: expected 'local', 'auto', HOST:PORT or ray://HOST:PORT (e.g. 127.0.0.1:6379)"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ClusterError(
            f"cannot reach a Ray cluster at {address}: {exc} (start one with `ray start --head --port {port}`, "
            "or join the cluster this machine is in with --ray auto)"
        ) from None


@contextmanager
def ray_session(address: str | bool | None = None, *, num_cpus: int | None = None) -> Iterator[Any]:
    """Connect to Ray for the ``with`` block and yield the :mod:`ray` module.

    ``address``: None / ``"local"`` / True start a local instance (with
    ``num_cpus`` CPUs, default all) that is shut down at the end; ``"auto"``,
    ``HOST:PORT`` or ``ray://HOST:PORT`` join an existing cluster (disconnected
    at the end, the cluster goes on). A program that already called
    ``ray.init`` keeps its session.
    """
    ray = require_ray("running on Ray")
    if ray.is_initialized():
        yield ray
        return
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report leaves this machine
    join = _address(address)
    if join is not None:
        _check_reachable(join)
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if join is None:
        kw["_node_ip_address"] = "127.0.0.1"  # a local instance: all its traffic on loopback
        if num_cpus is not None:
            kw["num_cpus"] = int(num_cpus)
    else:
        kw["address"] = join
        if join.split("://")[-1].rsplit(":", 1)[0] in ("127.0.0.1", "localhost"):
            kw["_node_ip_address"] = "127.0.0.1"  # a cluster on loopback: this driver is reached there too
        if num_cpus is not None:
            raise ValueError("ray_cpus: only for a local instance; a joined cluster has the CPUs its nodes offer")
    try:
        ray.init(**kw)
    except ConnectionError as exc:
        raise ClusterError(f"cannot join the Ray cluster at {join}: {exc}") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def _cluster_cpus(ray: Any) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def _probe() -> dict:
    """Run on a worker: what it has of assocvae (so that a cluster without it fails with a clear message)."""
    import assocvae

    return {"version": assocvae.__version__, "node": socket.gethostname()}


def _solve_task(
    strokes: np.ndarray, arm: Arm, cost: WritingCost, options: SolverOptions, basis: str, n_basis: int
) -> tuple[dict[str, np.ndarray], list[str]]:
    """One chunk on a worker: the batch solver with as many threads as CPUs Ray gave the task."""
    import ray

    from ._motion_pairs import _solve_chunk

    cpus = ray.get_runtime_context().get_assigned_resources().get("CPU", 1)
    return _solve_chunk(strokes, arm, cost, options, basis, n_basis, max(1, int(round(cpus))))


def generate_motions_ray(
    dataset: HandwritingSet | Mapping[str, ArrayLike] | str | os.PathLike,
    *,
    ray: str | bool | None = "local",
    ray_cpus: int | None = None,
    cpus_per_task: int = 1,
    out: str | os.PathLike | None = None,
    progress: bool = True,
    resume: bool = True,
    keep_parts: bool = False,
    **settings: Any,
) -> MotionPairs:
    """:func:`assocvae.motions_gen.generate_motions` with the chunks solved as Ray tasks.

    ``ray``: where (module docstring); ``ray_cpus``: CPUs of a local instance
    (default all); ``cpus_per_task``: CPUs (and solver threads) each chunk's
    task asks for. ``settings``: the other keyword arguments of
    ``generate_motions`` (``arm``, ``cost``, ``options``, ``basis``, ``n_basis``,
    ``chunk_size``, ``max_mean_error_mm``, ``max_max_error_mm``; ``threads`` is
    ignored: each task uses its CPUs). Returns the same :class:`MotionPairs`
    as the local path, bit for bit.
    """
    from ._motion_pairs import _generate_local, _plan
    from ._validate import check_int

    cpus_per_task = check_int(cpus_per_task, "cpus_per_task", min_value=1)
    if ray_cpus is not None:
        ray_cpus = check_int(ray_cpus, "ray_cpus", min_value=1)
    settings.pop("threads", None)
    settings.pop("ray", None)
    unknown = sorted(set(settings) - {"arm", "cost", "options", "basis", "n_basis", "chunk_size"} - _THRESHOLDS)
    if unknown:
        raise TypeError(f"generate_motions_ray: unknown settings {unknown}")
    require_ray("generate_motions(ray=...)")
    keyed: dict[str, Any] = {k: settings.get(k) for k in ("arm", "cost", "options")}
    plain: dict[str, Any] = {"basis": "sigmoid", "n_basis": 20, "chunk_size": 256, **{k: None for k in _THRESHOLDS}}
    plain.update({k: v for k, v in settings.items() if k in plain})
    tmp = None
    if out is None:  # the chunks still go to disk, in a folder of our own
        tmp = tempfile.TemporaryDirectory(prefix="assocvae-ray-")
        out = Path(tmp.name) / "pairs.npz"
    try:
        plan = _plan(dataset, out=out, threads=0, **keyed, **plain)
        done = plan.finished() if resume else None
        if done is not None:
            return done
        if not resume and plan.out is not None and plan.out.exists():
            plan.out.unlink()  # --restart: the assembly below must not return the old file
        assert plan.parts is not None
        plan.parts.mkdir(parents=True, exist_ok=True)
        todo = []
        done_letters = 0
        for c, b, e in plan.bounds():
            if resume and plan.load_chunk(c, b, e) is not None:
                done_letters += e - b
            else:
                todo.append((c, b, e))
        if todo:
            with ray_session(ray, num_cpus=ray_cpus) as rt:
                _run_chunks(rt, plan, todo, cpus_per_task, progress, done_letters)
        # every chunk is on disk now: the local path assembles them (and would solve any that went missing)
        return _generate_local(plan, progress=False, resume=True, keep_parts=keep_parts)
    finally:
        if tmp is not None:
            tmp.cleanup()


_THRESHOLDS = frozenset({"max_mean_error_mm", "max_max_error_mm"})


def _run_chunks(
    ray: Any, plan: _Plan, todo: list[tuple[int, int, int]], cpus_per_task: int, progress: bool, done_letters: int
) -> None:
    """Submit the missing chunks, at most a few per CPU in flight, and save each one as it completes."""
    probe = ray.remote(num_cpus=0)(_probe)
    try:
        ray.get(probe.remote(), timeout=300)
    except Exception as exc:  # noqa: BLE001 - any failure here means the workers cannot run the solver
        raise ClusterError(
            f"the Ray workers cannot import assocvae ({type(exc).__name__}: {str(exc).splitlines()[-1]}); "
            f"install the same assocvae on every node: {INSTALL_HINT}"
        ) from None
    if _cluster_cpus(ray) < cpus_per_task:
        raise ClusterError(
            f"cpus_per_task {cpus_per_task}: the cluster has only {_cluster_cpus(ray)} CPUs; "
            "no task could ever be scheduled"
        )
    task = ray.remote(num_cpus=cpus_per_task, max_retries=TASK_RETRIES, retry_exceptions=False)(_solve_task)
    # the object store holds the arm and the settings once, each task gets references
    shared = [ray.put(x) for x in (plan.arm, plan.cost, plan.options)]
    window = max(2, 2 * _cluster_cpus(ray) // cpus_per_task)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=plan.S.shape[0], initial=done_letters, desc="motions (ray)", unit="letter")
    pending: dict[Any, tuple[int, int, int]] = {}
    queue = list(todo)
    try:
        while queue or pending:
            while queue and len(pending) < window:
                c, b, e = queue.pop(0)
                ref = task.remote(plan.S[b:e], *shared, plan.basis, plan.n_basis)
                pending[ref] = (c, b, e)
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                c, b, e = pending.pop(ref)
                plan.save_chunk(c, b, e, ray.get(ref))
                if bar is not None:
                    bar.update(e - b)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if bar is not None:
            bar.close()
