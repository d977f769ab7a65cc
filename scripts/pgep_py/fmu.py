"""Running dist/PGEP.fmu with fmpy (parameters by name, outputs by name, optional progress)."""

from __future__ import annotations

import os
import subprocess
from functools import lru_cache
from pathlib import Path

import numpy as np

from .paths import BUILD_FMU, DIST_FMU, REPO

#: the contract's outputs (modelDescription/documentation/fmu-interface.md)
CONTRACT_OUTPUTS = ["v", "a", "jerk", "a_rp", "T_m", "T_hyd"]
#: further outputs the tests and the demo use (beyond the contract)
EXTRA_OUTPUTS = ["w_sun", "w_carrier", "w_ring", "v_ref", "a_rp_planet_rms"]


def mesh_outputs(n: int, kinds=("delta_s", "delta_r", "F_s", "F_r")) -> list[str]:
    return [f"{k}{i}" for k in kinds for i in range(1, n + 1)]


def standard_outputs(n: int = 4, mesh: bool = True) -> list[str]:
    return CONTRACT_OUTPUTS + EXTRA_OUTPUTS + (mesh_outputs(n) if mesh else [])


#: files whose change means the FMU must be rebuilt
SOURCE_PATHS = ["src", "build.rs", "Cargo.toml", "Cargo.lock", "modelDescription",
                "scripts/build-fmu", "tests/examples/pgep_pack.rs"]


def newest_source_mtime(repo: Path = REPO) -> float:
    newest = 0.0
    for rel in SOURCE_PATHS:
        p = repo / rel
        if p.is_file():
            newest = max(newest, p.stat().st_mtime)
        elif p.is_dir():
            for root, _dirs, files in os.walk(p):
                for f in files:
                    newest = max(newest, os.stat(os.path.join(root, f)).st_mtime)
    return newest


def fmu_is_stale(fmu: Path = DIST_FMU, repo: Path = REPO) -> bool:
    return not fmu.exists() or fmu.stat().st_mtime < newest_source_mtime(repo)


def build_fmu(repo: Path = REPO) -> Path:
    """Run scripts/build-fmu (writes dist/PGEP.fmu); raises RuntimeError on failure."""
    if not BUILD_FMU.exists():
        raise RuntimeError(f"{BUILD_FMU} does not exist: cannot build dist/PGEP.fmu")
    r = subprocess.run([str(BUILD_FMU)], cwd=repo)
    if r.returncode != 0:
        raise RuntimeError(f"scripts/build-fmu failed with exit code {r.returncode}")
    if not DIST_FMU.exists():
        raise RuntimeError("scripts/build-fmu succeeded but dist/PGEP.fmu is missing")
    return DIST_FMU


@lru_cache(maxsize=4)
def _model_description(path: str, mtime: float):
    from fmpy import read_model_description
    return read_model_description(path)


def model_description(fmu_path: str | Path):
    p = str(fmu_path)
    return _model_description(p, os.stat(p).st_mtime)


def variable_names(fmu_path: str | Path) -> set[str]:
    return {v.name for v in model_description(fmu_path).modelVariables}


def simulate(fmu_path: str | Path, start_values: dict | None = None, stop_time: float = 0.6,
             output_interval: float = 1e-4, outputs: list[str] | None = None,
             progress: bool | str = False, strict: bool = True, validate: bool = True,
             relative_tolerance: float | None = None):
    """Simulate the FMU (co-simulation, communication step = output interval).

    ``start_values`` are parameters by name (ints for Integer parameters). ``outputs`` are
    variable names; with ``strict`` every requested name must exist in the FMU, otherwise
    missing names are dropped. ``progress`` (True or a description string) shows a tqdm bar.
    ``relative_tolerance`` goes to fmi2SetupExperiment (the FMU's integrator rtol; None = the
    FMU's DefaultExperiment tolerance).
    Returns the fmpy result (numpy structured array with a ``time`` column).
    """
    from fmpy import simulate_fmu

    fmu_path = str(fmu_path)
    names = variable_names(fmu_path)
    outputs = list(outputs or standard_outputs())
    missing = [o for o in outputs if o not in names]
    if missing:
        if strict:
            raise KeyError(f"{fmu_path} has no variable(s) {missing}")
        outputs = [o for o in outputs if o in names]
    sv = dict(start_values or {})
    unknown = [k for k in sv if k not in names]
    if unknown:
        raise KeyError(f"{fmu_path} has no parameter(s) {unknown}")

    bar = None
    step_finished = None
    if progress:
        from tqdm import tqdm
        desc = progress if isinstance(progress, str) else "simulate"
        bar = tqdm(total=round(stop_time / output_interval), desc=desc, unit="step",
                   mininterval=0.5, leave=True, dynamic_ncols=True)

        def step_finished(time, recorder):  # noqa: ARG001 (fmpy's signature)
            bar.update(1)
            return True

    try:
        result = simulate_fmu(fmu_path, fmi_type="CoSimulation", start_time=0.0,
                              stop_time=stop_time, output_interval=output_interval,
                              start_values=sv, output=outputs, validate=validate,
                              step_finished=step_finished,
                              relative_tolerance=relative_tolerance)
    finally:
        if bar is not None:
            bar.close()
    return result


def as_dict(result) -> dict[str, np.ndarray]:
    return {n: np.asarray(result[n]) for n in result.dtype.names}
