"""Chunked kernels on threads or forked processes (machine.chunks): same results as a plain loop."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from gcode_stiffness.machine import chunks
from gcode_stiffness.machine.chunks import can_fork, map_chunks, shared_empty

needs_fork = pytest.mark.skipif(not can_fork(), reason="forking needs Linux and a single-threaded process")


def _square_into(out):
    def run(i):
        out[i * 10 : (i + 1) * 10] = np.arange(i * 10, (i + 1) * 10) ** 2
        return (i, os.getpid())

    return run


@needs_fork
def test_forked_workers_write_shared_arrays_and_return_values_in_task_order():
    out = shared_empty(100)
    results = map_chunks(_square_into(out), range(10), workers=2, processes=True)
    assert np.array_equal(out, np.arange(100) ** 2)
    assert [r[0] for r in results] == list(range(10))
    pids = {r[1] for r in results}
    assert os.getpid() in pids and len(pids) == 2, "one share ran in a forked child"


@needs_fork
def test_a_failing_child_has_its_chunks_rerun_by_the_parent():
    parent = os.getpid()
    out = shared_empty(100)
    square = _square_into(out)

    def run(i):
        if os.getpid() != parent:
            raise RuntimeError("only in the child")
        return square(i)

    results = map_chunks(run, range(10), workers=2, processes=True)
    assert np.array_equal(out, np.arange(100) ** 2)
    assert {r[1] for r in results} == {parent}


@needs_fork
def test_when_no_process_can_be_forked_the_parent_does_the_work(monkeypatch):
    def no_fork():
        raise OSError(12, "Cannot allocate memory")

    monkeypatch.setattr(os, "fork", no_fork)
    out = shared_empty(100)
    results = map_chunks(_square_into(out), range(10), workers=2, processes=True)
    assert np.array_equal(out, np.arange(100) ** 2)
    assert {r[1] for r in results} == {os.getpid()}


@needs_fork
def test_an_error_in_every_process_surfaces_in_the_parent_with_its_type():
    def run(i):
        if i == 7:
            raise ValueError("chunk 7 is bad")
        return i

    with pytest.raises(ValueError, match="chunk 7 is bad"):
        map_chunks(run, range(10), workers=2, processes=True)


@needs_fork
def test_an_exception_in_the_parent_kills_the_children():
    """Ctrl-C or SIGTERM (raised in the parent) must not leave a worker computing on its own."""
    parent = os.getpid()
    child_pid = shared_empty(1, dtype=np.int64)
    child_pid[0] = 0

    def run(i):
        if os.getpid() != parent:
            child_pid[0] = os.getpid()
            time.sleep(60)
            return i
        deadline = time.monotonic() + 20
        while child_pid[0] == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        raise KeyboardInterrupt

    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        map_chunks(run, range(2), workers=2, processes=True)
    assert child_pid[0] != 0 and time.monotonic() - t0 < 30
    with pytest.raises(ProcessLookupError):  # killed and reaped
        os.kill(int(child_pid[0]), 0)


def test_threads_are_used_when_another_thread_is_running(monkeypatch):
    """Forking a process with other threads could leave a lock held forever in the child."""
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not can_fork()
        out = np.zeros(100)  # not shared: only threads can fill it
        map_chunks(_square_into(out), range(10), workers=2, processes=True)
        assert np.array_equal(out, np.arange(100) ** 2)
    finally:
        stop.set()
        t.join()


def test_one_worker_runs_in_this_process(monkeypatch):
    monkeypatch.setenv(chunks.THREADS_ENV, "1")
    out = np.zeros(100)
    results = map_chunks(_square_into(out), range(10), processes=True)
    assert np.array_equal(out, np.arange(100) ** 2)
    assert {r[1] for r in results} == {os.getpid()}


def test_shared_empty_shapes_and_dtypes():
    a = shared_empty((3, 4), dtype=np.int8)
    assert a.shape == (3, 4) and a.dtype == np.int8 and a.flags.writeable
    assert shared_empty(0).shape == (0,)


def test_allocator_tuning_is_skipped_when_the_environment_chose(monkeypatch):
    monkeypatch.setattr(chunks, "_allocator_tuned", False)
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "1000000")
    assert chunks.tune_allocator() is False
    assert chunks._allocator_tuned is False


@pytest.mark.skipif(
    not __import__("sys").platform.startswith("linux") or __import__("platform").libc_ver()[0] != "glibc",
    reason="mallopt is glibc's",
)
def test_allocator_tuning_applies_once_on_glibc(monkeypatch):
    for key in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setattr(chunks, "_allocator_tuned", False)
    assert chunks.tune_allocator() is True
    assert chunks.tune_allocator() is True  # the second call is a no-op
