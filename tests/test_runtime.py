"""Executors (_runtime): serial, threads, process pools; same results in task order, threads really parallel."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from gcode_stiffness import _runtime as chunks
from gcode_stiffness._runtime import SERIAL, ProcessPoolExecutor, ThreadExecutor, default_executor
from gcode_stiffness.errors import ParameterError
from tests.conftest import HANG_GUARD_S


def _square_into(out):
    def run(i):
        out[i * 10 : (i + 1) * 10] = np.arange(i * 10, (i + 1) * 10) ** 2
        return (i, os.getpid(), threading.get_ident())

    return run


def test_threads_write_shared_arrays_and_return_values_in_task_order():
    out = np.zeros(100)
    results = ThreadExecutor(3).map(_square_into(out), range(10))
    assert np.array_equal(out, np.arange(100) ** 2)
    assert [r[0] for r in results] == list(range(10))
    assert {r[1] for r in results} == {os.getpid()}


def test_threads_run_tasks_at_the_same_time():
    """Two tasks that each wait for the other can only finish if two threads run them at once."""
    barrier = threading.Barrier(2, timeout=HANG_GUARD_S)  # serial tasks would wait forever

    def task(i):
        barrier.wait()
        return i

    assert ThreadExecutor(2).map(task, [0, 1]) == [0, 1]


def test_an_error_in_a_thread_surfaces_in_the_caller_with_its_type():
    def run(i):
        if i == 3:
            raise KeyError("task 3")
        return i

    with pytest.raises(KeyError, match="task 3"):
        ThreadExecutor(2).map(run, range(6))


def test_default_executor_is_a_thread_per_core(monkeypatch):
    monkeypatch.setenv(chunks.THREADS_ENV, "3")
    ex = default_executor()
    assert isinstance(ex, ThreadExecutor) and ex.workers == 3 and ex.shares_memory


def test_one_worker_runs_in_this_thread(monkeypatch):
    monkeypatch.setenv(chunks.THREADS_ENV, "1")
    assert default_executor() is SERIAL
    out = np.zeros(100)
    results = default_executor().map(_square_into(out), range(10))
    assert np.array_equal(out, np.arange(100) ** 2)
    assert {r[2] for r in results} == {threading.get_ident()}


def test_every_executor_returns_results_in_task_order():
    tasks = list(range(12))
    expected = [t * t for t in tasks]
    for executor in (SERIAL, ThreadExecutor(3), ProcessPoolExecutor(2)):
        assert executor.map(_square, tasks) == expected, executor.describe()
    assert not ProcessPoolExecutor(2).shares_memory and ThreadExecutor(2).shares_memory


def _square(x: int) -> int:
    return x * x


def test_worker_counts_are_checked():
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ParameterError, match="workers"):
            ThreadExecutor(bad)


def test_executor_arrays_are_plain_writable_arrays():
    a = SERIAL.empty((3, 4), dtype=np.int8)
    assert a.shape == (3, 4) and a.dtype == np.int8 and a.flags.writeable
    assert ThreadExecutor(2).empty(0).shape == (0,)


def test_read_ahead_yields_the_items_in_order_from_another_thread():
    threads = []

    def items():
        for i in range(50):
            threads.append(threading.get_ident())
            yield i

    assert list(chunks.read_ahead(items(), 2)) == list(range(50))
    assert set(threads) == {threads[0]} and threads[0] != threading.get_ident()
    assert list(chunks.read_ahead(iter(range(5)), 0)) == list(range(5))  # 0: the calling thread


def test_read_ahead_raises_the_producers_error_after_the_items_before_it():
    def items():
        yield 1
        yield 2
        raise ValueError("line 3: bad")

    got = []
    with pytest.raises(ValueError, match="line 3: bad"):
        for item in chunks.read_ahead(items(), 1):
            got.append(item)
    assert got == [1, 2]


def test_read_ahead_stops_and_closes_the_producer_when_the_consumer_stops():
    closed = threading.Event()
    made = []

    def items():
        try:
            for i in range(1_000_000):
                made.append(i)
                yield i
        finally:
            closed.set()

    before = threading.active_count()
    ahead = chunks.read_ahead(items(), 2)
    assert next(ahead) == 0
    ahead.close()  # what an error or Ctrl-C in the consumer's loop does
    assert closed.is_set()  # closed in its thread, which has ended (close waits for it)
    assert threading.active_count() == before
    assert len(made) <= 4  # the item handed over, two queued, one waiting to be
