"""Where the experiments' independent work items run: here, in local processes, or on Ray.

Every experiment maps a *pure* function ``fn(context, item)`` over seeded work items (requests,
(policy, seed) pairs, folds): the result depends only on the context and the item, never on
which process ran it or when, so every executor returns the same ordered list as the serial
loop. ``context`` is sent once per worker (local: at the worker's start, inherited under fork;
Ray: one object-store copy, deserialised per task); a function may cache what it builds from it
per process (see :func:`per_process`).

* ``local`` (default): ``workers`` processes of a ``multiprocessing`` pool (fork where
  available), or the calling process itself with one worker;
* ``ray``: tasks on a Ray cluster — the one at ``address`` (``HOST:PORT`` of ``ray start
  --head``) or, without it, a local one started for the run with ``workers`` CPUs and shut down
  after it (``pip install .[distributed]``; see ``docs/fleet.md``).

Examples
--------
>>> def scale(k: int, x: int) -> int:
...     return k * x
>>> map_ordered(scale, 3, [1, 2, 5], ExecutorSpec("local", workers=1))
[3, 6, 15]
>>> parse_executor("ray", 2, "10.0.0.5:6379")
ExecutorSpec(kind='ray', workers=2, address='10.0.0.5:6379')
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing as mp
import os
import signal
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

C = TypeVar("C")
T = TypeVar("T")
R = TypeVar("R")
H = TypeVar("H", bound=Hashable)

EXECUTORS: tuple[str, ...] = ("local", "ray")
_log = logging.getLogger("tools.executors")


class ExecutorError(ValueError):
    """An executor that cannot run: unknown kind, bad address, Ray not installed."""


@dataclass(frozen=True)
class ExecutorSpec:
    """Which executor, how many workers, and (Ray) the address of an existing cluster."""

    kind: str = "local"
    workers: int = 1
    address: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ExecutorError(
                f"--executor must be one of {', '.join(EXECUTORS)}, got {self.kind!r}"
            )
        if self.workers < 1:
            raise ExecutorError(f"--workers must be >= 1, got {self.workers}")
        if self.address is not None:
            host, _, port = self.address.rpartition(":")
            if not host or not port.isdigit():
                raise ExecutorError(f"--address must be HOST:PORT, got {self.address!r}")
            if self.kind != "ray":
                raise ExecutorError("--address needs --executor ray")


def parse_executor(kind: str, workers: int, address: str | None = None) -> ExecutorSpec:
    """The spec of the command-line flags (:class:`ExecutorError` names a bad one)."""
    return ExecutorSpec(kind, workers, address)


def add_executor_arguments(parser: argparse.ArgumentParser, workers: bool = True) -> None:
    """``--executor``, ``--address`` (and ``--workers`` unless the command has its own)."""
    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="where work items run: local processes (default) or a Ray cluster",
    )
    parser.add_argument(
        "--address",
        metavar="HOST:PORT",
        help="with --executor ray: an existing cluster (`ray start --head`); else a local one",
    )
    if workers:
        parser.add_argument(
            "--workers", type=int, default=min(2, os.cpu_count() or 1), help="processes (2)"
        )


def map_ordered(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    spec: ExecutorSpec = ExecutorSpec(),
    progress: Callable[[int, int], None] | None = None,
) -> list[R]:
    """``[fn(context, x) for x in items]``, run by ``spec``'s executor, in ``items`` order.

    ``fn`` must be a module-level function (it is pickled by reference); ``progress(done, total)``
    is called as items finish. At the end one line is logged (``tools.executors``, INFO): items,
    wall seconds, and the CPU seconds the items took in whichever process ran them (Ray's
    workers are not the caller's children, so this is where their CPU is seen).
    """
    t0 = time.perf_counter()
    timed = _map_timed(fn, context, items, spec, progress)
    cpu_s = sum(c for _, c in timed)
    _log.info(
        "%s x%d: %d items, %.1f s wall, %.1f s CPU in the items",
        spec.kind,
        spec.workers,
        len(items),
        time.perf_counter() - t0,
        cpu_s,
    )
    return [r for r, _ in timed]


def _map_timed(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    spec: ExecutorSpec,
    progress: Callable[[int, int], None] | None,
) -> list[tuple[R, float]]:
    n = len(items)
    if spec.kind == "ray":
        return _ray_map(fn, context, items, spec, progress)
    if spec.workers <= 1 or n <= 1:
        out = []
        for i, x in enumerate(items):
            out.append(_timed(fn, context, x))
            if progress:
                progress(i + 1, n)
        return out
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
    results: list[tuple[R, float]] = []
    # the context goes to each worker once, at its start (fork: inherited, never pickled), so
    # the objects a worker caches on (per_process, per-object caches) live across its items
    init = (fn, context)
    pool = ctx.Pool(min(spec.workers, n), initializer=_init_worker, initargs=init)
    try:
        for r in pool.imap(_run_in_worker, items):
            results.append(r)
            if progress:
                progress(len(results), n)
        pool.close()  # every result is in: the workers leave on the pool's sentinels
        pool.join()
    finally:
        pool.terminate()  # no-op after join; on an error, ends the workers (SIGTERM)
    return results


def _timed(fn: Callable[[C, T], R], context: C, item: T) -> tuple[R, float]:
    """``fn(context, item)`` and the CPU seconds of this process it took."""
    c0 = time.process_time()
    r = fn(context, item)
    return r, time.process_time() - c0


_WORKER: dict[str, Any] = {}


def _init_worker(fn: Callable[[Any, Any], Any], context: Any) -> None:
    # a forked worker inherits the parent's SIGTERM handler (an asyncio no-op one, say, left by
    # an earlier run in the same process); the pool ends its workers with SIGTERM, so restore
    # the default, or the pool's exit waits forever on a worker that survived it
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _WORKER["fn"], _WORKER["context"] = fn, context


def _run_in_worker(item: Any) -> tuple[Any, float]:
    return _timed(_WORKER["fn"], _WORKER["context"], item)


_CACHE: dict[tuple[str, Hashable], Any] = {}


def per_process(key: str, context: H, build: Callable[[H], R]) -> R:
    """``build(context)``, built once per process for each (``key``, context): a worker's
    network, requests and composers survive across the work items it runs."""
    k = (key, context)
    if k not in _CACHE:
        if len(_CACHE) > 8:
            _CACHE.clear()
        _CACHE[k] = build(context)
    value: R = _CACHE[k]
    return value


def _ray_map(
    fn: Callable[[C, T], R],
    context: C,
    items: Sequence[T],
    spec: ExecutorSpec,
    progress: Callable[[int, int], None] | None,
) -> list[tuple[R, float]]:
    try:
        import ray
    except ImportError:
        raise ExecutorError(
            "--executor ray needs Ray: pip install 'failsentient-swarm[distributed]'"
        ) from None
    started = False
    if not ray.is_initialized():
        opts: dict[str, Any] = {"log_to_driver": False, "logging_level": "WARNING"}
        if spec.address is not None:
            ray.init(address=spec.address, **opts)
        else:
            # "local": a new Ray for this run even if this machine has a cluster (ray start)
            ray.init(address="local", num_cpus=spec.workers, include_dashboard=False, **opts)
        started = True
    try:
        task: Any = ray.remote(num_cpus=1)(_timed)
        ctx_ref = ray.put(context)
        refs = [task.remote(fn, ctx_ref, x) for x in items]
        pending = list(refs)
        while pending:
            _, pending = ray.wait(pending, num_returns=1)
            if progress:
                progress(len(refs) - len(pending), len(refs))
        results: list[tuple[R, float]] = ray.get(refs)
        return results
    finally:
        if started:
            ray.shutdown()
