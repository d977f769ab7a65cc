"""README's result tables come from the files under scripts/results/ (issue 14 item 5, issue 15
item 1): the README is current with the files, and every published case and optimum re-runs
(`pgep simulate` with the file's exact parameters and tolerance) to the file's metrics.

Tolerance of the re-runs: relative 1e-6, or 1e-9 absolute for metrics that are 0 or a time on
the 1e-5 s grid. The CLI and the optimiser's final re-run use the same integrator at the same
rtol on the same machine, so they agree to rounding (measured: bit-identical); 1e-6 is 1000 x
the finest rtol and 100 x the coarsest (1e-8) of the files, so a changed parameter, set or
tolerance, which moves these metrics by 1e-4 and more, fails.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pgep_py.tools import readme_results as R

ROOT = Path(__file__).resolve().parents[2]
RTOL = 1e-6
ATOL = 1e-9


@pytest.fixture(scope="session")
def release_cli(fmu_path) -> Path:
    """target/release/pgep: scripts/build-fmu (run by the fmu_path fixture when the FMU is
    stale, and by scripts/test) builds it with the FMU; PGEP_RELEASE_CLI=path overrides."""
    override = os.environ.get("PGEP_RELEASE_CLI")
    exe = Path(override) if override else Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release" / "pgep"
    if not exe.is_file():
        pytest.fail(f"{exe} does not exist (run scripts/build-fmu)")
    return exe


def test_readme_result_tables_are_current():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "scripts"),
                                                       os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-m", "pgep_py.tools.readme_results", "--check"],
                       capture_output=True, text=True, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr


def test_check_fails_on_a_changed_file(tmp_path):
    sc = R.load_scenarios()
    body = R.render(sc)
    sc["cases"][1]["metrics"]["jerk_peak_raw"] *= 1.5
    assert R.render(sc) != body


def test_every_optimum_file_is_complete():
    reports = R.optima()
    assert {p.name for p, _ in reports} >= {"ga_paper_tsrbm.json", "ga_compliant_tsrbm.json"}
    for path, rep in reports:
        assert rep["command"][:2] == ["pgep", "optimize"], path
        assert "--seed" in rep["command"] and rep["ga"]["seed"] is not None, path
        assert rep["variables"] and rep["overrides"] and rep["fmu_parameters"], path
        assert rep["base"] in ("paper", "compliant"), path
        fr = rep["final_run"]
        assert fr["metrics"] and fr["reference"] and fr["rtol"] > 0, path


def _set_value(v) -> str:
    """A JSON override as the TOML text of `pgep simulate --set KEY=VALUE`."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v
    if isinstance(v, float):
        return repr(v)
    return json.dumps(v)


def _simulate(cli: Path, args: list[str], tmp: Path) -> dict:
    mj = tmp / "m.json"
    r = subprocess.run([str(cli), *args, "--metrics-json", str(mj)], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return json.loads(mj.read_text())


def _close(got: dict, want: dict, what: str):
    bad = []
    for k, w in want.items():
        g = got[k]
        if not math.isclose(g, w, rel_tol=RTOL, abs_tol=ATOL):
            bad.append(f"{k}: file {w!r}, re-run {g!r}")
    assert not bad, f"{what}: " + "; ".join(bad)


@pytest.mark.parametrize("case", range(len(R.SCENARIO_CASES)))
def test_standard_scenario_case_reruns_to_the_file(case, release_cli, tmp_path):
    c = R.load_scenarios()["cases"][case]
    assert c["command"][0] == "pgep"
    _close(_simulate(release_cli, c["command"][1:], tmp_path), c["metrics"],
           " ".join(c["command"]))


@pytest.mark.parametrize("name", [p.name for p, _ in R.optima()])
def test_published_optimum_reruns_to_its_metrics(name, release_cli, tmp_path):
    rep = json.loads((R.RESULTS / name).read_text())
    args = ["simulate"] + (["--compliant"] if rep["base"] == "compliant" else [])
    for k, v in rep["overrides"].items():
        args += ["--set", f"{k}={_set_value(v)}"]
    args += ["--rtol", repr(rep["final_run"]["rtol"])]
    _close(_simulate(release_cli, args, tmp_path), rep["final_run"]["metrics"], name)


def _robust_sets(rep: dict, corner: dict) -> list[str]:
    """`--set` arguments of a robust report's optimum at one corner (spec §21.4: backlash and
    iso_C_R, which scales the mean mesh stiffness, times the corner's factors)."""
    toml_name = "pgep-compliant.toml" if rep["base"] == "compliant" else "pgep-reference.toml"
    t = R.tomllib.loads((ROOT / "src" / "data" / toml_name).read_text())
    ov = dict(rep["overrides"])
    for key, f in (("backlash_normal_total_mm", corner["backlash"]), ("iso_C_R", corner["stiffness"])):
        ov[key] = float(ov.get(key, t[key])) * f
    args = []
    for k, v in ov.items():
        args += ["--set", f"{k}={_set_value(v)}"]
    return args


@pytest.mark.parametrize("name", [p.name for p, _ in R.robust_reports()])
def test_published_robust_optimum_reruns_to_its_metrics(name, release_cli, tmp_path):
    """The shaper x blending optimum (robust_*.json) re-runs to its file at every corner, its
    nominal fixed-split conventional reference too, and its stop's regenerated energy."""
    rep = json.loads((R.RESULTS / name).read_text())
    base = ["--compliant"] if rep["base"] == "compliant" else []
    assert rep["command"][:2] == ["pgep", "optimize"] and "--seed" in rep["command"]
    for r in rep["corners"]:
        args = ["simulate", *base, *_robust_sets(rep, r["corner"]), "--rtol", repr(r["rtol"])]
        _close(_simulate(release_cli, args, tmp_path), r["metrics"], f"{name} {r['corner']}")
    nominal = rep["corners"][0]
    conv = ["simulate", *base, *_robust_sets(rep, nominal["corner"]), "--set", "shaper=conventional",
            "--set", "blending=fixed", "--rtol", repr(nominal["rtol"])]
    _close(_simulate(release_cli, conv, tmp_path), nominal["reference"], f"{name} reference")
    sj = tmp_path / "stop.json"
    stop = ["stop", *base, *_robust_sets(rep, nominal["corner"]), "--set",
            f"solver_rtol={nominal['rtol']!r}", "--set", "integrator=accurate", "--json", str(sj)]
    r = subprocess.run([str(release_cli), *stop], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    got = json.loads(sj.read_text())
    for k in ("e_regen_stop_kj", "e_friction_stop_kj", "distance_m", "t_stop_s"):
        assert math.isclose(got[k], rep["stop"][k], rel_tol=RTOL, abs_tol=ATOL), (k, got[k], rep["stop"][k])
    # the budget the search was run under holds at the final tolerance
    frac = rep.get("stop_energy_frac")
    if frac:
        assert rep["stop"]["e_regen_stop_kj"] >= frac * rep["stop_reference"]["e_regen_stop_kj"]


@pytest.mark.parametrize("name", [p.name for p, rep in R.pareto_reports() if rep.get("jerk_end")])
def test_published_front_member_reruns_to_its_metrics(name, release_cli, tmp_path):
    """The robust Pareto front's least-jerk member (pareto_robust_*.json, `jerk_end`) re-runs
    from its FMU parameters to its file at the nominal corner and over the stop, and README's
    verdict on it is the one the file gives."""
    rep = json.loads((R.RESULTS / name).read_text())
    j = rep["jerk_end"]
    assert rep["command"][:2] == ["pgep", "optimize"] and "--pareto" in rep["command"]
    sets = ["--compliant"] if "--compliant" in rep["command"] else []
    for k, v in j["fmu_parameters"].items():
        sets += ["--set", f"{k}={_set_value(v)}"]
    nominal = j["corners"][0]
    assert nominal["corner"] == {"backlash": 1.0, "stiffness": 1.0}
    args = ["simulate", *sets, "--rtol", repr(nominal["rtol"])]
    _close(_simulate(release_cli, args, tmp_path), nominal["metrics"], f"{name} jerk_end")
    sj = tmp_path / "stop.json"
    stop = ["stop", *sets, "--set", f"solver_rtol={nominal['rtol']!r}", "--set",
            "integrator=accurate", "--json", str(sj)]
    r = subprocess.run([str(release_cli), *stop], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    got = json.loads(sj.read_text())
    for k in ("e_regen_stop_kj", "distance_m"):
        assert math.isclose(got[k], j["stop"][k], rel_tol=RTOL, abs_tol=ATOL), (k, got[k], j["stop"][k])
    text = "\n".join(R.render_rerun(j))
    assert ("It meets" in text) == all(
        (j["worst"]["jerk_raw_pct"] <= R.GOAL["jerk_raw_pct"],
         j["worst"]["arp_long_pct"] <= R.GOAL["arp_long_pct"],
         j["stop_change_pct"] >= R.GOAL["stop_change_pct"]))


def test_robust_block_renders_from_the_files():
    """README's ROBUST block is rendered from robust_*.json / pareto_robust_*.json (a changed
    number in a file changes the block)."""
    reps, fronts = R.robust_reports(), R.pareto_reports()
    if not reps:
        pytest.skip("no robust_*.json published")
    body = R.render_robust(reps, fronts)
    reps[0][1]["corners"][0]["changes"]["jerk_raw_pct"] += 7.0
    assert R.render_robust(reps, fronts) != body


def test_reference_agreement_is_computed_from_both_files():
    """The RESULTS block's agreement with the reference implementation is computed from
    standard_scenario.json and tests/data/compliant_metrics.json (a changed reference value
    changes it), and lies within the tests' 2 % acceptance."""
    sc = R.load_scenarios()
    ref = json.loads(R.REFERENCE_COMPLIANT.read_text())
    worst = R.reference_agreement(sc, ref)
    assert 0 < worst <= 2.0, worst
    body = R.render(sc, ref=ref)
    assert f"to {worst:.2g} % at worst" in body
    ref["profiles"]["conventional"]["metrics_dt1e5"]["E_regen_kJ"] *= 1.015
    assert R.reference_agreement(sc, ref) == pytest.approx(100 * (1 - 1 / 1.015), rel=1e-3)
    assert R.render(sc, ref=ref) != body
