"""Tables out: per-step tables as CSV or Parquet (streamed chunk by chunk), and small tables as text, CSV or JSON.

The per-step writers (a compiled CSV formatter, polars' Parquet encoder; several times faster than pandas') write
through the package's temp-file-and-rename writer, so an interrupted run leaves no half-written file.
"""

from __future__ import annotations

import collections
import json
import os
from collections.abc import Iterable
from typing import TYPE_CHECKING

from gcode_stiffness.io.atomic import write_atomic, write_via_temp

if TYPE_CHECKING:  # pandas is imported where used: `toolpath` writes CSV without it
    import pandas as pd

    from gcode_stiffness.toolpath import Toolpath

#: Columns of the tool-path table (``gcode-stiffness toolpath``; :data:`gcode_stiffness.toolpath.COLUMNS`).
TOOLPATH_COLUMNS = ("step", "line", "motion", "x", "y", "z", "a", "b", "c", "feed", "t", "tx", "ty", "tz")


def toolpath_csv_header() -> bytes:
    """The header line of :func:`toolpath_csv_rows`."""
    return (",".join(TOOLPATH_COLUMNS) + "\n").encode("ascii")


#: Rows from which :func:`toolpath_csv_rows` formats with the compiled kernel: loading numba costs about a second of
#: CPU, which only long outputs repay (the numpy formatter below it takes about 0.9 µs a row on tiger.nc).
COMPILED_CSV_ROWS = 300_000


def toolpath_csv_rows(path: Toolpath, first_step: int = 0, digits: int = 10, compiled: bool | None = None) -> bytes:
    """A tool path's steps as CSV rows (no header) in :data:`TOOLPATH_COLUMNS` order, numbered from ``first_step``.

    Integers as ``%d``, the motion by name, floats as ``%.{digits}g`` (a, b, c in degrees), NaN as an empty field,
    ±inf as ``inf``/``-inf``: byte for byte ``"%d,%d,%s,%.10g,..." % row`` with ``nan`` removed.

    Parameters
    ----------
    compiled : bool, optional
        Format with the compiled kernel (:mod:`gcode_stiffness.output._csv_text`, over 1 M rows/s) or with numpy's
        array operations (:mod:`gcode_stiffness.output._csv_numpy`, no start-up cost). Default: the kernel when the
        path has :data:`COMPILED_CSV_ROWS` rows or more, or when it is loaded already; the text is the same either
        way.
    """
    import sys

    import numpy as np

    from gcode_stiffness.ncprogram.moves import MOTION_NAMES
    from gcode_stiffness.units import DEG_PER_RAD

    n = len(path)
    floats = np.empty((11, n))
    floats[0:3] = path.poses[:, :3].T
    floats[3:6] = path.poses[:, 3:].T * DEG_PER_RAD  # the same products as Toolpath.to_frame
    floats[6] = path.feed
    floats[7] = path.t
    floats[8:11] = path.tangent.T
    if compiled is None:
        compiled = n >= COMPILED_CSV_ROWS or "gcode_stiffness.output._csv_text" in sys.modules
    if compiled:
        from gcode_stiffness.output._csv_text import csv_rows
    else:
        from gcode_stiffness.output._csv_numpy import csv_rows
    ints = np.empty((2, n), dtype=np.int64)
    ints[0] = np.arange(first_step, first_step + n)
    ints[1] = path.line
    return csv_rows(ints, path.motion, MOTION_NAMES, floats, digits)


def format_frame(frame: pd.DataFrame, fmt: str, float_digits: int | None = None) -> str:
    """Render a DataFrame as an aligned table, CSV or JSON records.

    Machine-readable formats keep 12 significant digits (no silent loss of a programmed coordinate); the table
    shows 7 unless ``float_digits`` says otherwise.
    """
    if float_digits is None:
        float_digits = 7 if fmt == "table" else 12
    if fmt == "csv":
        if len(frame) >= COMPILED_CSV_ROWS // 6 and float_digits <= 12 and _plain_dtypes(frame):
            # the compiled formatter writes what pandas writes, 40× faster (a 1,000,000-row pose table took 43 s)
            from gcode_stiffness.output._csv_text import frame_csv

            text = frame_csv(
                [frame[c].to_numpy() for c in frame.columns], [str(c) for c in frame.columns], float_digits
            )
            if text is not None:
                return text
        return frame.to_csv(index=False, float_format=f"%.{float_digits}g", lineterminator="\n")
    import pandas as pd

    if fmt == "json":
        records = json.loads(frame.to_json(orient="records", double_precision=12))
        return json.dumps(records, indent=2) + "\n"
    with pd.option_context("display.max_rows", None, "display.max_columns", None, "display.width", 250):
        return frame.to_string(index=False, float_format=lambda v: f"{v:.{float_digits}g}") + "\n"


def _plain_dtypes(frame) -> bool:
    """Only numpy floats, integers, booleans and text columns (no nullable or categorical dtypes)."""
    import numpy as np

    for dtype in frame.dtypes:
        if isinstance(dtype, np.dtype) and dtype.kind in "fiub":
            continue
        if str(dtype) in ("object", "str", "string"):
            continue
        return False
    return True


def write_csv_chunks(path: str | os.PathLike[str], frames: Iterable[pd.DataFrame], digits: int = 12) -> None:
    """Write DataFrames (the chunks of one table, same columns) as one CSV file, chunk by chunk, atomically, in the
    text of :class:`CsvTableWriter` (floats ``%.{digits}g``)."""
    import pyarrow as pa

    def fill(handle) -> None:
        writer = CsvTableWriter(handle, digits)
        try:
            for frame in frames:
                writer.write(pa.Table.from_pandas(frame, preserve_index=False))
        finally:
            writer.close()

    write_atomic(path, fill, binary=True)


def write_parquet_chunks(path: str | os.PathLike[str], frames: Iterable[pd.DataFrame]) -> None:
    """Write DataFrames (the chunks of one table) as one Parquet file, chunk by chunk, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    def fill(tmp) -> None:
        writer = None
        # our own handle, closed even when a write fails (a full disk): pyarrow's would stay open with its error
        with open(tmp, "wb") as sink:
            try:
                for frame in frames:
                    table = pa.Table.from_pandas(frame, preserve_index=False)
                    if writer is None:
                        writer = pq.ParquetWriter(sink, table.schema)
                    writer.write_table(table.cast(writer.schema))
            finally:
                if writer is not None:
                    writer.close()

    write_via_temp(path, fill)


# ------------------------------------------------------------------------------------------- per-step tables


#: Significant digits of the floats of ``analyse --csv`` (``%.12g``): a value read back is within half a unit in the
#: twelfth digit of the double written (relative error ≤ 5e-12): 1e-8 mm on a 2,000 mm coordinate, far below what
#: the models resolve in every column's unit (mm, deg, N/µm, µm, s, mm/min, unit-free margins and ratios).
CSV_DIGITS = 12
#: Rows per block of the compiled CSV writer (a task on a thread; about 10 MB of text).
CSV_BLOCK_ROWS = 16_384


def evaluation_table(evaluation, first_step: int = 0):
    """The per-step table of an evaluation (the columns of
    :meth:`~gcode_stiffness.evaluate.results.Evaluation.to_frame`, steps numbered from ``first_step``) as a
    pyarrow Table built from the arrays themselves, without the DataFrame (whose text columns cost ~7 µs a row):
    the float columns are the arrays themselves where they are contiguous (NaN stays NaN), the texts (``motion``,
    ``kind``, ``binding``) dictionary-encoded (int8 codes into ``large_string`` names).
    """
    import numpy as np
    import pyarrow as pa

    from gcode_stiffness.evaluate.kernel import BINDING_NAMES
    from gcode_stiffness.ncprogram.moves import MOTION_NAMES
    from gcode_stiffness.toolpath import STEP_KINDS
    from gcode_stiffness.units import DEG_PER_RAD, N_PER_UM_PER_N_PER_MM

    tp = evaluation.toolpath
    n = len(tp)

    def floats(values):
        return pa.array(np.ascontiguousarray(values, dtype=np.float64))

    def texts(codes, names):
        return pa.DictionaryArray.from_arrays(
            pa.array(np.asarray(codes, dtype=np.int8)), pa.array(list(names), type=pa.large_string())
        )

    codes = getattr(evaluation, "binding_code", None)
    if codes is None:
        binding = pa.array(evaluation.binding, type=pa.large_string()).dictionary_encode()
    else:
        binding = texts(codes, BINDING_NAMES)
    poses = evaluation.poses
    cols: dict[str, object] = {
        "step": pa.array(np.arange(first_step, first_step + n, dtype=np.int64)),
        "line": pa.array(np.asarray(tp.line, dtype=np.int64)),
        "motion": texts(tp.motion, MOTION_NAMES),
        "kind": texts(tp.kind, STEP_KINDS),
        "cutting": pa.array(np.asarray(tp.cutting, dtype=bool)),
        "x": floats(poses[:, 0]),
        "y": floats(poses[:, 1]),
        "z": floats(poses[:, 2]),
        "a": floats(poses[:, 3] * DEG_PER_RAD),
        "b": floats(poses[:, 4] * DEG_PER_RAD),
        "c": floats(poses[:, 5] * DEG_PER_RAD),
        "load_x": floats(evaluation.load_dirs[:, 0]),
        "load_y": floats(evaluation.load_dirs[:, 1]),
        "load_z": floats(evaluation.load_dirs[:, 2]),
        "k_load_N_per_um": floats(evaluation.k_load * N_PER_UM_PER_N_PER_MM),  # the reports' unit, in the name
        "k_min_N_per_um": floats(evaluation.k_min * N_PER_UM_PER_N_PER_MM),
    }
    if evaluation.force_N is not None:
        cols["deflection_um"] = floats(evaluation.deflection_um)
    cols["reachable"] = pa.array(np.asarray(evaluation.reachable, dtype=bool))
    cols["binding"] = binding
    for i in range(6):
        cols[f"L{i + 1}"] = floats(evaluation.lengths[:, i])
    cols["t"] = floats(tp.t)
    cols["feed"] = floats(tp.feed)
    for key, values in evaluation.constraints.items():
        cols[key] = floats(values)
    if evaluation.cutting is not None:  # force [N], deflection and surface error [µm] (docs/cutting.md)
        cols.update({key: floats(values) for key, values in evaluation.cutting.columns().items()})
    return pa.table(cols)


class CsvTableWriter:
    """Per-step tables (pyarrow Tables, same columns, e.g. :func:`evaluation_table`) as one CSV on a binary handle,
    chunk after chunk, the header once, so the bytes are those of one write of the whole table.

    The text is pyarrow's CSV dialect (names and strings in double quotes, booleans ``true``/``false``, a null an
    empty field) with floats as ``%.{digits}g`` (:data:`CSV_DIGITS` by default; NaN an empty field, ±inf
    ``inf``/``-inf``), formatted by the compiled kernel (:mod:`gcode_stiffness.output._csv_text`) in blocks of
    :data:`CSV_BLOCK_ROWS` rows on ``workers`` threads (default: one per core, ``GCODE_STIFFNESS_THREADS``). The text
    does not depend on the number of threads.
    """

    def __init__(self, handle, digits: int = CSV_DIGITS, workers: int | None = None) -> None:
        self.handle = handle
        self.digits = digits
        self.header = True
        self.workers = workers
        self._pool = None
        self._free = None
        self._free_key = None
        self._workers = 1

    def write(self, table) -> None:
        import numpy as np
        import pyarrow as pa

        from gcode_stiffness.output._csv_text import FLOAT, INT, LABEL, RowLayout

        if self.header:
            self.handle.write((",".join(f'"{name}"' for name in table.column_names) + "\n").encode("utf-8"))
            self.header = False
        n = table.num_rows
        if not n:
            return
        kinds, names, quoted, ints, floats, labels = [], [], [], [], [], []
        for field, column in zip(table.schema, table.columns, strict=True):
            t = field.type
            array = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
            if pa.types.is_floating(t):  # a null is NaN: an empty field either way
                kinds.append(FLOAT)
                floats.append(array.to_numpy(zero_copy_only=False).astype(np.float64, copy=False))
                continue
            if column.null_count:
                raise ValueError(f"column {field.name!r} has nulls: no CSV text for them here")
            if pa.types.is_integer(t):
                kinds.append(INT)
                ints.append(array.to_numpy(zero_copy_only=False).astype(np.int64, copy=False))
            elif pa.types.is_boolean(t):
                kinds.append(LABEL)
                names.append(["false", "true"])
                quoted.append(False)
                labels.append(array.to_numpy(zero_copy_only=False).astype(np.int64))
            elif pa.types.is_dictionary(t) or pa.types.is_string(t) or pa.types.is_large_string(t):
                if not pa.types.is_dictionary(t):
                    array = array.dictionary_encode()
                kinds.append(LABEL)
                names.append(array.dictionary.to_pylist())
                quoted.append(True)
                labels.append(array.indices.to_numpy(zero_copy_only=False).astype(np.int64))
            else:
                raise ValueError(f"column {field.name!r}: no CSV text for {t}")
        layout = RowLayout(kinds, names, self.digits, quoted=quoted)
        starts = range(0, n, CSV_BLOCK_ROWS)
        pool = self._threads() if len(starts) > 1 else None
        # One slot (text buffer and blocks) per block in flight, reused: fresh memory costs a page fault per 4 KB on
        # this VM. The caller hands a free slot to each block it submits and takes it back once the block is
        # written, so at most len(slots) blocks are in flight and no task ever waits for one.
        slots = self._slots(layout, (len(ints), len(floats), len(labels)), 2 * self._workers if pool else 1)

        def block(a: int, slot) -> int:
            b = min(n, a + CSV_BLOCK_ROWS)
            out, blocks = slot
            parts = [_rows_of(cols, a, b, block) for cols, block in zip((ints, floats, labels), blocks, strict=True)]
            return layout.format_into(out, *parts)

        if pool is None:
            for a in starts:
                self.handle.write(memoryview(slots[0][0])[: block(a, slots[0])])
            return
        free = list(slots)
        pending = collections.deque()
        try:
            for a in starts:
                if not free:
                    slot, future = pending.popleft()
                    self.handle.write(memoryview(slot[0])[: future.result()])
                    free.append(slot)
                slot = free.pop()
                pending.append((slot, pool.submit(block, a, slot)))
            while pending:
                slot, future = pending.popleft()
                self.handle.write(memoryview(slot[0])[: future.result()])
        finally:
            for _, future in pending:  # an error or an interrupt: the blocks not started are not formatted
                future.cancel()

    def _slots(self, layout, widths: tuple[int, int, int], count: int) -> list:
        """``count`` (text buffer, (ints, floats, labels) blocks) for blocks of :data:`CSV_BLOCK_ROWS` rows, reused
        from the last write when the sizes match."""
        import numpy as np

        key = (layout.buffer_size(CSV_BLOCK_ROWS), widths, count)
        if self._free_key != key:
            self._free = [
                (np.empty(key[0], dtype=np.uint8), tuple(np.zeros((CSV_BLOCK_ROWS, max(1, w)), dtype=dt)
                 for w, dt in zip(widths, (np.int64, np.float64, np.int64), strict=True)))
                for _ in range(count)
            ]  # fmt: skip
            self._free_key = key
        return self._free

    def _threads(self):
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            from gcode_stiffness._runtime import default_workers

            self._workers = self.workers or default_workers()
            if self._workers <= 1:
                return None
            self._pool = ThreadPoolExecutor(self._workers, thread_name_prefix="csv")
        return self._pool

    def close(self) -> None:
        """Stop the formatting threads and free the buffers (the handle is the caller's)."""
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        self._free = self._free_key = None


def _rows_of(columns: list, a: int, b: int, block):
    """Rows ``a:b`` of 1-D columns side by side in ``block`` (rows, ≥ len(columns)), as
    :meth:`~gcode_stiffness.output._csv_text.RowLayout.format_into` takes them: a C-contiguous (b - a, width) view."""
    out = block[: b - a]
    for j, column in enumerate(columns):
        out[:, j] = column[a:b]
    return out


class ParquetTableWriter:
    """Per-step tables (:func:`evaluation_table`) as one Parquet file, chunk after chunk, encoded by polars on its
    own threads while the caller computes the next chunk.

    Why polars and not pyarrow, which writes everything else here: pyarrow's Parquet writer (26.0) encodes the
    columns of a row group one after another on the calling thread (Arrow C++ can encode them in parallel, but
    pyarrow does not expose that option), about 0.35 s per million 35-column rows here, 2.9 M rows/s; polars
    encodes columns in parallel, 0.15 s (issue 20 goal 3: ≥ 5 M rows/s; ``benchmarks/bench_tables.py``). The
    chunks reach polars' streaming sink through a one-chunk queue (so at most two chunks are held) and a polars IO
    source, the public way to feed a sink from Python.

    Snappy-compressed; no column statistics; the texts (``motion``, ``kind``, ``binding``) stored as strings, so
    readers see strings, not categories; an undefined value is NaN, not null. Read back, the table is the
    evaluation's, every float bit for bit (``tests/output/test_csv_text.py``).

    Parameters
    ----------
    path : path-like
        The file to write (the caller's temporary file: :func:`gcode_stiffness.io.atomic.write_via_temp`).
    """

    def __init__(self, path) -> None:
        self.path = os.fspath(path)
        self._queue = None
        self._thread = None
        self._error: BaseException | None = None

    @staticmethod
    def _frame(table):
        """A chunk as a polars DataFrame: the columns shared (no copy), the dictionary-encoded texts as strings,
        each gathered from its few names by its codes (a fifth of the cost of casting polars' categorical)."""
        import polars as pl
        import pyarrow as pa

        texts = {}
        for name, column in zip(table.column_names, table.columns, strict=True):
            if pa.types.is_dictionary(column.type):
                codes = column.combine_chunks()
                names = pl.from_arrow(codes.dictionary).cast(pl.String)
                texts[name] = names.gather(pl.from_arrow(codes.indices)).alias(name)
        if not texts:
            return pl.from_arrow(table)
        frame = pl.from_arrow(table.drop_columns(list(texts)))
        return frame.with_columns(texts.values()).select(table.column_names)

    def write(self, table) -> None:
        """Queue one chunk (a pyarrow Table with the first chunk's columns); waits while the previous one is still
        queued. Raises the sink's error (an ``OSError`` for a full disk) if it has stopped."""
        if self._thread is None:
            self._start(self._frame(table.slice(0, 0)).schema)
        self._put(table)

    def _start(self, schema) -> None:
        import queue
        import threading

        from polars.io.plugins import register_io_source

        self._queue = queue.Queue(maxsize=1)

        def chunks(with_columns, predicate, n_rows, batch_size):
            # polars asks for every column, unfiltered (a sink of the whole frame): the arguments are None
            while (table := self._queue.get()) is not None:
                yield self._frame(table)

        source = register_io_source(chunks, schema=schema)

        def sink() -> None:
            try:
                source.sink_parquet(self.path, compression="snappy", statistics=False, maintain_order=True)
            except BaseException as exc:  # handed to the caller's thread by write() or close()
                self._error = _os_error_of(exc)

        self._thread = threading.Thread(target=sink, name="parquet", daemon=True)
        self._thread.start()

    def _put(self, item) -> None:
        import queue

        while True:
            if self._error is not None:
                raise self._error
            if not self._thread.is_alive():
                raise RuntimeError("the Parquet writer's thread ended before the table did")
            try:
                self._queue.put(item, timeout=0.05)  # a poll, not a limit: the sink may stop meanwhile
                return
            except queue.Full:
                continue

    def close(self) -> None:
        """Write what is queued and finish the file (also after the caller's error, so the thread ends); raises the
        sink's error."""
        thread = self._thread
        if thread is None:
            return
        try:
            if self._error is None:
                self._put(None)
        finally:
            thread.join()
            self._thread = None
        if self._error is not None:
            raise self._error


def _os_error_of(exc: BaseException) -> BaseException:
    """polars reports a failed write as its own error whose text ends with Rust's ``(os error N)``: as the
    ``OSError`` it is, so the command line says ``cannot write: <reason>`` as for every other output."""
    import re

    match = re.search(r"\(os error (\d+)\)", str(exc))
    if match is None or isinstance(exc, OSError):
        return exc
    code = int(match.group(1))
    return OSError(code, os.strerror(code))
