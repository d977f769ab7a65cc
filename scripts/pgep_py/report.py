"""The Table 3 comparison: ours (through the FMU) vs the paper [W21] (and vs the reference)."""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path

from .metrics import RATTLE_NOTE, RATTLE_SENSITIVE, SIGN_CONVENTION, change_pct
from .paths import PAPER_TABLE3_TOML


def paper_table(path: str | Path = PAPER_TABLE3_TOML) -> dict[str, dict]:
    """[W21]'s own numbers (src/data/paper-table3.toml, the one copy): table name -> entry
    with label, metric, unit, conventional, tsrbm, change_pct (negative = better), source."""
    with open(path, "rb") as f:
        return tomllib.load(f)


def _paper(table: dict) -> dict[str, tuple[float, float, float]]:
    """entry -> (conventional, TS-RBM, change in %): the project's one sign convention,
    change vs Conventional, negative = better (as paper-table3.toml holds it)."""
    return {k: (e["conventional"], e["tsrbm"], e["change_pct"]) for k, e in table.items()}


#: [W21] Table 3 (simulation results) and Section 3 text (speed fluctuation, Fig. 24):
#: entry of paper-table3.toml -> (conventional, TS-RBM, change %)
PAPER = _paper(paper_table())

# row key, label, metric key, unit, paper entry (a table of paper-table3.toml)
ROWS = [
    ("jerk_raw", "Peak vehicle jerk, raw (0.20-0.50 s)", "jerk_peak_raw", "m/s3", "jerk"),
    ("jerk_lp10", "Peak vehicle jerk, 10 Hz low-pass (0.20-0.50 s)", "jerk_peak_filt", "m/s3", "jerk"),
    ("arp_paper", "RMS a_rp, planet mean (0.20-0.22 s)", "arp_rms_paper", "m/s2", "arp_rms"),
    ("arp_long", "RMS a_rp, planet mean (0.20-0.50 s)", "arp_rms_long", "m/s2", None),
    ("arp_planet", "RMS a_rp, per planet (0.20-0.50 s)", "arp_planet_rms_long", "m/s2", None),
    ("speed", "Speed fluctuation p-p of v - v_ref (0.20-0.50 s)", "speed_fluct_kmh", "km/h", "speed_fluct"),
]

HEADER = ["metric", "unit", "conventional ours", "TS-RBM ours", "change ours [%]",
          "conventional paper", "TS-RBM paper", "change paper [%]"]

NOTES = [
    f"Change = (TS-RBM - conventional) / conventional: {SIGN_CONVENTION}.",
    f"† = {RATTLE_NOTE}: after the first backlash impact the gear rattle is reproducible between "
    "implementations only statistically (tests/data/README.md), so these rows and their "
    "deviations from the reference vary by about 15 %.",
    "Paper values (src/data/paper-table3.toml): [W21] Table 3 (simulation): vehicle jerk "
    "{jerk[0]:g} -> {jerk[1]:g} m/s3 ({jerk[2]:g} %), a_rp RMS 0.20-0.22 s {arp_rms[0]:g} -> "
    "{arp_rms[1]:g} m/s2 ({arp_rms[2]:g} %); speed fluctuation {speed_fluct[0]:g} -> "
    "{speed_fluct[1]:g} km/h ({speed_fluct[2]:g} %) from the text on Fig. 24. The paper gives one "
    "'vehicle jerk' figure without a filter, so it is listed against both the raw and the 10 Hz "
    "low-pass jerk.".format(**PAPER),
    "The TS-RBM change of a_rp in 0.20-0.22 s is a window artefact: the cubic reaches "
    "T_m = 0 only at 0.261 s, so the gears have not crossed the backlash inside the paper's "
    "window (spec section 13); the 0.20-0.50 s rows compare the two fairly.",
    "TS-RBM = reference smooth cubic of the spec (section 7), dt = 0.09 s, f'(0) = 0, "
    "f'(dt) = dT_reg/dt; Ec-BD, 80 km/h, t0 = 0.2 s, N = 4.",
]


def _label(label: str, metric: str) -> str:
    """The row label, with the rattle mark when the metric is rattle-sensitive."""
    return f"{label} † ({RATTLE_NOTE})" if metric in RATTLE_SENSITIVE else label


def _fmt(x, unit=""):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if unit == "%":
        return f"{x:+.1f}"
    if abs(x) >= 100:
        return f"{x:.1f}"
    s = f"{x:#.3g}"
    return s[:-1] if s.endswith(".") else s


def table_rows(conv: dict, ts: dict) -> list[list]:
    rows = []
    for _key, label, mk, unit, pk in ROWS:
        c, t = conv.get(mk), ts.get(mk)
        ch = change_pct(c, t) if c is not None and t is not None else None
        pc, pt, pr = PAPER[pk] if pk else (None, None, None)
        rows.append([_label(label, mk), unit, c, t, ch, pc, pt, pr])
    return rows


def reference_rows(conv: dict, ts: dict, ref_json: dict, key: str) -> list[list]:
    """ours vs the independent reference implementation (metrics.json -> ``key``)."""
    rc = ref_json["profiles"]["conventional"][key]
    rt = ref_json["profiles"]["tsrbm_dt090"][key]
    out = []
    for _key, label, mk, unit, _pk in ROWS:
        dc = 100 * (conv[mk] / rc[mk] - 1) if rc.get(mk) else None
        dt = 100 * (ts[mk] / rt[mk] - 1) if rt.get(mk) else None
        out.append([_label(label, mk), unit, conv[mk], rc.get(mk), dc, ts[mk], rt.get(mk), dt])
    return out


REF_HEADER = ["metric", "unit", "conventional ours", "conventional reference", "deviation [%]",
              "TS-RBM ours", "TS-RBM reference", "deviation [%]"]


def format_text(header, rows) -> str:
    cells = [[str(h) for h in header]]
    for r in rows:
        cells.append([r[0], r[1]] + [_fmt(x, "%" if "[%]" in header[i + 2] else "")
                                     for i, x in enumerate(r[2:])])
    widths = [max(len(c[i]) for c in cells) for i in range(len(header))]
    lines = []
    for k, c in enumerate(cells):
        lines.append(" | ".join(s.ljust(w) if i < 2 else s.rjust(w) for i, (s, w) in enumerate(zip(c, widths))))
        if k == 0:
            lines.append("-+-".join("-" * w for w in widths))
    return "\n".join(lines)


def format_markdown(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|"]
    for r in rows:
        out.append("| " + " | ".join([r[0], r[1]] + [_fmt(x, "%" if "[%]" in header[i + 2] else "")
                                                     for i, x in enumerate(r[2:])]) + " |")
    return "\n".join(out)


def write_csv(path: Path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([("" if x is None else (f"{x:.6g}" if isinstance(x, float) else x)) for x in r])


# --------------------------------------------------------------------------- shaper tables
def _window_label(w) -> str:
    return f"{w[0]:.2f}-{w[1]:.2f} s"


def shaper_rows_spec(windows: dict) -> list[tuple[str, str, str]]:
    """(label, metric key, unit) of the shaper comparison (the compliant set's table), the
    windows from the parameter set. E_regen: higher is better (the sign note says so)."""
    return [
        (f"Peak vehicle jerk, raw ({_window_label(windows['jerk'])})", "jerk_peak_raw", "m/s3"),
        (f"Peak vehicle jerk, 10 Hz low-pass ({_window_label(windows['jerk'])})", "jerk_peak_filt", "m/s3"),
        (f"RMS a_rp, planet mean ({_window_label(windows['arp'])})", "arp_rms_paper", "m/s2"),
        (f"RMS a_rp, planet mean ({_window_label(windows['arp_long'])})", "arp_rms_long", "m/s2"),
        (f"Speed fluctuation p-p of v - v_ref ({_window_label(windows['speed'])})", "speed_fluct_kmh", "km/h"),
        (f"E_regen = -int T_m w_sun dt ({_window_label(windows['speed'])}; higher = better)",
         "E_regen_kJ", "kJ"),
        ("J, the optimiser's objective (spec 15.7; Conventional = 1)", "J", "-"),
    ]


def shaper_table(mets: dict[str, dict], names: dict[str, str], spec, compliant: bool):
    """Header and rows of metric × shaper: the Conventional value, then per shaper its value
    and its change vs Conventional [%] (negative = better; E_regen: negative = energy lost).
    ``mets``: case -> metrics, "conventional" first; ``names``: case -> column name. Rows of
    rattle-sensitive metrics carry the mark on the paper set (``compliant`` false) only."""
    cases = [k for k in mets if k != "conventional"]
    header = ["metric", "unit", "Conventional"]
    for k in cases:
        header += [names[k], "change [%]"]
    rows = []
    for label, key, unit in spec:
        c = mets["conventional"].get(key)
        row = [label if compliant else _label(label, key), unit, c]
        for k in cases:
            x = mets[k].get(key)
            row += [x, change_pct(c, x) if c is not None and x is not None else None]
        rows.append(row)
    return header, rows


def _best(cases: list[str], mets: dict, key: str = "J") -> str | None:
    ok = [k for k in cases if mets[k].get(key) is not None and math.isfinite(mets[k][key])]
    return min(ok, key=lambda k: mets[k][key]) if ok else None


def verdict(paper: dict[str, dict], compliant: dict[str, dict], names: dict[str, str],
            energy_frac: float = 0.95) -> list[str]:
    """Three sentences computed from the numbers: does TS-RBM work on the paper set (against
    [W21] Table 3), which shaper is best on the compliant set (lowest J), and which to use if
    at most (1 - ``energy_frac``) of the regenerated energy may be lost."""
    def c(m, k, key):
        return change_pct(m["conventional"][key], m[k][key])

    pj, pa = PAPER["jerk"][2], PAPER["arp_rms"][2]
    j10, along = c(paper, "tsrbm", "jerk_peak_filt"), c(paper, "tsrbm", "arp_rms_long")
    works = j10 <= 0.5 * pj
    s1 = (f"Paper set: the TS-RBM reference cubic changes the 10 Hz jerk by {j10:+.0f} % and the "
          f"long-window a_rp († {RATTLE_NOTE}) by {along:+.0f} % against Conventional, where [W21] Table 3 reports "
          f"{pj:+.0f} % jerk and {pa:+.0f} % a_rp, so it {'reaches' if works else 'does not reach'} "
          f"half of the paper's jerk reduction")
    others = [k for k in paper if k not in ("conventional", "tsrbm")]
    bp = _best(others, paper)
    if bp is not None:
        s1 += (f"; the best other shaper there ({names[bp]}) gives {c(paper, bp, 'jerk_peak_filt'):+.0f} % "
               f"10 Hz jerk and {c(paper, bp, 'arp_rms_long'):+.0f} % a_rp.")
    else:
        s1 += "."
    cases = [k for k in compliant if k != "conventional"]
    best = _best(cases, compliant)
    ref = "tsrbm"
    s2 = (f"Compliant driveline: the reference cubic gives {c(compliant, ref, 'jerk_peak_raw'):+.0f} % raw "
          f"jerk and {c(compliant, ref, 'arp_rms_long'):+.0f} % long-window a_rp; the best shaper by J, "
          f"{names[best]} (J = {compliant[best]['J']:.2f}), gives {c(compliant, best, 'jerk_peak_raw'):+.0f} % "
          f"raw jerk, {c(compliant, best, 'jerk_peak_filt'):+.0f} % 10 Hz jerk and "
          f"{c(compliant, best, 'arp_rms_long'):+.0f} % a_rp at {c(compliant, best, 'E_regen_kJ'):+.0f} % "
          f"regenerated energy.")
    lim = 100.0 * (energy_frac - 1.0)
    keep = [k for k in cases if c(compliant, k, "E_regen_kJ") >= lim]
    bk = _best(keep, compliant)
    if bk is None:
        s3 = (f"Use {names[best]} where regenerated energy may be given up; no shaper here keeps "
              f"{100 * energy_frac:.0f} % of E_regen.")
    elif bk == best:
        s3 = f"Use {names[best]}: it is also the best that keeps {100 * energy_frac:.0f} % of E_regen."
    else:
        s3 = (f"Use {names[best]} where regenerated energy may be given up; keeping at least "
              f"{100 * energy_frac:.0f} % of E_regen, the best is {names[bk]} "
              f"({c(compliant, bk, 'jerk_peak_raw'):+.0f} % raw jerk, "
              f"{c(compliant, bk, 'arp_rms_long'):+.0f} % a_rp, "
              f"{c(compliant, bk, 'E_regen_kJ'):+.0f} % E_regen).")
    return [s1, s2, s3]


#: The paper's claim as the energy-budget issue states it, worst corner, [%]: raw jerk and
#: long-window a_rp against the conventional step, E_regen over the stop against the
#: conventional fixed-split stop (a floor).
STOP_BUDGET_GOAL = {"jerk_raw_pct": -55.0, "arp_long_pct": -36.0, "stop_change_pct": -5.0}


def stop_budget_verdict(front: dict, source: str) -> str:
    """One sentence from a robust Pareto report (``pareto_robust_*.json``): its least-jerk
    member, re-run at the final tolerance (``jerk_end``), against the paper's claim under the
    energy budget over the whole stop (raw jerk <= -55 %, long-window a_rp <= -36 %, E_regen
    over the stop >= -5 % against the conventional fixed-split step, worst corner)."""
    j = front["jerk_end"]
    w = j["worst"]
    jerk, arp, e = w["jerk_raw_pct"], w["arp_long_pct"], j["stop_change_pct"]
    g = STOP_BUDGET_GOAL
    meets = jerk <= g["jerk_raw_pct"] and arp <= g["arp_long_pct"] and e >= g["stop_change_pct"]
    vals = ", ".join(f"{k} {v:.4g}" for k, v in sorted(j["variables"].items()))
    return (f"Over the whole stop, with the shaping-aware blending (blending = "
            f"{front['blending']}) and the brake actuator {'on' if front['brake_actuator'] else 'off'}, "
            f"the {front['shaper']} shaper ({vals}) gives {jerk:+.1f} % raw jerk and {arp:+.1f} % "
            f"long-window a_rp in the worst backlash/mesh-stiffness corner for {e:+.1f} % E_regen "
            f"over the stop ({source}, re-run at rtol {j['corners'][0]['rtol']:.0e}): it "
            f"{'meets' if meets else 'does not meet'} the paper's claim ({g['jerk_raw_pct']:+.0f} % jerk, "
            f"{g['arp_long_pct']:+.0f} % a_rp) under a {-g['stop_change_pct']:.0f} % energy budget.")
