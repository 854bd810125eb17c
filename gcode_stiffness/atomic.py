"""Write a file through a temporary file in the same folder and an atomic rename.

An interrupted run (Ctrl-C, ``kill``, an error half-way) never leaves a half-written file under the target name,
and a target that existed keeps its old content until the new one is complete. Every writer of the package
(reports, recordings, tables, machine files, program copies) goes through :func:`write_via_temp`.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from gcode_stiffness.errors import UsageError


def write_via_temp(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Let ``write`` fill a temporary file in the target's folder, then rename it onto the target.

    Parameters
    ----------
    path : path-like
        The target file.
    write : callable
        Called with the temporary file's path; must write the whole file there.

    Returns
    -------
    Path
        The target.

    Raises
    ------
    UsageError
        When the target's folder does not exist or the target is a folder.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise UsageError(str(path), f"folder {str(directory)!r} does not exist")
    if target.is_dir():
        raise UsageError(str(path), "is a folder, not a file")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    os.close(fd)
    try:
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; the target gets the usual permissions
        write(Path(tmp))
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
