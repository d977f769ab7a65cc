"""Where things are in the repository (no dependency on a ../shared folder)."""

from pathlib import Path

#: the package folder (scripts/pgep_py)
PACKAGE = Path(__file__).resolve().parent
REPO = PACKAGE.parents[1]
SCRIPTS = REPO / "scripts"
#: reference data copied from the independent reference implementation (tests/data/README.md)
DATA_DIR = REPO / "tests" / "data"
#: the physics parameter sets, the one copy (the crate compiles them in: src/params.rs)
PARAM_DIR = REPO / "src" / "data"
REFERENCE_TOML = PARAM_DIR / "pgep-reference.toml"
COMPLIANT_TOML = PARAM_DIR / "pgep-compliant.toml"
#: the paper's Table-3 numbers (read by report.py and the crate's compare.rs)
PAPER_TABLE3_TOML = PARAM_DIR / "paper-table3.toml"
#: the FMU variable table (modelDescription.xml is generated from it by build.rs)
VARIABLES_TOML = REPO / "modelDescription" / "variables.toml"
#: the specification texts (shipped in the FMU's documentation/ folder)
SPEC_DIR = REPO / "modelDescription" / "documentation"
DIST = REPO / "dist"
DIST_FMU = DIST / "PGEP.fmu"
BUILD_FMU = SCRIPTS / "build-fmu"
OUT_DIR = REPO / "out"
RESULTS_DIR = SCRIPTS / "results"
SSP_DIR = SCRIPTS / "ssp"
