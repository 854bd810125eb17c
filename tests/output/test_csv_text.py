"""The compiled CSV text (output/_csv_text.py), the tool-path CSV writer and the per-step table writers
(``analyse --csv``/``--parquet``): byte for byte what Python's ``%`` gives.

The reference of the tool-path CSV is the writer ``gcode-stiffness toolpath`` had before (``"%d,%d,%s," + "%.10g," *
11`` per row over ``Toolpath.to_frame()``, with ``nan`` removed), kept here as :func:`reference_rows`; that of the
``analyse`` CSV is a per-row Python writer of the same dialect (:func:`reference_table_csv`).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from gcode_stiffness.output._csv_text import csv_rows, format_g_columns
from gcode_stiffness.output.tables import toolpath_csv_rows
from gcode_stiffness.toolpath import COLUMNS, interpolate
from tests.conftest import SAMPLES, corpus_files

ADVERSARIAL = [
    0.0, -0.0, 1.0, -1.0, 0.5, 2.5, 9.9999999995, 9.99999999949, 0.99999999995, 999999999.95, 9999999999.5,
    1e-4, 9.9999999999e-5, 1e-5, 1e9, 1e10, 1e16, 123456789012.0, 0.1 + 0.2, 1.0 / 3.0, 5e-324, -5e-324, 1e-300,
    1e-290, 1e-299, 1.7976931348623157e308, 1e100, 1e-100, -1e-7, np.nan, np.inf, -np.inf,
    0.125, 0.375, 1.5, -2.5, 9.5, 99.5, 0.95, 5e-5, 1e22, 1e23, 2.0**60, 2.0**-30, 1e15 - 0.5, 999999999999.5,
]  # fmt: skip


def _values(seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # random magnitudes, short decimals (coordinates), and 11-digit decimals ending in 5 (ties at 10 digits)
    ties = [float(f"{m}5e{e}") for m in range(100_000_000, 100_000_050) for e in range(-12, -2)]
    return np.concatenate(
        [
            rng.normal(size=20_000) * 10.0 ** rng.integers(-15, 15, 20_000),
            rng.integers(-(10**6), 10**6, 5_000) / 1000.0,
            np.array(ADVERSARIAL),
            np.array(ties),
            rng.integers(1, 2**20, 5_000) / 2.0 ** rng.integers(1, 12, 5_000),
            10.0 ** rng.integers(-300, 300, 2_000) * (1 + rng.integers(-3, 4, 2_000) * 2.0**-52),
        ]
    )


@pytest.mark.parametrize("precision", [1, 3, 7, 10, 12, 15])
def test_every_value_is_pythons_percent_g(precision):
    values = _values()
    got = format_g_columns(values[None, :], precision)[0]
    expected = [("%.*g" % (precision, v)).replace("nan", "") for v in values]  # noqa: UP031 (C's %g is the spec)
    assert got == expected


def test_rows_equal_the_python_rows():
    rng = np.random.default_rng(2)
    n = 3000
    floats = np.where(rng.random((11, n)) < 0.05, np.nan, rng.normal(size=(11, n)) * 100)
    ints = np.stack([np.arange(n) + 10**12, rng.integers(-5, 10**6, n)])
    labels = rng.integers(0, 3, n)
    names = ("rapid", "feed", "dwell")
    row = "%d,%d,%s," + ",".join(["%.10g"] * 11) + "\n"
    expected = "".join(row % (ints[0, i], ints[1, i], names[labels[i]], *floats[:, i]) for i in range(n))
    assert csv_rows(ints, labels, names, floats, 10).decode() == expected.replace("nan", "")


def reference_rows(path, first_step: int) -> bytes:
    """The tool-path CSV rows as the writer before the compiled one made them."""
    fmt = "%d,%d,%s," + ",".join(["%.10g"] * 11) + "\n"
    frame = path.to_frame()
    columns = [frame[name].tolist() for name in COLUMNS]
    columns[0] = range(first_step, first_step + len(path))
    return "".join(map(fmt.__mod__, zip(*columns, strict=True))).replace("nan", "").encode()


def _programs():
    from gcode_stiffness import ncprogram
    from gcode_stiffness.errors import NCProgramError

    names = ("arcspiral.ngc", "boat-xyzac.ngc", "daisy.ngc", "helical-thread-milling.gcode", "tiger.nc")
    files = [SAMPLES / "case-study" / "planar-path.nc"] + [f for f in corpus_files() if f.name in names]
    out = []
    for f in files:
        try:
            out.append((f.name, ncprogram.read_program(f)))
        except NCProgramError:  # a corpus file the reader refuses (with its reason) has no tool path to write
            continue
    return out


@pytest.mark.parametrize("compiled", [True, False])
def test_toolpath_rows_equal_the_old_writer(compiled):
    """Both paths of the writer (compiled kernel and Python ``%``) give the old writer's bytes, on the sample and on
    corpus programs (arcs, rapids with no feed, dwells with no tangent, rotary axes)."""
    for name, moves in _programs():
        path = interpolate(moves, step_mm=0.7, chord_tol_mm=0.005)
        assert toolpath_csv_rows(path, 5, compiled=compiled) == reference_rows(path, 5), name


def test_large_frames_are_written_as_pandas_writes_them():
    """format_frame(csv) of a large table goes through the compiled formatter; the text is pandas'
    ``to_csv(float_format="%.12g")`` (floats with NaN and ±inf, -0, integers, booleans, text), and a text that
    needs quoting falls back to pandas."""
    import pandas as pd

    from gcode_stiffness.output.tables import COMPILED_CSV_ROWS, format_frame

    rng = np.random.default_rng(5)
    n = COMPILED_CSV_ROWS // 6 + 10
    x = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, n)
    x[:4] = [np.nan, np.inf, -np.inf, -0.0]
    frame = pd.DataFrame(
        {
            "x": x,
            "i": rng.integers(-(10**12), 10**12, n),
            "ok": rng.random(n) < 0.5,
            "kind": np.array(["strut_length", "singularity", "none"], dtype=object)[rng.integers(0, 3, n)],
        }
    )
    expected = frame.to_csv(index=False, float_format="%.12g", lineterminator="\n")
    assert format_frame(frame, "csv") == expected
    frame["kind"] = "a,b"
    assert format_frame(frame, "csv") == frame.to_csv(index=False, float_format="%.12g", lineterminator="\n")


# ------------------------------------------------------------------------------------ per-step table writers


def reference_table_csv(table, digits: int = 12) -> bytes:
    """The text :class:`~gcode_stiffness.output.tables.CsvTableWriter` promises, one row at a time in Python: names
    and strings in double quotes, integers ``%d``, booleans ``true``/``false``, floats ``%.{digits}g`` with NaN (or a
    null) an empty field."""
    import pyarrow as pa

    def text(v, t) -> str:
        if pa.types.is_floating(t):
            return "" if v is None or v != v else f"%.{digits}g" % v
        if pa.types.is_boolean(t):
            return "true" if v else "false"
        if pa.types.is_integer(t):
            return str(int(v))
        return f'"{v}"'

    types = [f.type for f in table.schema]
    lines = [",".join(f'"{name}"' for name in table.column_names)]
    columns = [table[name].to_pylist() for name in table.column_names]
    for row in zip(*columns, strict=True):
        lines.append(",".join(text(v, t) for v, t in zip(row, types, strict=True)))
    return ("\n".join(lines) + "\n").encode()


def _mixed_table(n: int):
    import pyarrow as pa

    rng = np.random.default_rng(7)
    x = rng.normal(size=n) * 10.0 ** rng.integers(-9, 9, n)
    x[:6] = [np.nan, np.inf, -np.inf, -0.0, 0.5, 1e22]
    y = np.round(rng.normal(size=n) * 1000, 4)  # coordinates with four decimals
    codes = rng.integers(0, 3, n).astype(np.int8)
    names = pa.array(["rapid", "feed", "arc_cw"], type=pa.large_string())
    return pa.table(
        {
            "step": pa.array(np.arange(n, dtype=np.int64) - 3),
            "motion": pa.DictionaryArray.from_arrays(pa.array(codes), names),
            "kind": pa.array(np.array(["contour", "plunge"], dtype=object)[rng.integers(0, 2, n)]),
            "x": pa.array(x),
            "cutting": pa.array(rng.random(n) < 0.5),
            "y": pa.array(y, mask=rng.random(n) < 0.01),  # nulls: empty fields, as NaN
            "line": pa.array(rng.integers(-(2**62), 2**62, n)),
        }
    )


@pytest.mark.parametrize("workers", [1, 3])
def test_table_csv_is_the_stated_text_whatever_the_threads(workers):
    """Several blocks (CSV_BLOCK_ROWS) written in two chunks, one thread or three: the reference text, byte for
    byte."""
    import io

    from gcode_stiffness.output.tables import CSV_BLOCK_ROWS, CsvTableWriter

    table = _mixed_table(2 * CSV_BLOCK_ROWS + 123)
    sink = io.BytesIO()
    writer = CsvTableWriter(sink, workers=workers)
    writer.write(table.slice(0, 1000))
    writer.write(table.slice(1000))
    writer.close()
    assert sink.getvalue() == reference_table_csv(table)


def test_analyse_csv_reads_back_to_the_stated_precision(ingersoll, tmp_path):
    """Every float of the ``analyse`` table read back from the CSV is the double written to within half a unit in
    its twelfth significant digit (the precision docs/outputs.md states), NaN where it was NaN; the other columns
    exactly."""
    import pandas as pd

    from gcode_stiffness.evaluate import Placement
    from gcode_stiffness.evaluate.pipeline import analyse_program
    from gcode_stiffness.output.tables import CsvTableWriter, evaluation_table

    ev = analyse_program(
        SAMPLES / "case-study" / "planar-path.nc", ingersoll, placement=Placement(0, 0, 700)
    ).evaluation
    with open(tmp_path / "s.csv", "wb") as handle:
        writer = CsvTableWriter(handle)
        writer.write(evaluation_table(ev))
        writer.close()
    back, whole = pd.read_csv(tmp_path / "s.csv"), ev.to_frame()
    assert list(back.columns) == list(whole.columns) and len(back) == len(whole)
    for name in whole.columns:
        a, b = back[name].to_numpy(), whole[name].to_numpy()
        if b.dtype.kind != "f":
            assert np.array_equal(a.astype(b.dtype), b), name
            continue
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        ok = np.isfinite(b) & (b != 0)
        half_unit = 0.5 * 10.0 ** (np.floor(np.log10(np.abs(b[ok]))) - 11)
        assert np.all(np.abs(a[ok] - b[ok]) <= half_unit * (1 + 1e-9)), name
        assert np.array_equal(a[~ok & ~np.isnan(b)], b[~ok & ~np.isnan(b)]), name


def test_parquet_reads_back_as_the_evaluation(ingersoll, tmp_path):
    """The Parquet table read back is the evaluation's table: every float bit for bit (NaN as NaN), the texts as
    strings, written in two chunks."""
    import pandas as pd

    from gcode_stiffness.evaluate import Placement
    from gcode_stiffness.evaluate.pipeline import analyse_program
    from gcode_stiffness.output.tables import ParquetTableWriter, evaluation_table

    ev = analyse_program(
        SAMPLES / "case-study" / "planar-path.nc", ingersoll, placement=Placement(0, 0, 1500)
    ).evaluation
    table = evaluation_table(ev)
    writer = ParquetTableWriter(tmp_path / "s.parquet")
    writer.write(table.slice(0, 7))
    writer.write(table.slice(7))
    writer.close()
    back, whole = pd.read_parquet(tmp_path / "s.parquet"), ev.to_frame()
    assert list(back.columns) == list(whole.columns)
    assert not back.binding.eq("none").all()  # the violating placement: several binding constraints
    for name in whole.columns:
        a, b = back[name].to_numpy(), whole[name].to_numpy()
        if b.dtype.kind == "f":
            assert np.array_equal(a.view(np.int64)[~np.isnan(a)], b.view(np.int64)[~np.isnan(b)]), name
            assert np.array_equal(np.isnan(a), np.isnan(b)), name
        else:
            assert [str(v) for v in a] == [str(v) for v in b], name


def test_a_failed_write_stops_the_table_writer():
    """A write that fails mid-table (a full disk) raises out of ``write`` and ``close`` returns: no formatting thread
    is left waiting for a buffer, and the blocks not started are not formatted."""
    import io

    from gcode_stiffness.output.tables import CSV_BLOCK_ROWS, CsvTableWriter

    class Full(io.RawIOBase):
        def __init__(self) -> None:
            self.calls = 0

        def writable(self) -> bool:
            return True

        def write(self, data) -> int:
            self.calls += 1
            if self.calls > 2:  # the header and the first block
                raise OSError(28, "No space left on device")
            return len(data)

    handle = Full()
    writer = CsvTableWriter(handle, workers=2)
    with pytest.raises(OSError, match="No space left"):
        writer.write(_mixed_table(12 * CSV_BLOCK_ROWS))
    writer.close()
    assert handle.calls == 3


def test_a_parquet_sink_that_fails_stops_the_writer_with_the_os_error(tmp_path):
    """The Parquet writer's sink (polars, on its own thread) failing to open its file: the chunks written after it
    do not wait for ever on the one-chunk queue, and the error is the ``OSError`` it is (the command line's
    ``cannot write: <reason>``), as is polars' "(os error N)" text when it comes as polars' own error."""
    import pyarrow as pa

    from gcode_stiffness.output.tables import ParquetTableWriter, _os_error_of

    table = pa.table({"x": np.arange(10.0)})
    writer = ParquetTableWriter(tmp_path / "missing" / "s.parquet")
    with pytest.raises(FileNotFoundError):
        for _ in range(20):
            writer.write(table)
        writer.close()
    writer.close()  # a second close after the error returns
    full = _os_error_of(RuntimeError("ComputeError: No space left on device (os error 28)"))
    assert isinstance(full, OSError) and full.errno == 28 and full.strerror == os.strerror(28)
    other = RuntimeError("schema mismatch")
    assert _os_error_of(other) is other
