"""Helpers shared by the output writers: atomic file writing, colour maps, finite-value cleaning.

``output/`` sits at the right end of the pipeline and must not import the CLI (see ``DESIGN.md``), so the
temp-file-and-rename writer lives here rather than reusing ``cli.common.write_atomic``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcode_stiffness.errors import UsageError

#: Viridis anchor colours (matplotlib's viridis sampled at 0, 1/8, ..., 1), RGB 0-255.
VIRIDIS = np.array(
    [
        [68, 1, 84],
        [71, 44, 122],
        [59, 81, 139],
        [44, 113, 142],
        [33, 144, 141],
        [39, 173, 129],
        [92, 200, 99],
        [170, 220, 50],
        [253, 231, 37],
    ],
    dtype=float,
)

#: Blue (compression) - light grey (zero) - red (tension), RGB 0-255.
BLUE_GREY_RED = np.array([[33, 102, 172], [220, 220, 220], [178, 24, 43]], dtype=float)

#: Colour of values that are not finite (unreachable or singular steps).
NAN_GREY = np.array([150, 150, 150, 255], dtype=np.uint8)


def colormap(values: ArrayLike, lo: float, hi: float, anchors: NDArray[np.float64] = VIRIDIS) -> NDArray[np.uint8]:
    """Map values linearly onto a piecewise-linear colour map.

    Parameters
    ----------
    values : array_like, any shape
    lo, hi : float
        Values mapped to the first and the last anchor (clipped outside).
    anchors : ndarray, shape (K, 3)
        RGB anchor colours, 0-255.

    Returns
    -------
    ndarray of uint8, shape values.shape + (4,)
        RGBA; non-finite values are :data:`NAN_GREY`.
    """
    v = np.asarray(values, dtype=float)
    span = hi - lo if np.isfinite(hi - lo) and hi > lo else 1.0
    with np.errstate(invalid="ignore"):
        u = np.clip((v - lo) / span, 0.0, 1.0)
    finite = np.isfinite(u)
    pos = np.where(finite, u, 0.0) * (len(anchors) - 1)
    i = np.minimum(pos.astype(np.int64), len(anchors) - 2)
    f = (pos - i)[..., None]
    rgb = anchors[i] * (1.0 - f) + anchors[i + 1] * f
    out = np.empty((*v.shape, 4), dtype=np.uint8)
    out[..., :3] = np.rint(rgb).astype(np.uint8)
    out[..., 3] = 255
    out[~finite] = NAN_GREY
    return out


def finite_range(values: ArrayLike) -> tuple[float, float]:
    """``(min, max)`` of the finite values (``(0, 1)`` when there are none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return 0.0, 1.0
    return float(v.min()), float(v.max())


def finite_or_nan(values: ArrayLike) -> NDArray[np.float64]:
    """Values as float with infinities mapped to NaN (a margin of −∞ at a singularity plots as a gap)."""
    out = np.array(values, dtype=float)
    out[~np.isfinite(out)] = np.nan
    return out


def write_atomic(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Let ``write`` fill a temporary file in the target's folder, then rename it onto the target.

    An interrupted run never leaves a half-written file under the target name.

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
