"""Shared pieces of the subcommands: option parsing, tabular output, file writing."""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from gcode_stiffness.atomic import write_via_temp
from gcode_stiffness.errors import UsageError

FORMATS = ("table", "csv", "json")


def parse_floats(option: str, text: str, counts: Sequence[int], what: str) -> list[float]:
    """Parse ``"1,2,3"`` into floats, requiring one of ``counts`` values.

    Raises
    ------
    UsageError
        Naming ``option``, when the text is not numbers or has the wrong count.
    """
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise UsageError(option, f"expected {what}, got {text!r}") from None
    if len(values) not in counts:
        raise UsageError(option, f"expected {what}, got {text!r}")
    if not all(math.isfinite(v) for v in values):
        raise UsageError(option, f"values must be finite, got {text!r}")
    return values


def add_format_option(parser: argparse.ArgumentParser, default: str = "table") -> None:
    parser.add_argument("--format", choices=FORMATS, default=default, help=f"output format (default {default})")


def add_output_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of standard output")
    parser.add_argument("--force", action="store_true", help="overwrite an existing output file")


def format_frame(frame: pd.DataFrame, fmt: str, float_digits: int | None = None) -> str:
    """Render a DataFrame as an aligned table, CSV or JSON records.

    Machine-readable formats keep 12 significant digits (no silent loss of a programmed coordinate); the
    table shows 7 unless ``float_digits`` says otherwise.
    """
    if float_digits is None:
        float_digits = 7 if fmt == "table" else 12
    if fmt == "csv":
        return frame.to_csv(index=False, float_format=f"%.{float_digits}g", lineterminator="\n")
    if fmt == "json":
        records = json.loads(frame.to_json(orient="records", double_precision=12))
        return json.dumps(records, indent=2) + "\n"
    with pd.option_context("display.max_rows", None, "display.max_columns", None, "display.width", 250):
        return frame.to_string(index=False, float_format=lambda v: f"{v:.{float_digits}g}") + "\n"


def write_atomic(
    path: str | os.PathLike[str],
    write: Callable[[io.TextIOBase], None],
    force: bool = True,
    inputs: Sequence[str | os.PathLike[str]] = (),
    binary: bool = False,
) -> None:
    """Write a text file through a temporary file in the same folder and an atomic rename.

    An interrupted run never leaves a half-written file under the target name.

    Raises
    ------
    UsageError
        When the target is one of ``inputs``, or exists and ``force`` is false.
    """
    target = Path(path)
    for source in inputs:
        try:
            if target.exists() and target.samefile(source):
                raise UsageError(str(path), "refusing to overwrite an input file")
        except FileNotFoundError:
            pass
    if target.exists() and not force:
        raise UsageError(str(path), "file exists (use --force to overwrite)")
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise UsageError(str(path), f"folder {str(directory)!r} does not exist")
    mode = {"mode": "wb"} if binary else {"mode": "w", "encoding": "utf-8", "newline": ""}

    def fill(tmp: Path) -> None:
        with open(tmp, **mode) as handle:
            write(handle)

    write_via_temp(target, fill)


def emit(
    text: str, output: str | None = None, force: bool = False, inputs: Sequence[str | os.PathLike[str]] = ()
) -> None:
    """Print ``text`` or write it atomically to ``output``."""
    if output is None or output == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_atomic(output, lambda h: h.write(text), force=force, inputs=inputs)


def finite_or_nan(values: np.ndarray) -> np.ndarray:
    """Return ``values`` as float with infinities mapped to NaN (for JSON-safe output)."""
    out = np.asarray(values, dtype=float).copy()
    out[~np.isfinite(out)] = np.nan
    return out


LOAD_HELP = (
    "load direction: tangential (feed direction, default), x, y, z, DX,DY,DZ (machine frame), "
    "radial[:X,Y] (planar, toward a point, default the machine axis) or cutting[:FT,FR,FA] "
    "(tangential/radial/axial force ratios, default 1,0.3,0.2)"
)


def parse_load_spec(text: str, option: str = "--load"):
    """Parse a ``--load`` value into an :class:`~gcode_stiffness.evaluate.LoadSpec`.

    Accepted: ``tangential``, ``x``, ``y``, ``z``, ``DX,DY,DZ``, ``radial``, ``radial:X,Y``, ``cutting``,
    ``cutting:FT,FR,FA``.
    """
    from gcode_stiffness.evaluate import LoadSpec

    key = text.strip().lower()
    if key in ("tangential", "x", "y", "z", "radial", "cutting"):
        return LoadSpec(key)  # type: ignore[arg-type]
    if key.startswith("radial:"):
        point = parse_floats(option, key[7:], (2,), "radial:X,Y")
        return LoadSpec("radial", point=(point[0], point[1]))
    if key.startswith("cutting:"):
        ratios = parse_floats(option, key[8:], (3,), "cutting:FT,FR,FA")
        if not any(ratios):
            raise UsageError(option, "force ratios must not all be zero")
        return LoadSpec("cutting", ratios=(ratios[0], ratios[1], ratios[2]))
    try:
        vector = parse_floats(option, text, (3,), "x")
    except UsageError:
        raise UsageError(
            option, f"expected tangential, x, y, z, DX,DY,DZ, radial[:X,Y] or cutting[:FT,FR,FA], got {text!r}"
        ) from None
    if not any(vector):
        raise UsageError(option, f"direction must not be zero, got {text!r}")
    return LoadSpec("vector", vector=(vector[0], vector[1], vector[2]))


def parse_offset(text: str, option: str = "--offset"):
    """Parse ``X,Y,Z[,C]`` [mm, deg] into a :class:`~gcode_stiffness.evaluate.Placement`."""
    from gcode_stiffness.evaluate import Placement
    from gcode_stiffness.units import RAD_PER_DEG

    v = parse_floats(option, text, (3, 4), "X,Y,Z or X,Y,Z,C")
    return Placement(v[0], v[1], v[2], (v[3] if len(v) == 4 else 0.0) * RAD_PER_DEG)


def parse_positive(option: str, text: str, what: str = "a positive number") -> float:
    """A positive finite float from an option value."""
    try:
        value = float(text)
    except ValueError:
        raise UsageError(option, f"expected {what}, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise UsageError(option, f"must be a positive number, got {text!r}")
    return value


def write_frame_csv(handle, frame: pd.DataFrame, header: bool = True) -> None:
    """Write a DataFrame as CSV to a binary handle with pyarrow's C++ writer (several times faster than pandas).

    Floats are written in shortest round-trip form (no digits lost), booleans as ``true``/``false``, strings
    quoted only where needed.
    """
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    table = pa.Table.from_pandas(frame, preserve_index=False)
    options = pa_csv.WriteOptions(include_header=header, quoting_style="needed")
    pa_csv.write_csv(table, handle, write_options=options)
