"""Stiffness maps over a work plane (Clinton et al. 1996, section 5, Figs. 8 and 9).

The platform is posed at a constant height and orientation over a grid of positions and the stiffness at the
tool tip is computed for one load rule at every grid point, together with reachability. Fig. 8 of the paper
uses a planar load "from the current position of the spindle to the center of the workspace" (``radial``)
at z = 1.2 m over 0.3 m × 0.3 m; Fig. 9 the z-direction stiffness (``z``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gcode_stiffness.evaluate import LoadSpec, load_directions
from gcode_stiffness.machine.constraints import evaluate_constraints
from gcode_stiffness.machine.spec import MachineSpec
from gcode_stiffness.machine.stiffness import Model, tip_stiffness

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StiffnessMap:
    """Stiffness over a grid at one height.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        Grid positions [mm].
    y : ndarray, shape (ny,)
        Grid positions [mm].
    z : float
        Height of the plane [mm].
    orientation : tuple of 3 floats
        Platform orientation ``(a, b, c)`` [rad].
    k : ndarray, shape (ny, nx)
        Stiffness along the load [N/mm] (NaN where undefined or unreachable).
    k_min : ndarray, shape (ny, nx)
        Weakest-direction stiffness [N/mm].
    reachable : ndarray of bool, shape (ny, nx)
    binding : ndarray of str, shape (ny, nx)
    load : str
        The load rule, in words.
    model : str
    """

    x: Array
    y: Array
    z: float
    orientation: tuple[float, float, float]
    k: Array
    k_min: Array
    reachable: NDArray[np.bool_]
    binding: NDArray[np.str_]
    load: str
    model: str

    def as_dict(self) -> dict:
        """Plain data for reports and JSON (``k`` as nested lists with None for NaN)."""

        def grid(a: Array) -> list:
            return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]

        return {
            "x": self.x.tolist(),
            "y": self.y.tolist(),
            "z": self.z,
            "orientation_deg": [float(np.degrees(v)) for v in self.orientation],
            "load": self.load,
            "model": self.model,
            "k": grid(self.k),
            "k_min": grid(self.k_min),
            "reachable": self.reachable.tolist(),
        }


def stiffness_map(
    machine: MachineSpec,
    z: float,
    *,
    extent: tuple[float, float, float, float] = (-150.0, 150.0, -150.0, 150.0),
    spacing: float = 5.0,
    load: LoadSpec | None = None,
    model: Model = "truss",
    orientation: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> StiffnessMap:
    """Compute a stiffness map on the plane ``z`` (batched over all grid points).

    Parameters
    ----------
    machine : MachineSpec
    z : float
        Height of the tool tip [mm].
    extent : (xmin, xmax, ymin, ymax)
        Grid bounds [mm] (default the paper's 0.3 m × 0.3 m square about the axis).
    spacing : float
        Grid spacing [mm].
    load : LoadSpec, optional
        Default ``radial`` toward the machine axis (Fig. 8). ``tangential`` and ``cutting`` need a feed
        direction and are not meaningful here.
    model : {"truss", "rigid"}
    orientation : (a, b, c)
        Platform orientation [rad].

    Returns
    -------
    StiffnessMap

    Raises
    ------
    ValueError
        For an empty extent, a non-positive spacing, more than 4,000,000 points, or a feed-dependent load.
    """
    load = load or LoadSpec("radial")
    if load.mode in ("tangential", "cutting"):
        raise ValueError(f"a stiffness map has no feed direction: use radial, x, y, z or a vector, not {load.mode}")
    xmin, xmax, ymin, ymax = extent
    if not (xmax > xmin and ymax > ymin):
        raise ValueError("extent must have xmax > xmin and ymax > ymin")
    if not spacing > 0:
        raise ValueError("spacing must be positive")
    nx = int(np.floor((xmax - xmin) / spacing + 1e-9)) + 1
    ny = int(np.floor((ymax - ymin) / spacing + 1e-9)) + 1
    if nx * ny > 4_000_000:
        raise ValueError(f"{nx} x {ny} grid points is too many (at most 4,000,000): use a larger spacing")
    xs = xmin + spacing * np.arange(nx)
    ys = ymin + spacing * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys)
    poses = np.column_stack(
        [gx.ravel(), gy.ravel(), np.full(gx.size, z), np.broadcast_to(np.asarray(orientation, float), (gx.size, 3))]
    )
    dirs = load_directions(load, poses, np.full((gx.size, 3), np.nan), machine)
    ts = tip_stiffness(machine, poses, model)
    cr = evaluate_constraints(machine, poses)
    reachable = cr.reachable & ts.valid
    k = np.where(reachable, ts.along(dirs), np.nan)
    k_min = np.where(reachable, ts.weakest(), np.nan)
    return StiffnessMap(
        x=xs,
        y=ys,
        z=float(z),
        orientation=tuple(float(v) for v in orientation),
        k=k.reshape(ny, nx),
        k_min=k_min.reshape(ny, nx),
        reachable=reachable.reshape(ny, nx),
        binding=np.asarray(cr.binding).reshape(ny, nx),
        load=load.describe(),
        model=model,
    )
