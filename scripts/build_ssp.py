#!/usr/bin/env python3
"""Packs the SSP 1.0 file of the coupled system: scripts/ssp/SystemStructure.ssd + dist/PGEP.fmu as
resources/PGEP.fmu -> dist/PGEP_driver.ssp (or the path given as the first argument)."""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def build_ssp(out: str | Path = REPO / "dist" / "PGEP_driver.ssp",
              fmu: str | Path = REPO / "dist" / "PGEP.fmu") -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(REPO / "scripts" / "ssp" / "SystemStructure.ssd", "SystemStructure.ssd")
        z.write(fmu, "resources/PGEP.fmu")
    return out


if __name__ == "__main__":
    print(build_ssp(*sys.argv[1:2]))
