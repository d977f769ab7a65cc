"""Packs the SSP 1.0 files of the coupled systems into dist/:

* PGEP_driver.ssp: scripts/ssp/SystemStructure.ssd + dist/PGEP.fmu (resources/PGEP.fmu); the
  brake pedal from an outside driver (system input).
* PGEP_vehicle.ssp: scripts/ssp/vehicle/SystemStructure.ssd + PGEP.fmu + PGEPVehicle.fmu (built
  by ``pgep_py.tools.build_vehicle_fmu``): the wheel-side coupling to an outside vehicle body.

    .venv/bin/python -m pgep_py.tools.build_ssp            # both, into dist/
"""

from __future__ import annotations

import argparse
import sys
import zipfile
from pathlib import Path

from ..paths import DIST, DIST_FMU, SSP_DIR

SSP = SSP_DIR


def _pack(out: Path, ssd: Path, resources: dict[str, Path]) -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(ssd, "SystemStructure.ssd")
        for name, path in resources.items():
            z.write(path, f"resources/{name}")
    return out


def build_ssp(out: str | Path = DIST / "PGEP_driver.ssp", fmu: str | Path = DIST_FMU) -> Path:
    """The driver system: PGEP.fmu with the brake pedal as the system input."""
    return _pack(Path(out), SSP / "SystemStructure.ssd", {"PGEP.fmu": Path(fmu)})


def build_vehicle_ssp(out: str | Path = DIST / "PGEP_vehicle.ssp", fmu: str | Path = DIST_FMU,
                      vehicle_fmu: str | Path | None = None) -> Path:
    """The wheel-coupled system: PGEP.fmu + the outside vehicle body PGEPVehicle.fmu (built
    next to ``out`` when not given)."""
    out = Path(out)
    if vehicle_fmu is None:
        from .build_vehicle_fmu import build_vehicle_fmu

        vehicle_fmu = build_vehicle_fmu(out.parent)
    return _pack(out, SSP / "vehicle" / "SystemStructure.ssd",
                 {"PGEP.fmu": Path(fmu), "PGEPVehicle.fmu": Path(vehicle_fmu)})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pgep_py.tools.build_ssp",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(DIST_FMU), help="PGEP FMU to pack (default dist/PGEP.fmu)")
    ap.add_argument("--out-dir", default=str(DIST), help="output folder (default dist/)")
    a = ap.parse_args(argv)
    out = Path(a.out_dir)
    print(build_ssp(out / "PGEP_driver.ssp", a.fmu))
    print(build_vehicle_ssp(out / "PGEP_vehicle.ssp", a.fmu))
    return 0


if __name__ == "__main__":
    sys.exit(main())
