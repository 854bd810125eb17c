"""Shared pieces of the subcommands: option parsing, tabular output, file writing."""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from gcode_stiffness.errors import NotYetImplementedError, UsageError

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
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            write(handle)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def emit(
    text: str, output: str | None = None, force: bool = False, inputs: Sequence[str | os.PathLike[str]] = ()
) -> None:
    """Print ``text`` or write it atomically to ``output``."""
    if output is None or output == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_atomic(output, lambda h: h.write(text), force=force, inputs=inputs)


def not_yet(name: str, issue: int) -> Callable[[argparse.Namespace], int]:
    """A ``run`` for a subcommand that is planned but not built yet."""

    def run(args: argparse.Namespace) -> int:
        raise NotYetImplementedError(f"gcode-stiffness {name}: not yet implemented (issue {issue})")

    return run


def finite_or_nan(values: np.ndarray) -> np.ndarray:
    """Return ``values`` as float with infinities mapped to NaN (for JSON-safe output)."""
    out = np.asarray(values, dtype=float).copy()
    out[~np.isfinite(out)] = np.nan
    return out
