"""The demo end to end through the FMU (``--quick --no-sweeps``: 1e-4 s, no sweeps, ~10 s of
simulation): both tables, the verdict and results.json, whose compliant-set changes must be
the published optima's (scripts/results/ga_compliant_*.json, `pgep simulate` at rtol 1e-9)."""

from __future__ import annotations

import json

import pytest

from pgep_py import demo, report


@pytest.fixture(scope="module")
def demo_out(fmu_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert demo.main(["--fmu", str(fmu_path), "--quick", "--no-sweeps", "--out", str(out)]) == 0
    return out


def test_results_json_holds_both_sets_and_the_verdict(demo_out):
    r = json.loads((demo_out / "results.json").read_text())
    # the paper set's keys stay as they were
    for key in ("written_by", "fmu", "tolerance", "output_interval_s", "stop_time_s", "set", "sign",
                "rattle_sensitive", "cases", "changes_pct"):
        assert key in r, key
    assert set(r["cases"]) >= {"conventional", "tsrbm"}
    c = r["compliant"]
    assert list(c["cases"]) == ["conventional", "tsrbm", *demo.COMPLIANT_GA]
    assert c["stop_time_s"] == pytest.approx(0.7) and c["rattle_sensitive"] == []
    # three sentences from the tables, a fourth from the published stop-budget front
    assert len(r["verdict"]) == 3 + demo.STOP_FRONT.is_file()
    if demo.STOP_FRONT.is_file():
        front = json.loads(demo.STOP_FRONT.read_text())
        assert r["verdict"][3] == report.stop_budget_verdict(
            front, f"scripts/results/{demo.STOP_FRONT.name}")
    best = min((k for k in c["cases"] if k != "conventional"), key=lambda k: c["cases"][k]["J"])
    assert f"the best shaper by J, {demo.NAMES[best]}" in r["verdict"][1]
    # the filtered jerk and the energy are converged metrics: the FMU (1e-8, 1e-4 s grid) gives
    # the optimiser's final re-run changes (1e-9, 1e-5 s) to within a percentage point
    for k, name in demo.COMPLIANT_GA.items():
        f = json.loads((demo.RESULTS_DIR / name).read_text())["final_run"]
        for key, ours in (("jerk_peak_filt", "jerk_peak_lp10"), ("e_regen_kj", "E_regen")):
            want = 100 * (f["metrics"][key] / f["reference"][key] - 1)
            assert c["changes_pct"][k][ours] == pytest.approx(want, abs=1.0), (k, key)


def test_comparison_md_has_both_tables(demo_out):
    md = (demo_out / "comparison.md").read_text()
    assert "## Table 3 layout: ours vs [W21]" in md
    assert "## Compliant set (`pgep-compliant.toml`, spec §15): shapers vs Conventional-RBM" in md
    assert "## Verdict" in md and "GA input-shaped" in md
    for png in ("fig_compliant_shapers.png", "fig_summary_ours_vs_paper.png", "fig26_arp_envelope.png"):
        assert (demo_out / png).stat().st_size > 10_000
