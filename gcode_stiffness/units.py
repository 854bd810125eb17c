"""Unit constants.

Inside the package everything is mm, N, s and rad; stiffness is N/mm. Conversions happen only at the
edges (the NC reader, the machine-file loader, reports), always through these constants.
"""

from __future__ import annotations

import math

MM_PER_INCH = 25.4
MM_PER_M = 1000.0
#: A stiffness in N/m times this is N/mm.
N_PER_MM_PER_N_PER_M = 1.0e-3
#: A stiffness in N/mm times this is N/µm.
N_PER_UM_PER_N_PER_MM = 1.0e-3
UM_PER_MM = 1000.0
S_PER_MIN = 60.0
RAD_PER_DEG = math.pi / 180.0
DEG_PER_RAD = 180.0 / math.pi
