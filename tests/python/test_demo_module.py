"""The demo's table and figure code (scripts/pgep_py), fed with the reference runs instead
of FMU results. Needs no FMU; keeps scripts/demo from rotting while the FMU is rebuilt."""

from __future__ import annotations

import csv

import pytest

from pgep_py import data as pdata
from pgep_py import metrics as M
from pgep_py import plots, report


@pytest.fixture(scope="module")
def ref_runs():
    return {"conventional": pdata.reference_run("conventional"),
            "tsrbm": pdata.reference_run("tsrbm_dt090")}


def test_table3_layout_and_paper_values(ref_runs, tmp_path):
    w = pdata.windows_from_json(pdata.reference_metrics())
    mets = {k: M.compute_metrics(r, w) for k, r in ref_runs.items()}
    rows = report.table_rows(mets["conventional"], mets["tsrbm"])
    assert report.HEADER[:1] + report.HEADER[2:] == [
        "metric", "conventional ours", "TS-RBM ours", "change ours [%]",
        "conventional paper", "TS-RBM paper", "change paper [%]"]
    by_metric = {r[0]: r for r in rows}
    jerk = next(r for k, r in by_metric.items() if "10 Hz" in k)
    assert jerk[5:] == [10.1, 4.50, -55.4]
    arp = next(r for k, r in by_metric.items() if "0.20-0.22" in k)
    assert arp[5:] == [5.60, 3.60, -35.7]
    speed = next(r for k, r in by_metric.items() if "Speed" in k)
    assert speed[5:] == [2.0, 0.8, -60.0]
    # change column = (ts - conv)/conv: one sign convention, negative = better
    assert jerk[4] == pytest.approx(100 * (jerk[3] - jerk[2]) / jerk[2])
    # the rattle-sensitive rows carry their reproducibility, the converged ones do not
    raw = next(r for k, r in by_metric.items() if k.startswith("Peak vehicle jerk, raw"))
    assert raw[0].endswith("† (±15 %, post-impact rattle)")
    assert "†" not in jerk[0] and "†" not in arp[0] and "†" not in speed[0]
    text = report.format_text(report.HEADER, rows)
    assert text.count("\n") == len(rows) + 1
    md = report.format_markdown(report.HEADER, rows)
    assert md.splitlines()[0].startswith("| metric |")
    report.write_csv(tmp_path / "c.csv", report.HEADER, rows)
    with open(tmp_path / "c.csv") as f:
        assert len(list(csv.reader(f))) == len(rows) + 1
    ref_rows = report.reference_rows(mets["conventional"], mets["tsrbm"], pdata.reference_metrics(),
                                     "metrics_from_csv")
    for r in ref_rows:
        if "Speed" not in r[0]:          # the CSV's own speed fluct. is quantised (see test_metrics)
            assert abs(r[4]) < 0.5 and abs(r[7]) < 0.5, r


def test_figures_are_written(ref_runs, tmp_path):
    refs = {"conventional": ref_runs["conventional"], "TS-RBM": ref_runs["tsrbm"]}
    paths = [plots.motor_torque(ref_runs, refs, tmp_path), plots.vehicle_speed(ref_runs, refs, tmp_path),
             plots.jerk(ref_runs, refs, tmp_path), plots.arp_envelope(ref_runs, tmp_path),
             plots.distributions({3: ref_runs["conventional"]}, tmp_path)]
    rows = []
    for shaper, r in ((0, ref_runs["conventional"]), (1, ref_runs["tsrbm"])):
        for f in (0.5, 1.0):
            rows.append({"factor": f, "backlash_um": 56.82 * f, "shaper": shaper, **M.compute_metrics(r)})
    paths.append(plots.backlash_sweep(rows, tmp_path))
    paths.append(plots.backlash_time_histories({56.82: ref_runs["conventional"]}, tmp_path))
    for p in paths:
        assert p.exists() and p.stat().st_size > 10_000, p
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rattle_marks_mirror_the_rust_definition():
    """One definition of the rattle-sensitive metrics: src/app/table.rs RATTLE_SENSITIVE and
    RATTLE_NOTE; the demo (pgep_py.metrics) and README's tool (readme_results) mirror it."""
    import re

    from pgep_py.paths import REPO
    from pgep_py.tools import readme_results

    src = (REPO / "src" / "app" / "table.rs").read_text()
    m = re.search(r"pub const RATTLE_SENSITIVE: \[&str; \d+\] =\s*\[([^\]]*)\]", src)
    assert m, "RATTLE_SENSITIVE not found in src/app/table.rs"
    rust = tuple(re.findall(r'"([^"]+)"', m.group(1)))
    note = re.search(r'pub const RATTLE_NOTE: &str = "([^"]+)";', src).group(1)
    assert rust == M.RATTLE_SENSITIVE == readme_results.RATTLE_SENSITIVE
    assert note == M.RATTLE_NOTE == readme_results.RATTLE_NOTE


@pytest.fixture(scope="module")
def compliant_mets():
    from pgep_py import objective
    from pgep_py import params as pparams

    c = pparams.metric_constants(True)
    runs = {"conventional": pdata.reference_run("conventional", compliant=True),
            "tsrbm": pdata.reference_run("tsrbm_dt090", compliant=True)}
    mets = {k: M.compute_metrics(r, consts=c) for k, r in runs.items()}
    return runs, {k: {**m, "J": objective.objective(m, mets["conventional"], c)} for k, m in mets.items()}


def test_compliant_shaper_table_and_verdict(ref_runs, compliant_mets, tmp_path):
    from pgep_py import demo
    from pgep_py import params as pparams

    runs, cm = compliant_mets
    spec = report.shaper_rows_spec(pparams.metric_constants(True).windows)
    header, rows = report.shaper_table(cm, demo.NAMES, spec, compliant=True)
    assert header == ["metric", "unit", "Conventional", "TS-RBM cubic Δt 0.09 s", "change [%]"]
    keys = [k for _l, k, _u in spec]
    assert keys == ["jerk_peak_raw", "jerk_peak_filt", "arp_rms_paper", "arp_rms_long",
                    "speed_fluct_kmh", "E_regen_kJ", "J"]
    by_key = dict(zip(keys, rows))
    # the compliant windows (0.20-0.70 s) are in the labels; no rattle mark on the compliant set
    assert "(0.20-0.70 s)" in by_key["jerk_peak_raw"][0] and not any("†" in r[0] for r in rows)
    raw = by_key["jerk_peak_raw"]
    assert raw[4] == pytest.approx(100 * (raw[3] - raw[2]) / raw[2])
    assert by_key["J"][2] == pytest.approx(1.0)
    ref = pdata.reference_metrics(compliant=True)["profiles"]
    assert by_key["E_regen_kJ"][2] == pytest.approx(ref["conventional"]["metrics_from_csv"]["E_regen_kJ"], rel=1e-3)
    # on the paper set the same table marks the rattle-sensitive rows
    w = pdata.windows_from_json(pdata.reference_metrics())
    pm = {k: {**M.compute_metrics(r, w), "J": 1.0} for k, r in ref_runs.items()}
    _h, prow = report.shaper_table(pm, demo.NAMES, report.shaper_rows_spec(w), compliant=False)
    assert [r[0].endswith("†" + f" ({M.RATTLE_NOTE})") for r in prow][:4] == [True, False, False, True]
    # the verdict: three sentences, computed; the best shaper by J is the one named
    lines = report.verdict(pm, cm, demo.NAMES)
    assert len(lines) == 3 and lines[0].startswith("Paper set:")
    j10 = M.change_pct(pm["conventional"]["jerk_peak_filt"], pm["tsrbm"]["jerk_peak_filt"])
    assert f"{j10:+.0f} %" in lines[0]
    assert "TS-RBM cubic Δt 0.09 s" in lines[1]
    better = {**cm, "x": {**cm["tsrbm"], "J": 0.1, "E_regen_kJ": cm["conventional"]["E_regen_kJ"]}}
    lines2 = report.verdict(pm, better, {**demo.NAMES, "x": "shaper X"})
    assert "the best shaper by J, shaper X" in lines2[1]
    assert lines2[2].startswith("Use shaper X: it is also the best")
    # figures of the compliant set and the summary beside the paper's numbers
    names = {k: demo.NAMES[k] for k in runs}
    paths = [plots.compliant_shapers(runs, {"conventional": runs["conventional"]}, names,
                                     pparams.metric_constants(True).windows, tmp_path),
             plots.summary_vs_paper(pm, cm, demo.NAMES, tmp_path)]
    for p in paths:
        assert p.exists() and p.stat().st_size > 10_000, p


def test_demo_cases_come_from_the_result_files():
    """The compliant set's cases are the published optima's exact FMU parameters."""
    import json

    from pgep_py import demo

    cases = demo.compliant_cases()
    assert list(cases)[:2] == ["conventional", "tsrbm"]
    assert all(p["driveline_compliance"] for p in cases.values())
    for k, name in demo.COMPLIANT_GA.items():
        assert cases[k] == json.loads((demo.RESULTS_DIR / name).read_text())["fmu_parameters"]
