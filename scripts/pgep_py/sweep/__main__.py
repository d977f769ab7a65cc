"""`python -m pgep_py.sweep ...` = `python -m pgep_py.sweep.sweep ...` (the parameter sweep)."""

import sys

from .sweep import main

sys.exit(main())
