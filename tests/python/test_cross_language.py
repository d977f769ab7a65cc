"""The metrics and the objective J in both languages, on the same record.

The crate's CLI (``pgep simulate --out x.csv --metrics-json m.json``) writes a trajectory and
the metrics that ``src/metrics.rs::compute`` found on it; ``pgep_py.metrics.compute_metrics``
recomputes them from the CSV, and ``pgep_py.objective.objective`` the J of
``metrics::objective``. The CLI is built like the FMU in conftest: ``cargo build --profile
test-opt --bin pgep`` (incremental, so a no-op when current); ``PGEP_SKIP_BUILD=1`` uses the
existing binary (built only if missing), ``PGEP_CLI=/path/to/pgep`` another one.

Tolerances come from the CSV, the only thing between the two computations: the CLI prints
every value as ``{:.7e}`` (8 significant digits, relative rounding <= 5e-8), on the same 1e-5 s
grid on which Rust computes its metrics (``--dt-out 1e-5``), and the grid times are exact.
* Peaks, RMS, minima and E_regen of a column inherit <= 5e-8 relative: ``RTOL = 2e-7``
  (4x that bound). The 10/2 Hz low-pass jerk filters the rounded acceleration, which averages
  the rounding out, and both sides implement the same scipy filter (src/metrics.rs tests it
  against scipy to 1e-9). Measured: <= 1.4e-8 (acc_min), every scenario.
* Speed fluctuations are differences of two ~22 m/s speeds: each rounded to 5e-8 x 22 m/s
  = 1.1e-6 m/s, so the p-p of 3.6 (v - v_ref) moves by up to 4 x 1.1e-6 x 3.6 = 1.6e-5 km/h
  on a value of ~5e-3 km/h (0.3 %): ``SPEED_ATOL = 2e-5`` km/h, absolute. Measured:
  <= 5.6e-6 km/h.
* Event times (T_m = 0, lash crossing) are grid instants: equal to the sample
  (``T_ATOL = 5e-6`` s, half a sample).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import pytest

from pgep_py import data as pdata
from pgep_py import metrics as M
from pgep_py import objective as O
from pgep_py import params as P
from pgep_py.paths import REPO

RTOL = 2e-7
SPEED_ATOL = 2e-5      # km/h
T_ATOL = 5e-6          # s

#: Rust metric (src/metrics.rs Metrics, the JSON) -> Python key (compute_metrics), kind
KEYS = {
    "jerk_peak_raw": ("jerk_peak_raw", "rel"),
    "jerk_peak_filt": ("jerk_peak_filt", "rel"),
    "jerk_peak_lp2": ("jerk_peak_lp2", "rel"),
    "arp_rms_paper": ("arp_rms_paper", "rel"),
    "arp_rms_long": ("arp_rms_long", "rel"),
    "arp_planet_rms_paper": ("arp_planet_rms_paper", "rel"),
    "arp_planet_rms_long": ("arp_planet_rms_long", "rel"),
    "speed_fluct_kmh": ("speed_fluct_kmh", "speed"),
    "speed_dev_max_kmh": ("speed_dev_max_kmh", "speed"),
    "speed_fluct_hub_kmh": ("speed_fluct_v_hub_kmh", "speed"),
    "speed_fluct_fd_kmh": ("speed_fluct_v_fd_kmh", "speed"),
    "speed_fluct_motor_kmh": ("speed_fluct_v_motor_kmh", "speed"),
    "speed_fluct_hub_slipcorr_kmh": ("speed_fluct_v_hub_slipcorr_kmh", "speed"),
    "speed_fluct_fd_slipcorr_kmh": ("speed_fluct_v_fd_slipcorr_kmh", "speed"),
    "speed_fluct_motor_slipcorr_kmh": ("speed_fluct_v_motor_slipcorr_kmh", "speed"),
    "acc_min": ("acc_min", "rel"),
    "t_tm_zero": ("t_Tm_zero", "time"),
    "t_lash": ("t_lash_crossed_s", "time"),
    "e_regen_kj": ("E_regen_kJ", "rel"),
    # t_track needs T_reg, which the reference-format CSV does not carry
    "t_track": (None, None),
}
#: keys the Python side computes only from the compliant set's extra columns
COMPLIANT_ONLY = {"jerk_peak_lp2", "speed_fluct_hub_kmh", "speed_fluct_fd_kmh",
                  "speed_fluct_motor_kmh", "speed_fluct_hub_slipcorr_kmh",
                  "speed_fluct_fd_slipcorr_kmh", "speed_fluct_motor_slipcorr_kmh"}


@pytest.fixture(scope="session")
def pgep_cli() -> Path:
    override = os.environ.get("PGEP_CLI")
    if override:
        if not Path(override).is_file():
            pytest.fail(f"PGEP_CLI={override} does not exist")
        return Path(override)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "test-opt" / "pgep"
    if os.environ.get("PGEP_SKIP_BUILD") != "1" or not exe.is_file():
        r = subprocess.run(["cargo", "build", "--profile", "test-opt", "--bin", "pgep"],
                           cwd=REPO, capture_output=True, text=True)
        if r.returncode != 0:
            pytest.fail(f"cargo build --profile test-opt --bin pgep failed:\n{r.stderr[-3000:]}")
    if not exe.is_file():
        pytest.fail(f"{exe} was not built")
    return exe


def simulate(cli: Path, tmp: Path, name: str, *args: str):
    """(the CSV as a record, the Rust metrics) of one `pgep simulate` run on the 1e-5 s grid."""
    csv, mj = tmp / f"{name}.csv", tmp / f"{name}.json"
    r = subprocess.run([str(cli), "simulate", *args, "--dt-out", "1e-5", "--out", str(csv),
                        "--metrics-json", str(mj)], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 0, r.stderr
    return pdata.load_csv(csv), json.loads(mj.read_text())


SCENARIOS = {
    # name: (CLI arguments, compliant set)
    "conventional": (["--t-end", "0.5"], False),
    "tsrbm": (["--shaper", "tsrbm", "--t-end", "0.5"], False),
    "compliant_conventional": (["--compliant", "--t-end", "0.7"], True),
}


@pytest.fixture(scope="module")
def runs(pgep_cli, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cross_language")
    out = {}
    for name, (args, compliant) in SCENARIOS.items():
        rec, rust = simulate(pgep_cli, tmp, name, *args)
        py = M.compute_metrics(rec, consts=P.metric_constants(compliant), n_planets=4)
        out[name] = (rust, py, compliant)
    return out


def _close(kind: str, rust: float, py: float) -> bool:
    if rust is None or py is None or (isinstance(rust, float) and math.isnan(rust)):
        return (rust is None or math.isnan(rust)) and (py is None or math.isnan(py))
    if kind == "speed":
        return abs(py - rust) <= SPEED_ATOL
    if kind == "time":
        return abs(py - rust) <= T_ATOL
    return abs(py - rust) <= RTOL * abs(rust)


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_rust_metrics_equal_python_metrics_on_the_same_record(runs, scenario):
    rust, py, compliant = runs[scenario]
    assert set(rust) == set(KEYS), f"the Rust metrics changed: {sorted(set(rust) ^ set(KEYS))}"
    bad, compared = [], 0
    for rk, (pk, kind) in KEYS.items():
        if pk is None or (rk in COMPLIANT_ONLY and not compliant):
            continue
        assert pk in py, f"compute_metrics has no {pk} ({scenario})"
        compared += 1
        if not _close(kind, rust[rk], py[pk]):
            bad.append(f"{rk}: Rust {rust[rk]!r}, Python {pk} {py[pk]!r}")
    print(f"{scenario}: {compared} metrics compared")
    assert compared >= (19 if compliant else 12)
    assert not bad, f"{scenario}:\n" + "\n".join(bad)


def test_j_from_both_languages_on_the_same_record(runs):
    """J of TS-RBM against Conventional (reference set), from the Rust metrics of the runs and
    from the Python metrics of their CSVs: the same within the metrics' tolerance."""
    consts = P.metric_constants(False)
    rust_ts, py_ts, _ = runs["tsrbm"]
    rust_conv, py_conv, _ = runs["conventional"]
    j_rust = O.objective(rust_ts, rust_conv, consts)
    j_py = O.objective(py_ts, py_conv, consts)
    print(f"J from the Rust metrics {j_rust!r}, from the Python metrics {j_py!r}")
    assert j_rust != O.PENALTY and 0.1 < j_rust < 10
    assert abs(j_py - j_rust) <= 4 * RTOL * j_rust
    # the Conventional run against itself is κ1 + κ2 = 1 in both languages
    assert O.objective(py_conv, py_conv, consts) == pytest.approx(consts.kappa_jerk + consts.kappa_arp)


def test_objective_is_the_crates_objective(pgep_cli, tmp_path):
    """`pgep optimize` reports the J that metrics::objective gave its optimum (final re-run) with
    the metrics of that run and of the Conventional reference: objective.py gives the same
    number from those metrics, with the Rust keys and with the Python keys."""
    out = tmp_path / "optimum.json"
    r = subprocess.run([str(pgep_cli), "optimize", "--pop", "4", "--gens", "1", "--jobs", "1",
                        "--out", str(out)], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 0, r.stderr
    final = json.loads(out.read_text())["final_run"]
    m, ref = final["metrics"], final["reference"]
    assert O.objective(m, ref) == pytest.approx(final["objective"], rel=1e-12)
    py_names = {KEYS[k][0]: v for k, v in m.items() if KEYS[k][0]}
    assert O.objective(py_names, ref) == pytest.approx(final["objective"], rel=1e-12)
    # and the guard: the same run with its lash crossing moved past window end - 0.1 s
    late = dict(m, t_lash=O.lash_guard() + 1e-5)
    assert O.objective(late, ref) == O.PENALTY
