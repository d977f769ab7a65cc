"""Where things are in the repository (no dependency on a ../shared folder)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DATA_DIR = REPO / "tests" / "data"
DIST_FMU = REPO / "dist" / "PGEP.fmu"
BUILD_FMU = REPO / "scripts" / "build-fmu"
OUT_DIR = REPO / "out"
REFERENCE_TOML = DATA_DIR / "pgep-reference.toml"
COMPLIANT_TOML = DATA_DIR / "pgep-compliant.toml"
