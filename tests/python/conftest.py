"""Shared fixtures for the fmpy tests of dist/PGEP.fmu.

* ``fmu_path``: builds the FMU once per session with scripts/build-fmu when dist/PGEP.fmu is
  missing or older than the sources (src/, build.rs, Cargo.*, modelDescription/,
  scripts/build-fmu). ``PGEP_FMU=/path/to/x.fmu`` tests another file instead (no build);
  ``PGEP_SKIP_BUILD=1`` uses dist/PGEP.fmu as it is.
* ``reference``: the reference runs and metrics copied into tests/data.
* ``sim``: fmpy simulation with a per-session cache, so that tests sharing a scenario do not
  simulate it twice.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# pytest.ini puts scripts/ on the path (pythonpath = scripts); the venv has it via a .pth file
from pgep_py import data as pdata
from pgep_py import fmu as pfmu
from pgep_py import physics
from pgep_py.paths import DIST_FMU

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def fmu_path() -> str:
    override = os.environ.get("PGEP_FMU")
    if override:
        if not Path(override).is_file():
            pytest.fail(f"PGEP_FMU={override} does not exist")
        return str(Path(override).resolve())
    if os.environ.get("PGEP_SKIP_BUILD") != "1" and pfmu.fmu_is_stale():
        try:
            pfmu.build_fmu()
        except RuntimeError as e:
            pytest.fail(f"cannot build the FMU: {e}")
    if not DIST_FMU.is_file():
        pytest.fail(f"{DIST_FMU} does not exist (run scripts/build-fmu)")
    return str(DIST_FMU)


@pytest.fixture(scope="session")
def model_description(fmu_path):
    return pfmu.model_description(fmu_path)


@pytest.fixture(scope="session")
def variables(model_description) -> dict:
    return {v.name: v for v in model_description.modelVariables}


@pytest.fixture(scope="session")
def unzipdir(fmu_path, tmp_path_factory) -> str:
    from fmpy import extract
    return extract(fmu_path, unzipdir=str(tmp_path_factory.mktemp("pgep_fmu")))


@pytest.fixture(scope="session")
def reference() -> dict:
    """{'conventional': rec, 'tsrbm_dt090': rec, 'metrics': metrics.json, 'windows': {...}}"""
    mj = pdata.reference_metrics()
    return {
        "conventional": pdata.reference_run("conventional"),
        "tsrbm_dt090": pdata.reference_run("tsrbm_dt090"),
        "metrics": mj,
        "windows": pdata.windows_from_json(mj),
    }


@pytest.fixture(scope="session")
def consts():
    return physics.constants()


@pytest.fixture(scope="session")
def sim(fmu_path):
    """sim(start_values=None, stop_time=0.6, output_interval=1e-4, outputs=None) -> result.

    Results are cached per session on (start values, stop time, interval, outputs); a
    cached run with a later stop time or more outputs is not reused (kept simple)."""
    cache: dict = {}

    def run(start_values=None, stop_time=0.6, output_interval=1e-4, outputs=None, rtol=None):
        outputs = tuple(outputs or pfmu.standard_outputs(int((start_values or {}).get("N", 4))))
        key = (tuple(sorted((start_values or {}).items())), stop_time, output_interval, outputs,
               rtol)
        if key not in cache:
            cache[key] = pfmu.simulate(fmu_path, dict(start_values or {}), stop_time,
                                       output_interval, list(outputs), relative_tolerance=rtol)
        return cache[key]

    return run
