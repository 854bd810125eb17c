"""``python -m gcode_stiffness`` is the ``gcode-stiffness`` command."""

import sys

from gcode_stiffness.cli import main

sys.exit(main())
