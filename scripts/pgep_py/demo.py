"""pgep_py.demo: the paper's Table 3 and figures, computed THROUGH dist/PGEP.fmu with fmpy.

Run ``scripts/demo`` (sets up .venv and builds the FMU first) or, from the repository root,
``.venv/bin/python -m pgep_py.demo --help``.

Runs (all 0 ... 0.6 s, Ec-BD unless stated):
  1. standard scenario, shaper 0 (Conventional-RBM) and shaper 1 (TS-RBM cubic, tsrbm_dt 0.09)
     -> metrics, Table 3 layout (stdout, out/comparison.csv, out/comparison.md),
        figures 21 (motor torque), 24 (speed), 25 (jerk), 26 (a_rp envelope);
     and the GA-optimised cubic of the paper set (scripts/results/ga_paper_tsrbm.json);
  2. compliant set (pgep-compliant.toml, spec §15: half-shafts and tyre, 0 ... 0.7 s):
     Conventional-RBM, the TS-RBM reference cubic (Δt 0.09 s) and the published GA optima
     (scripts/results/ga_compliant_*.json: cubic, input-shaped, two-stage with hydraulic fill)
     -> the shaper table with E_regen and J (stdout, out/comparison.md, comparison_compliant.csv),
        fig_compliant_shapers.png; then a verdict computed from both sets (three sentences,
        and a fourth from the published stop-budget front, STOP_FRONT) and
        fig_summary_ours_vs_paper.png (ours beside [W21]'s numbers);
  3. distributions 1/2/3 with Conventional-RBM -> figure 13-17 (speed, jerk, a_rp, torques);
  4. backlash sweep backlash_sun = backlash_ring in {0.5, 1, 1.5, 2} x the nominal half
     backlash (5.682e-5 m, src/data), both shapers -> figures 18-20, out/backlash_sweep.csv.

Output grid: by default 1e-5 s, the grid the spec defines the metrics on (§16.1), compared
with metrics.json -> metrics_dt1e5; with --output-interval 1e-4 the metrics follow the
1e-4 s CSV convention and are compared with metrics_from_csv.
"""

from __future__ import annotations

import argparse
import json
import csv
import sys
import time
from pathlib import Path

from . import data as pdata
from . import fmu as pfmu
from . import metrics as M
from . import params as pparams
from . import objective, plots, report
from .paths import DIST_FMU, OUT_DIR, RESULTS_DIR

#: the nominal half backlash Δb of the reference set [m] (§3)
BACKLASH_NOMINAL = pparams.metric_constants().backlash
BACKLASH_FACTORS = (0.5, 1.0, 1.5, 2.0)
#: the two shapers of Table 3; TS-RBM with the reference set's Δt (ts_delta_t_s = 0.09 s)
SHAPERS = {"conventional": {"shaper": 0},
           "tsrbm": {"shaper": 1, "tsrbm_dt": pparams.load(False)["ts_delta_t_s"]}}
# the GA optimum of the TS-RBM cubic on this (paper) parameter set, found by
# `pgep optimize --shaper tsrbm` (spec §8 objective, fixed windows); the FMU takes it by name
GA_RESULT = RESULTS_DIR / "ga_paper_tsrbm.json"
#: the robust shaper x blending front under the stop's energy budget (spec §21.4)
STOP_FRONT = RESULTS_DIR / "pareto_robust_compliant_input_shaped.json"
#: the compliant set's cases: the two shapers of Table 3 on the compliant driveline, then the
#: published GA optima (README's compliant-set table), by their result files
COMPLIANT_SHAPERS = {
    "conventional": {"driveline_compliance": True, "shaper": 0},
    "tsrbm": {"driveline_compliance": True, "shaper": 1,
              "tsrbm_dt": pparams.load(True)["ts_delta_t_s"]},
}
COMPLIANT_GA = {"ga_tsrbm": "ga_compliant_tsrbm.json",
                "ga_input_shaped": "ga_compliant_input_shaped.json",
                "ga_two_stage_fill": "ga_compliant_two_stage_fill.json"}
#: column names of the shaper tables and the verdict
NAMES = {"conventional": "Conventional-RBM", "tsrbm": "TS-RBM cubic Δt 0.09 s",
         "ga": "GA cubic (paper-set optimum)", "ga_tsrbm": "GA cubic", "ga_input_shaped": "GA input-shaped",
         "ga_two_stage_fill": "GA two-stage + fill"}


def ga_shaper(path: Path = GA_RESULT) -> dict | None:
    """The FMU parameters of a `pgep optimize` report (None if the file is missing)."""
    if not path.exists():
        return None
    return dict(json.loads(path.read_text())["fmu_parameters"])


def compliant_cases() -> dict[str, dict]:
    """The compliant set's cases (FMU parameters by name), Conventional first."""
    cases = dict(COMPLIANT_SHAPERS)
    for k, name in COMPLIANT_GA.items():
        p = ga_shaper(RESULTS_DIR / name)
        if p is not None:
            cases[k] = p
    return cases


def with_objective(mets: dict[str, dict], consts) -> dict[str, dict]:
    """``mets`` with J (spec §8/§15.7, Conventional = the reference) added to every case."""
    ref = mets["conventional"]
    return {k: {**m, "J": objective.objective(m, ref, consts)} for k, m in mets.items()}


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="scripts/demo (= python -m pgep_py.demo)", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(DIST_FMU), help="FMU to run (default dist/PGEP.fmu)")
    ap.add_argument("--out", default=str(OUT_DIR), help="output folder (default out/)")
    ap.add_argument("--output-interval", type=float, default=1e-5,
                    help="output (= communication) interval of the main runs [s] (default 1e-5)")
    ap.add_argument("--sweep-interval", type=float, default=None,
                    help="interval of the distribution and backlash runs (default: --output-interval)")
    ap.add_argument("--quick", action="store_true", help="1e-4 s everywhere (about 10x faster)")
    ap.add_argument("--no-sweeps", action="store_true", help="only the two main runs and Table 3")
    ap.add_argument("--stop-time", type=float, default=0.6)
    return ap.parse_args(argv)


def _run(fmu, params, args, interval, label, n=4, stop_time=None):
    t = time.perf_counter()
    res = pfmu.simulate(fmu, params, stop_time or args.stop_time, interval, pfmu.standard_outputs(n),
                        progress=label)
    print(f"    {label}: {len(res)} samples in {time.perf_counter() - t:.1f} s", flush=True)
    return res


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.quick:
        args.output_interval = 1e-4
    sweep_dt = args.sweep_interval or args.output_interval
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fmu = args.fmu
    if not Path(fmu).is_file():
        print(f"error: {fmu} not found (run scripts/build-fmu)", file=sys.stderr)
        return 2

    ref_json = pdata.reference_metrics()
    windows = pdata.windows_from_json(ref_json)
    fine = args.output_interval <= 1e-5 * (1 + 1e-9)
    ref_key = "metrics_dt1e5" if fine else "metrics_from_csv"
    grid = f"{args.output_interval:g} s output grid"
    print(f"PGEP demo through {fmu}\n  metrics on the {grid} "
          f"({'the spec grid, compared with metrics_dt1e5' if fine else 'CSV convention, compared with metrics_from_csv'})")

    # ---------------------------------------------------------------- 1. main runs
    print("[1/4] standard scenario, paper set: Conventional-RBM, TS-RBM and the GA cubic")
    runs = {k: _run(fmu, p, args, args.output_interval, f"{k} ({grid})") for k, p in SHAPERS.items()}
    mets = {k: M.compute_metrics(r, windows) for k, r in runs.items()}

    rows = report.table_rows(mets["conventional"], mets["tsrbm"])
    ref_rows = report.reference_rows(mets["conventional"], mets["tsrbm"], ref_json, ref_key)
    text = report.format_text(report.HEADER, rows)
    print("\nTable 3 layout: ours (through the FMU) vs [W21]\n")
    print(text)
    for n in report.NOTES:
        print("  * " + n)
    print(f"\nOurs vs the independent reference implementation (metrics.json -> {ref_key}):\n")
    print(report.format_text(report.REF_HEADER, ref_rows))

    ga = ga_shaper()
    ga_rows = None
    if ga is not None:
        runs["ga"] = _run(fmu, ga, args, args.output_interval, f"GA-optimised cubic ({grid})")
        mets["ga"] = M.compute_metrics(runs["ga"], windows)
        ga_rows = report.table_rows(mets["conventional"], mets["ga"])
        ga_header = [h.replace("TS-RBM ours", "GA cubic ours") for h in report.HEADER]
        print("\nGA-optimised TS-RBM cubic (scripts/results/ga_paper_tsrbm.json, "
              f"FMU parameters {ga}) vs Conventional-RBM, through the FMU:\n")
        print(report.format_text(ga_header, ga_rows))

    mets = with_objective(mets, pparams.metric_constants(False))

    # ---------------------------------------------------------------- 2. compliant set
    print("\n[2/4] standard scenario, compliant set (spec §15): Conventional-RBM, the TS-RBM "
          "reference cubic and the published GA optima")
    c_cases = compliant_cases()
    c_consts = {k: pparams.metric_constants(True, fmu_params=p) for k, p in c_cases.items()}
    c_stop = max(hi for _lo, hi in c_consts["conventional"].windows.values())
    c_runs = {k: _run(fmu, p, args, args.output_interval, f"compliant, {NAMES[k]} ({grid})",
                      stop_time=c_stop) for k, p in c_cases.items()}
    c_mets = with_objective({k: M.compute_metrics(r, consts=c_consts[k]) for k, r in c_runs.items()},
                            c_consts["conventional"])
    c_spec = report.shaper_rows_spec(c_consts["conventional"].windows)
    c_header, c_rows = report.shaper_table(c_mets, NAMES, c_spec, compliant=True)
    c_sources = {k: f"scripts/results/{n}" for k, n in COMPLIANT_GA.items() if k in c_cases}
    c_notes = [f"Change vs Conventional on the same set and windows: {M.SIGN_CONVENTION} "
               "(E_regen: negative = energy given up).",
               "No row is rattle-marked: on the compliant set every metric agrees with the "
               "reference implementation to 2 % (tests/data/README.md).",
               "GA optima (exact parameters in their files, re-run here through the FMU): "
               + "; ".join(f"{NAMES[k]}: {v}" for k, v in c_sources.items()) + "."]
    if not fine:
        c_notes.append("This grid is coarser than 1e-5 s: point-sampled a_rp RMS aliases by "
                       "-33 %/+43 % on the compliant set (tests/data/README.md).")
    print(f"\nCompliant set: shapers vs Conventional-RBM, through the FMU ({grid}, 0-{c_stop:g} s)\n")
    print(report.format_text(c_header, c_rows))
    for n in c_notes:
        print("  * " + n)
    lines = report.verdict(mets, c_mets, NAMES)
    if STOP_FRONT.is_file():
        front = json.loads(STOP_FRONT.read_text())
        if front.get("jerk_end"):
            lines.append(report.stop_budget_verdict(front, f"scripts/results/{STOP_FRONT.name}"))
    print("\nVerdict (computed from the tables above and the published stop-budget front):")
    for n in lines:
        print("  " + n)

    report.write_csv(out / "comparison.csv", report.HEADER, rows)
    report.write_csv(out / "comparison_compliant.csv", c_header, c_rows)
    report.write_csv(out / "comparison_vs_reference.csv", report.REF_HEADER, ref_rows)
    if ga_rows is not None:
        report.write_csv(out / "comparison_ga.csv", ga_header, ga_rows)
    md = ["# PGEP: Conventional-RBM vs TS-RBM through dist/PGEP.fmu", "",
          f"Standard scenario (Ec-BD, 80 km/h, t0 = 0.2 s, N = 4), fmpy co-simulation, {grid}.", "",
          "## Table 3 layout: ours vs [W21]", "", report.format_markdown(report.HEADER, rows), ""]
    md += [f"* {n}" for n in report.NOTES]
    md += ["", f"## Ours vs the independent reference implementation (`metrics.json` → `{ref_key}`)", "",
           report.format_markdown(report.REF_HEADER, ref_rows), ""]
    if ga_rows is not None:
        md += ["## GA-optimised TS-RBM cubic (`scripts/results/ga_paper_tsrbm.json`) vs Conventional-RBM", "",
               f"FMU parameters: `{ga}`", "", report.format_markdown(ga_header, ga_rows), ""]
    md += ["## Compliant set (`pgep-compliant.toml`, spec §15): shapers vs Conventional-RBM", "",
           report.format_markdown(c_header, c_rows), ""] + [f"* {n}" for n in c_notes]
    md += ["", "## Verdict", ""] + lines
    (out / "comparison.md").write_text("\n".join(md) + "\n")
    # the demo's results file: what it ran, how, and every metric (CLI names, one sign convention)
    results = {
        "written_by": "python -m pgep_py.demo " + " ".join(argv if argv is not None else sys.argv[1:]),
        "fmu": str(fmu), "tolerance": "the FMU's default (DefaultExperiment tolerance 1e-8)",
        "output_interval_s": args.output_interval, "stop_time_s": args.stop_time,
        "set": "paper set (pgep-reference.toml), Ec-BD, 80 km/h", "sign": M.SIGN_CONVENTION,
        "rattle_sensitive": {"metrics": list(M.RATTLE_SENSITIVE), "note": M.RATTLE_NOTE},
        "cases": {k: M.cli_metrics(v) for k, v in mets.items()},
        "changes_pct": {k: {M.cli_name(n): M.change_pct(mets["conventional"][n], v[n])
                            for n in ("jerk_peak_raw", "jerk_peak_filt", "arp_rms_long")}
                        for k, v in mets.items() if k != "conventional"},
        "compliant": {
            "set": "compliant set (pgep-compliant.toml, spec §15), Ec-BD, 80 km/h",
            "stop_time_s": c_stop, "windows_s": c_consts["conventional"].windows,
            "rattle_sensitive": [], "fmu_parameters": c_cases, "sources": c_sources,
            "cases": {k: M.cli_metrics(v) for k, v in c_mets.items()},
            "changes_pct": {k: {M.cli_name(n): M.change_pct(c_mets["conventional"][n], v[n])
                                for n in ("jerk_peak_raw", "jerk_peak_filt", "arp_rms_paper",
                                          "arp_rms_long", "speed_fluct_kmh", "E_regen_kJ", "J")}
                            for k, v in c_mets.items() if k != "conventional"},
        },
        "verdict": lines,
    }
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float) + "\n")

    refs = {"conventional": pdata.reference_run("conventional"),
            "TS-RBM": pdata.reference_run("tsrbm_dt090")}
    figs = [plots.motor_torque(runs, refs, out), plots.vehicle_speed(runs, refs, out),
            plots.jerk(runs, refs, out), plots.arp_envelope(runs, out)]
    c_refs = {"conventional": pdata.reference_run("conventional", compliant=True),
              "tsrbm": pdata.reference_run("tsrbm_dt090", compliant=True)}
    figs.append(plots.compliant_shapers(c_runs, c_refs, {k: NAMES[k] for k in c_runs},
                                        c_consts["conventional"].windows, out))
    figs.append(plots.summary_vs_paper(mets, c_mets, NAMES, out))

    if not args.no_sweeps:
        # ------------------------------------------------------------ 2. distributions
        print("[3/4] braking distributions 1/2/3 (Conventional-RBM)")
        dist_runs = {}
        for d in (1, 2, 3):
            if d == 3 and sweep_dt == args.output_interval:
                dist_runs[d] = runs["conventional"]
            else:
                dist_runs[d] = _run(fmu, {"distribution": d, "shaper": 0}, args, sweep_dt, f"distribution {d}")
        figs.append(plots.distributions(dist_runs, out))

        # ------------------------------------------------------------ 3. backlash sweep
        print("[4/4] backlash sweep (backlash_sun = backlash_ring)")
        sweep_rows, conv_hist = [], {}
        for f in BACKLASH_FACTORS:
            b = f * BACKLASH_NOMINAL
            for name, p in SHAPERS.items():
                if f == 1.0 and sweep_dt == args.output_interval:
                    r = runs[name]
                else:
                    r = _run(fmu, {**p, "backlash_sun": b, "backlash_ring": b}, args, sweep_dt,
                             f"{name}, backlash x{f:g}")
                m = M.compute_metrics(r, windows, backlash=b)
                sep, imp = M.first_sun_impact(r["time"], r["delta_s1"], b)
                sweep_rows.append({"factor": f, "backlash_um": b * 1e6, "shaper": p["shaper"],
                                   "first_separation_s": sep, "first_impact_s": imp, **m})
                if name == "conventional":
                    conv_hist[b * 1e6] = r
        keys = ["factor", "backlash_um", "shaper", "first_separation_s", "first_impact_s"] + list(M.CORE_KEYS)
        with open(out / "backlash_sweep.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(keys)
            for r in sweep_rows:
                w.writerow(["" if r[k] is None else (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in keys])
        figs.append(plots.backlash_sweep(sweep_rows, out))
        figs.append(plots.backlash_time_histories(conv_hist, out))

    print("\nwritten:")
    for p in [out / "comparison.csv", out / "comparison.md", out / "comparison_vs_reference.csv",
              out / "comparison_compliant.csv", out / "results.json"] + ([out / "comparison_ga.csv"] if ga_rows is not None else []) + figs \
            + ([] if args.no_sweeps else [out / "backlash_sweep.csv"]):
        print(f"  {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
