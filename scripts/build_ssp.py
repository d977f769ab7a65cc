#!/usr/bin/env python3
"""Packs the SSP 1.0 files of the coupled systems into dist/:

* PGEP_driver.ssp: scripts/ssp/SystemStructure.ssd + dist/PGEP.fmu (resources/PGEP.fmu); the
  brake pedal from an outside driver (system input).
* PGEP_vehicle.ssp: scripts/ssp/vehicle/SystemStructure.ssd + PGEP.fmu + PGEPVehicle.fmu (built
  by scripts/build_vehicle_fmu.py): the wheel-side coupling to an outside vehicle body.

    scripts/build_ssp.py            # both, into dist/
"""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SSP = REPO / "scripts" / "ssp"


def _pack(out: Path, ssd: Path, resources: dict[str, Path]) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(ssd, "SystemStructure.ssd")
        for name, path in resources.items():
            z.write(path, f"resources/{name}")
    return out


def build_ssp(out: str | Path = REPO / "dist" / "PGEP_driver.ssp",
              fmu: str | Path = REPO / "dist" / "PGEP.fmu") -> Path:
    """The driver system: PGEP.fmu with the brake pedal as the system input."""
    return _pack(Path(out), SSP / "SystemStructure.ssd", {"PGEP.fmu": Path(fmu)})


def build_vehicle_ssp(out: str | Path = REPO / "dist" / "PGEP_vehicle.ssp",
                      fmu: str | Path = REPO / "dist" / "PGEP.fmu",
                      vehicle_fmu: str | Path | None = None) -> Path:
    """The wheel-coupled system: PGEP.fmu + the outside vehicle body PGEPVehicle.fmu (built
    next to ``out`` when not given)."""
    out = Path(out)
    if vehicle_fmu is None:
        from build_vehicle_fmu import build_vehicle_fmu

        vehicle_fmu = build_vehicle_fmu(out.parent)
    return _pack(out, SSP / "vehicle" / "SystemStructure.ssd",
                 {"PGEP.fmu": Path(fmu), "PGEPVehicle.fmu": Path(vehicle_fmu)})


if __name__ == "__main__":
    sys.path.insert(0, str(REPO / "scripts"))
    print(build_ssp())
    print(build_vehicle_ssp())
