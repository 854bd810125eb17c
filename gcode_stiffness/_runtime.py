"""Where work runs: executors the caller chooses.

Nothing in the library starts threads or processes on its own: a function that can spread work takes an
``executor`` (default :data:`SERIAL`, the calling thread), and the caller decides — the command line passes
:func:`default_executor`, an embedding application what suits it. Every executor's :meth:`Executor.map` returns
the results **in task order**, and a task's numbers depend only on its inputs, never on the executor: results are
bit for bit the same whatever runs them.

Executors
---------
:class:`SerialExecutor` (:data:`SERIAL`)
    The calling thread.
:class:`ThreadExecutor`
    A thread pool. The per-step kernels are compiled (numba) and release the GIL, so threads run chunks of one
    evaluation on every core, writing their rows into arrays the caller allocated; what runs between kernel calls
    (numpy array operations) releases it too, inside each operation.
:class:`ProcessPoolExecutor`, :class:`DaskExecutor`
    Tasks and results travel pickled to a local process pool (``forkserver``: workers do not inherit the
    parent's threads) or a ``dask.distributed`` scheduler; they share no memory, so they run whole programs or
    batches of placement candidates, not chunks of one evaluation. Their workers run kernels on one thread.

:func:`read_ahead` runs a producer (the NC reader and interpolation of a streamed run) in a thread of its own, a
bounded number of items ahead of the consumer, when the caller asks for it: the reader is Python and holds the GIL,
the evaluation's kernels release it, so the two overlap on two cores.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numpy as np

T = TypeVar("T")
R = TypeVar("R")

#: The command line's knob for the number of workers of :func:`default_executor` (a positive whole number).
THREADS_ENV = "GCODE_STIFFNESS_THREADS"


class Executor:
    """Runs independent tasks and returns their results in task order (module docstring).

    Attributes
    ----------
    workers : int
        How many tasks may run at once.
    shares_memory : bool
        Tasks run in this process's memory, so they may write their results into arrays the caller allocated.
    """

    workers: int = 1
    shares_memory: bool = True

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> list[R]:
        """``[fn(t) for t in tasks]``, in task order."""
        raise NotImplementedError

    def empty(self, shape: int | tuple[int, ...], dtype: type | np.dtype = float) -> np.ndarray:
        """An uninitialised array that tasks run by this executor may write into (``numpy.empty``: every executor
        that shares memory shares all of it)."""
        return np.empty(shape, dtype=dtype)

    def describe(self) -> str:
        """In words, for logs and benchmark output."""
        return f"{type(self).__name__}({self.workers})"


class SerialExecutor(Executor):
    """The calling thread."""

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> list[R]:
        return [fn(t) for t in tasks]


#: The default of every library function that takes an executor.
SERIAL = SerialExecutor()


class ThreadExecutor(Executor):
    """A pool of ``workers`` threads (module docstring: the compiled kernels release the GIL)."""

    def __init__(self, workers: int) -> None:
        self.workers = _positive_workers(workers)

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> list[R]:
        n = min(self.workers, len(tasks))
        if n <= 1:
            return [fn(t) for t in tasks]
        with ThreadPoolExecutor(n) as pool:
            return list(pool.map(fn, tasks))


class ProcessPoolExecutor(Executor):
    """A local pool of ``workers`` processes (``forkserver``); tasks and results travel pickled."""

    shares_memory = False

    def __init__(self, workers: int) -> None:
        self.workers = _positive_workers(workers)

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> list[R]:
        if self.workers == 1 or len(tasks) <= 1:
            return [fn(t) for t in tasks]
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor as _Pool

        # forkserver: workers do not inherit the parent's threads (numpy's kernels use some), which fork would
        # copy in an undefined state
        context = multiprocessing.get_context("forkserver")
        n = min(self.workers, len(tasks))
        with _Pool(max_workers=n, mp_context=context) as pool:
            return list(pool.map(fn, tasks, chunksize=max(1, len(tasks) // (4 * n))))


class DaskExecutor(Executor):
    """Tasks on a ``dask.distributed`` scheduler at ``address`` (``tcp://host:8786``); pickled, no shared memory.

    Raises
    ------
    ParameterError
        (on :meth:`map`) naming ``dask_address`` when Dask is not installed or the scheduler cannot be reached.
    """

    shares_memory = False

    def __init__(self, address: str) -> None:
        self.address = str(address)
        self.workers = 0  # unknown until connected

    def describe(self) -> str:
        return f"DaskExecutor({self.address})"

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> list[R]:
        from gcode_stiffness.errors import ParameterError

        try:
            from distributed import Client
        except ImportError:
            raise ParameterError(
                "dask_address", "needs dask.distributed: pip install 'gcode-stiffness[dask]'"
            ) from None
        try:
            client = Client(self.address, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise ParameterError("dask_address", f"cannot reach the scheduler at {self.address}: {exc}") from None
        try:
            futures = client.map(fn, list(tasks), pure=False)
            return client.gather(futures)
        finally:
            client.close()


def _positive_workers(workers: int) -> int:
    from gcode_stiffness.errors import ParameterError

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("workers", f"must be a whole number >= 1, got {workers!r}")
    return workers


def cpu_count() -> int:
    """Usable cores (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def default_workers() -> int:
    """The workers the command line uses: ``GCODE_STIFFNESS_THREADS`` when set to a positive whole number, else
    every usable core (at most 8)."""
    env = os.environ.get(THREADS_ENV, "").strip()
    if env.isdigit() and int(env) > 0:
        return int(env)
    return min(cpu_count(), 8)


def default_executor() -> Executor:
    """What the command line runs chunked kernels on: a thread per core (:func:`default_workers`), or the calling
    thread for one worker."""
    n = default_workers()
    return SERIAL if n <= 1 else ThreadExecutor(n)


def read_ahead(items: Iterable[T], depth: int) -> Iterator[T]:
    """``items`` in their order, produced by a thread of their own up to ``depth`` items ahead of the consumer.

    ``depth`` 0 (or less) iterates ``items`` in the calling thread. An exception of the producer is raised in the
    consumer where the item it prevented would have come (the items before it have been yielded). Closing the
    returned generator (an error or Ctrl-C in the consumer) stops the producer at its next item, closes
    ``items`` in the producer's thread and waits for it, so no thread outlives the iteration.
    """
    if depth <= 0:
        yield from items
        return
    source = iter(items)
    channel: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(entry) -> bool:
        while not stop.is_set():
            try:
                channel.put(entry, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for item in source:
                if not put((0, item)):
                    return
        except BaseException as exc:  # handed to the consumer, which raises it
            put((1, exc))
        else:
            put((2, None))
        finally:
            close = getattr(source, "close", None)
            if close is not None:
                close()

    thread = threading.Thread(target=produce, name="gcode-stiffness-read-ahead", daemon=True)
    thread.start()
    try:
        while True:
            kind, item = channel.get()
            if kind == 0:
                yield item
            elif kind == 1:
                raise item
            else:
                return
    finally:
        stop.set()
        thread.join()
