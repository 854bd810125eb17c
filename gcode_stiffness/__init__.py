"""gcode-stiffness: stiffness and reachability of a hexapod milling machine along NC programs.

The pipeline runs one way (see ``DESIGN.md`` of the team): NC text → :mod:`ncprogram` → :mod:`toolpath`
→ :mod:`evaluate` → results → :mod:`output`; :mod:`machine` (spec, kinematics, stiffness, constraints,
workspace) knows nothing of G-code.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gcode-stiffness")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
