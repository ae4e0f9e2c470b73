"""Process pools that are safe to start after torch (or any OpenMP/BLAS library) has threads.

``concurrent.futures.ProcessPoolExecutor`` forks by default on Linux. A child forked from a
process whose OpenMP runtime already started its thread pool can deadlock the first time it
runs a parallel region (GNU libgomp is not fork-safe) -- e.g. a chaos matrix started after a
model was trained in the same process. :func:`process_pool` uses ``forkserver`` (a clean
server process forks the workers) where the platform has it, else ``spawn``; the work must
then be picklable top-level functions and arguments, which every caller's is.

Examples
--------
>>> start_method() in ("forkserver", "spawn")
True
"""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor


def start_method() -> str:
    """``forkserver`` if available, else ``spawn`` (never a plain ``fork``)."""
    return "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"


def process_pool(max_workers: int) -> ProcessPoolExecutor:
    """A :class:`ProcessPoolExecutor` of ``max_workers`` with :func:`start_method`."""
    return ProcessPoolExecutor(max_workers=max_workers, mp_context=mp.get_context(start_method()))
