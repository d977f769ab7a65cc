#!/usr/bin/env python3
"""Builds dist/PGEPVehicle.fmu, the outside vehicle body of the wheel-side coupling, from the
pythonfmu slave scripts/vehicle_fmu/PGEPVehicle.py with scripts/vehicle_body.py bundled
(pythonfmu 0.7, pinned in requirements.txt). The FMU runs in a Python host (fmpy)."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def build_vehicle_fmu(dest: str | Path = REPO / "dist") -> Path:
    from pythonfmu.builder import FmuBuilder

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = FmuBuilder.build_FMU(REPO / "scripts" / "vehicle_fmu" / "PGEPVehicle.py", dest=dest,
                               project_files=[REPO / "scripts" / "vehicle_body.py"])
    return Path(out)


if __name__ == "__main__":
    print(build_vehicle_fmu(*sys.argv[1:2]))
