#!/usr/bin/env python3
"""Entry point of scripts/demo: the paper's Table 3 and figures through dist/PGEP.fmu.

The implementation is the package scripts/pgep_demo (metrics shared with tests/python).
Run it with `scripts/demo` (sets up .venv and builds the FMU first) or, with the venv
active, `python scripts/demo.py --help`.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from pgep_demo.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
