"""Running a kernel over chunks of poses on a few threads.

The kernels (stiffness, constraints) work on chunks of a few thousand poses with numpy, which releases the GIL
for its array loops, so a thread per core speeds them up. How many threads: the ``workers`` argument, else the
``GCODE_STIFFNESS_THREADS`` environment variable, else the CPU count (at most 8). Worker processes of a pool set
the variable to 1, so processes × threads does not oversubscribe the cores. The chunking, not the thread count,
fixes the order of the floating-point operations, so results do not depend on it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")

THREADS_ENV = "GCODE_STIFFNESS_THREADS"


def kernel_threads(workers: int | None = None) -> int:
    """Threads for a chunked kernel (module docstring)."""
    if workers:
        return max(1, int(workers))
    env = os.environ.get(THREADS_ENV, "").strip()
    if env.isdigit() and int(env) > 0:
        return int(env)
    return min(os.cpu_count() or 1, 8)


def run_chunks(run: Callable[[T], None], tasks: Sequence[T], workers: int | None = None) -> None:
    """Call ``run`` on every task, on up to :func:`kernel_threads` threads (in this thread when one is enough)."""
    n = min(kernel_threads(workers), len(tasks))
    if n <= 1:
        for task in tasks:
            run(task)
        return
    with ThreadPoolExecutor(n) as pool:
        list(pool.map(run, tasks))
