"""Running a kernel over chunks of poses on a few threads, or on forked processes.

The kernels (stiffness, constraints) work on chunks of a few thousand poses with numpy, which releases the GIL
for its array loops, so a thread per core speeds them up when the arrays are large. How many threads: the
``workers`` argument, else the ``GCODE_STIFFNESS_THREADS`` environment variable, else the CPU count (at most 8).
Worker processes of a pool set the variable to 1, so processes × threads does not oversubscribe the cores. The
chunking, not the thread count, fixes the order of the floating-point operations, so results do not depend on it.

Threads pay for every hand-over of the GIL, and a kernel of many small array operations hands it over at
every operation: on this project's 2-core machine, 2 threads over 4096-element arrays ran *slower* than one
(0.75×; 1.3× at 16384, 2.3× at 65536 elements). Cache-sized chunks are what make the kernels fast on one core,
so :func:`map_chunks` can instead fork worker processes, each running its share of the chunks on one core with
no GIL to share; the outputs go to :func:`shared_empty` arrays (an anonymous shared mapping, written by the
children in place) and each chunk's return value comes back pickled through a pipe. It forks only where that
is safe: on Linux, from a process with no other Python thread (a lock held by another thread would stay locked
in the child forever; the native thread pools of numpy's and scipy's BLAS libraries are fork-aware, and the
children call nothing but numpy array operations). A share that cannot get a process (fork refused) runs in the
parent; a child that fails for any reason (an exception, a signal, a cut-off result) has its chunks run again by
the parent, so an error surfaces there with its own traceback. An exception in the parent (Ctrl-C, the CLI's
SIGTERM) kills the children; a parent killed outright takes them along (``PR_SET_PDEATHSIG``). SIGINT and SIGTERM
are blocked across the fork, so the parent's handlers never run in a child.

The allocator. Each chunk allocates and frees a few hundred numpy temporaries of 64 KB–7 MB. With glibc's
default settings, arrays above the (adaptive) mmap threshold get fresh pages every time, and freed heap above
the trim threshold goes back to the kernel, so the next chunk faults the same memory in again; page faults are
slow on these virtual machines (~2.6 µs a page), and on 1,000,000 steps this cost 0.4 s of 1.9 s (two
processes) and 0.8 s of 3.3 s (one). So the first chunked run raises, once per process, the mmap threshold to
32 MiB and the trim threshold to 128 MiB (``mallopt``): temporaries are reused from the heap, at the price of
keeping up to 128 MiB of freed memory. Nothing is changed when the process already chose its own settings
(``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_`` or ``GLIBC_TUNABLES`` in the environment) or where the C
library is not glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import mmap
import os
import pickle
import platform
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np

T = TypeVar("T")
R = TypeVar("R")

THREADS_ENV = "GCODE_STIFFNESS_THREADS"

#: glibc ``mallopt`` settings for chunked kernels (module docstring): (parameter number, value in bytes).
MALLOC_SETTINGS = ((-3, 32 << 20), (-1, 128 << 20))  # M_MMAP_THRESHOLD, M_TRIM_THRESHOLD
_allocator_tuned: bool | None = None  # the outcome, once tried


def kernel_threads(workers: int | None = None) -> int:
    """Threads for a chunked kernel (module docstring)."""
    if workers:
        return max(1, int(workers))
    env = os.environ.get(THREADS_ENV, "").strip()
    if env.isdigit() and int(env) > 0:
        return int(env)
    return min(os.cpu_count() or 1, 8)


def tune_allocator() -> bool:
    """Let numpy temporaries reuse freed heap memory (module docstring), once per process.

    Returns
    -------
    bool
        Whether the settings are in force (False where the C library is not glibc or the environment chose).
    """
    global _allocator_tuned
    if _allocator_tuned is None:
        _allocator_tuned = _apply_malloc_settings()
    return _allocator_tuned


def _apply_malloc_settings() -> bool:
    if any(os.environ.get(k) for k in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES")):
        return False
    if not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    return all(mallopt(ctypes.c_int(param), ctypes.c_int(value)) == 1 for param, value in MALLOC_SETTINGS)


def run_chunks(run: Callable[[T], None], tasks: Sequence[T], workers: int | None = None) -> None:
    """Call ``run`` on every task, on up to :func:`kernel_threads` threads (in this thread when one is enough)."""
    if len(tasks) > 1:
        tune_allocator()
    n = min(kernel_threads(workers), len(tasks))
    if n <= 1:
        for task in tasks:
            run(task)
        return
    with ThreadPoolExecutor(n) as pool:
        list(pool.map(run, tasks))


def can_fork() -> bool:
    """Whether :func:`map_chunks` may fork here: Linux, and no thread but this one."""
    return sys.platform.startswith("linux") and hasattr(os, "fork") and threading.active_count() == 1


def shared_empty(shape: int | tuple[int, ...], dtype: type | np.dtype = float) -> np.ndarray:
    """An uninitialised array whose memory forked children share (their writes are seen here).

    Parameters
    ----------
    shape : int or tuple of int
    dtype : numpy dtype

    Returns
    -------
    ndarray
        Backed by an anonymous shared mapping, released with the array.
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    dt = np.dtype(dtype)
    count = int(np.prod(shape, dtype=np.int64))
    if count == 0:
        return np.empty(shape, dtype=dt)
    buf = mmap.mmap(-1, count * dt.itemsize)
    return np.frombuffer(buf, dtype=dt, count=count).reshape(shape)


def map_chunks(
    run: Callable[[T], R], tasks: Sequence[T], workers: int | None = None, *, processes: bool = False
) -> list[R]:
    """``[run(t) for t in tasks]``, spread over :func:`kernel_threads` workers, results in task order.

    Parameters
    ----------
    run : callable
        Called once per task. With ``processes``, whatever it writes must go to :func:`shared_empty` arrays
        (other writes stay in the child), and its return value must pickle.
    tasks : sequence
    workers : int, optional
        Workers (default :func:`kernel_threads`).
    processes : bool
        Fork worker processes where :func:`can_fork` (module docstring); threads otherwise.

    Returns
    -------
    list
        The return values, in the order of ``tasks``.
    """
    if len(tasks) > 1:
        tune_allocator()
    n_workers = min(kernel_threads(workers), len(tasks))
    if n_workers <= 1:
        return [run(t) for t in tasks]
    if not (processes and can_fork()):
        with ThreadPoolExecutor(n_workers) as pool:
            return list(pool.map(run, tasks))
    results: list = [None] * len(tasks)
    # interleaved shares: neighbouring chunks cost about the same, so every worker gets a fair part
    shares = [list(range(w, len(tasks), n_workers)) for w in range(n_workers)]
    children: list[tuple[int, int, list[int]]] = []
    local = list(shares[0])
    try:
        for share in shares[1:]:
            try:
                children.append((*_fork_worker(run, tasks, share), share))
            except OSError:  # no process to be had (memory, process limits): this one does the share
                local.extend(share)
        for i in local:
            results[i] = run(tasks[i])
        while children:
            pid, fd, share = children[0]
            payload = _read_all(fd)
            exited_ok = _reap(pid)
            children.pop(0)
            values = _unpickle(payload) if exited_ok else None
            if not isinstance(values, list) or len(values) != len(share):
                values = [run(tasks[i]) for i in share]  # the child failed: run its chunks here
            for i, v in zip(share, values, strict=True):
                results[i] = v
    finally:
        for pid, fd, _ in children:  # only on an exception in this process
            _quietly(os.kill, pid, signal.SIGKILL)
            _quietly(os.waitpid, pid, 0)
            _quietly(os.close, fd)  # may already be closed by _read_all
    return results


def _reap(pid: int) -> bool:
    """Wait for a child; True unless it is known to have failed.

    Where children are reaped automatically (SIGCHLD ignored) its exit status is lost; the complete payload
    it wrote last is then the sign of success (checked by :func:`_unpickle`).
    """
    try:
        _, status = os.waitpid(pid, 0)
    except ChildProcessError:
        return True
    return os.waitstatus_to_exitcode(status) == 0


def _unpickle(payload: bytes) -> object:
    """The child's results, or None for an empty or cut-off payload (a child killed while writing)."""
    if not payload:
        return None
    try:
        return pickle.loads(payload)
    except Exception:  # truncated or corrupt: the parent reruns the share
        return None


def _quietly(fn: Callable, *args) -> None:
    """``fn(*args)``, ignoring OSError (a child already reaped, a descriptor already closed)."""
    try:
        fn(*args)
    except OSError:
        pass


def _fork_worker(run: Callable, tasks: Sequence, share: list[int]) -> tuple[int, int]:
    """Fork a child that runs ``tasks[i]`` for ``i`` in ``share`` and pipes back the pickled results.

    Raises OSError (with no descriptor left open) when no pipe or process can be had.
    """
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    # Signals stay blocked across the fork until the child has its default handlers: a Ctrl-C or SIGTERM in
    # between must not run the parent's handlers (and its finally blocks) in the child.
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, _FORK_SIGNALS)
    try:
        pid = os.fork()
    except OSError:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        os.close(read_fd)
        os.close(write_fd)
        raise
    if pid == 0:  # child: never returns
        code = 1
        try:
            for sig in _FORK_SIGNALS:
                signal.signal(sig, signal.SIG_DFL)
            _die_with_parent(parent)
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
            os.close(read_fd)
            os.environ[THREADS_ENV] = "1"
            data = pickle.dumps([run(tasks[i]) for i in share], protocol=pickle.HIGHEST_PROTOCOL)
            with os.fdopen(write_fd, "wb") as out:
                out.write(data)
            code = 0
        except BaseException:  # the parent runs these chunks again and reports the error
            if os.environ.get("GCODE_STIFFNESS_DEBUG"):
                traceback.print_exc(file=sys.stderr)
        finally:
            os._exit(code)
    signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
    os.close(write_fd)
    return pid, read_fd


_FORK_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """Have the kernel kill this child if the parent dies first (a SIGTERM without a handler, a crash), so no
    worker goes on computing for nobody."""
    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL))
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the request
        os._exit(1)


def _read_all(fd: int) -> bytes:
    """Everything a child writes to its pipe, until it closes it (then the descriptor is closed)."""
    parts = []
    with os.fdopen(fd, "rb") as f:
        while chunk := f.read(1 << 20):
            parts.append(chunk)
    return b"".join(parts)
