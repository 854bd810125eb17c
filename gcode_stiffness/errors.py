"""Errors raised for bad input.

Every error a user can cause (a malformed NC program, a bad machine file, a bad measurement file,
a bad command-line value) is a :class:`GCodeStiffnessError`. Its ``str()`` is one line that names
the file, the place in it (line and column, TOML key path, CSV row) and the reason, so the CLI can
print it as it is. Validity of a *pose* (out of reach, singular) is data, not an error: see
``machine/constraints.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from os import PathLike


def _display_path(path: str | PathLike[str] | None) -> str:
    return "<input>" if path is None else str(path)


class GCodeStiffnessError(Exception):
    """Base class of every error caused by bad input."""


@dataclass(eq=False)
class NCProgramError(GCodeStiffnessError):
    """A malformed or unsupported NC program.

    Rendered ``part.nc:123:7: G2 needs I/J/K or R: "G2 X10 Y5"``.

    Parameters
    ----------
    path : str or None
        The program's file name (``None`` for text given directly).
    line : int
        1-based line number in the file.
    column : int
        1-based column of the offending word (1 when the whole line is at fault).
    text : str
        The line's text, as read (without its newline).
    reason : str
        What is wrong, in the words a programmer would use.
    """

    path: str | PathLike[str] | None
    line: int
    column: int
    text: str
    reason: str

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        text = self.text.strip()
        if len(text) > 120:
            text = text[:117] + "..."
        return f'{_display_path(self.path)}:{self.line}:{self.column}: {self.reason}: "{text}"'


@dataclass(eq=False)
class KeyedFileError(GCodeStiffnessError):
    """A bad value in a keyed file (TOML), rendered ``file: key.path[i]: reason``.

    Parameters
    ----------
    path : str or None
        The file (``None`` for data built in code).
    key : str
        Dotted key path, with ``[i]`` for array elements (empty when the file as a whole is at fault).
    reason : str
        What is wrong.
    """

    path: str | PathLike[str] | None
    key: str
    reason: str

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.key}: " if self.key else ""
        return f"{_display_path(self.path)}: {where}{self.reason}"


class MachineSpecError(KeyedFileError):
    """A bad machine specification file.

    Rendered ``m.toml: struts.length_max_mm[3]: must exceed length_min_mm``.
    """


class ConfigError(KeyedFileError):
    """A bad configuration file, rendered ``pyproject.toml: tool.gcode-stiffness.min_margin: must be a number``."""


@dataclass(eq=False)
class DataFileError(GCodeStiffnessError):
    """A bad tabular input file (poses, measurements, candidates, offsets, tool tables).

    Rendered ``poses.csv:4: column z: not a number: 'abc'``.

    Parameters
    ----------
    path : str or None
        The file.
    row : int or None
        1-based line number in the file (the header is line 1), or ``None`` for the file as a whole.
    reason : str
        What is wrong.
    """

    path: str | PathLike[str] | None
    row: int | None
    reason: str

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f":{self.row}" if self.row is not None else ""
        return f"{_display_path(self.path)}{where}: {self.reason}"


@dataclass(eq=False)
class UsageError(GCodeStiffnessError):
    """A bad command-line value, or a combination of options that cannot work.

    Rendered ``--at: expected X,Y,Z or X,Y,Z,A,B,C, got '1,2'``.
    """

    option: str
    reason: str

    def __post_init__(self) -> None:
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.option}: {self.reason}" if self.option else self.reason


class NotYetImplementedError(GCodeStiffnessError):
    """A capability that is planned but not built yet (named, so nobody mistakes it for a result)."""


def read_text(
    path: str | PathLike[str],
    fail: Callable[[str], GCodeStiffnessError],
    what: str = "file",
    encoding: str = "utf-8",
    errors: str = "strict",
) -> str:
    """Read a text file, turning every way it can fail into ``fail(reason)`` (one of our errors).

    Parameters
    ----------
    path : path-like
    fail : callable
        Builds the error from a reason, e.g. ``lambda why: DataFileError(path, None, why)``.
    what : str
        What the file should be, for the message about a folder ("machine file", "CSV file", ...).
    encoding, errors : str
        As for :meth:`pathlib.Path.read_text` (``utf-8-sig`` drops a spreadsheet's BOM).
    """
    from pathlib import Path

    try:
        return Path(path).read_text(encoding=encoding, errors=errors)
    except FileNotFoundError:
        raise fail("file not found") from None
    except IsADirectoryError:
        raise fail(f"is a folder, not a {what}") from None
    except UnicodeDecodeError as exc:
        raise fail(f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise fail(f"cannot read: {exc.strerror}") from None
    except ValueError:  # a NUL byte in the name
        raise fail("not a valid file name (it contains a NUL byte)") from None


def read_toml(path: str | PathLike[str], error: type[KeyedFileError], what: str = "file") -> dict:
    """Parse a TOML file, turning every way it can fail into ``error(path, "", reason)``.

    Parameters
    ----------
    path : path-like
    error : KeyedFileError subclass
        The error to raise (``MachineSpecError``, ``ConfigError``).
    what : str
        What the file should be, for the message about a folder ("machine file", ...).
    """
    import tomllib

    text = read_text(path, lambda why: error(str(path), "", why), what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(str(path), "", f"not valid TOML: {exc}") from None
