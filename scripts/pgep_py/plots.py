"""Figures of the demo (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.ndimage import maximum_filter1d  # noqa: E402

from .metrics import change_pct, jerk_lowpass, sample_interval  # noqa: E402
from .report import PAPER  # noqa: E402

SCENARIO = "Ec-BD, 80 km/h, MD 50 N·m → RB at t0 = 0.2 s, N = 4"
COLORS = {"conventional": "tab:red", "tsrbm": "tab:blue", "ga": "tab:green"}
LABELS = {"conventional": "Conventional-RBM (FMU)", "tsrbm": "TS-RBM cubic Δt = 0.09 s (FMU)",
          "ga": "GA-optimised TS-RBM cubic (FMU)"}
#: line styles that tell apart curves that lie on top of each other (e.g. before t0)
LS = {"conventional": "-", "tsrbm": "--", "ga": "-."}
#: ours drawn wide and light, the independent reference implementation (tests/data) thin,
#: black and on top, so that a reference curve that coincides with ours stays visible
OURS_KW = dict(lw=2.6, alpha=0.55)
REF_STYLE = dict(color="k", lw=0.9, zorder=5)
REF_LS = {"conventional": (0, (4, 2)), "TS-RBM": (0, (1, 1.5)), "tsrbm": (0, (1, 1.5))}
REF_NOTE = "reference implementation (tests/data, 1e-4 s; thin black on top: coincides with ours)"
#: [W21]'s values, drawn in the paper's style (black crosses / dotted lines), always labelled
PAPER_KW = dict(color="k", marker="x", ms=8, mew=2, ls="none", zorder=6)


def _ref_kw(k):
    return {**REF_STYLE, "ls": REF_LS.get(k, "--")}


def _ours(k):
    return dict(color=COLORS.get(k, "tab:gray"), ls=LS.get(k, "-"), **OURS_KW)


def _save(fig, path: Path):
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def envelope(t, x, width_s=1e-3):
    """Running max of |x| over width_s (for the a_rp envelope of Fig. 26)."""
    n = max(1, int(round(width_s / sample_interval(t))))
    return maximum_filter1d(np.abs(np.asarray(x, float)), size=n, mode="nearest")


def motor_torque(runs: dict, refs: dict, out: Path, xlim=(0.1, 0.6)):
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, r in runs.items():
        ax.plot(r["time"], r["T_m"], label=LABELS[k], **_ours(k))
    for k, ref in refs.items():
        ax.plot(ref["time"], ref["T_m"], label=f"{REF_NOTE}: {k}", **_ref_kw(k))
    ax.axhline(0, color="0.6", lw=0.6)
    ax.annotate("every shaper: T_m = +50 N·m (motor drive)\nuntil t0 = 0.2 s: the curves coincide",
                xy=(0.15, 50), xytext=(0.105, 20), fontsize=8, arrowprops=dict(arrowstyle="->", lw=0.6))
    ax.set(xlim=xlim, xlabel="time t [s]", ylabel="motor torque T_m [N·m]",
           title=f"Motor torque in the MD→RB transition, paper set (as [W21] Fig. 21; the paper "
                 f"gives no numbers for it)\n{SCENARIO}")
    ax.legend(loc="upper right", fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, out / "fig21_motor_torque.png")


def vehicle_speed(runs: dict, refs: dict, out: Path, xlim=(0.1, 0.6)):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for k, r in runs.items():
        ax1.plot(r["time"], 3.6 * r["v"], label=LABELS[k] + ": v", **_ours(k))
        ax2.plot(r["time"], 3.6 * (r["v"] - r["v_ref"]), label=LABELS[k], **_ours(k))
    k0, r0 = next(iter(runs.items()))
    ax1.plot(r0["time"], 3.6 * r0["v_ref"], color="k", lw=0.8, ls=":", zorder=5,
             label="rigid-driveline reference v_ref (every shaper's v and v_ref coincide at this "
                   "scale: their difference is the panel below)")
    for k, ref in refs.items():
        ax2.plot(ref["time"], 3.6 * (ref["v"] - ref["v_ref"]), label=f"{REF_NOTE}: {k}", **_ref_kw(k))
    pc, pt, _ = PAPER["speed_fluct"]
    ours = {k: float(np.ptp(3.6 * (r["v"] - r["v_ref"])[(r["time"] >= 0.2) & (r["time"] <= 0.5)]))
            for k, r in runs.items()}
    ax2.text(0.99, 0.03, f"[W21] (text beside Fig. 24): speed fluctuation p-p {pc:g} km/h "
             f"(Conventional), {pt:g} km/h (TS-RBM)\nours (0.20-0.50 s): "
             + ", ".join(f"{LABELS[k].split(' (')[0]} {v:.2g} km/h" for k, v in ours.items()),
             transform=ax2.transAxes, ha="right", va="bottom", fontsize=7,
             bbox=dict(boxstyle="round", fc="w", ec="0.6"))
    ax1.set(ylabel="vehicle speed v [km/h]",
            title=f"Vehicle speed, paper set (as [W21] Fig. 24)\n{SCENARIO}")
    ax2.set(xlim=xlim, xlabel="time t [s]", ylabel="speed fluctuation 3.6 (v − v_ref) [km/h]",
            title="speed fluctuation v − v_ref (the paper's 'fluctuation amplitude' is its peak-to-peak)")
    for ax in (ax1, ax2):
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    return _save(fig, out / "fig24_vehicle_speed.png")


def jerk(runs: dict, refs: dict, out: Path, xlim=(0.15, 0.55)):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for k, r in runs.items():
        ax1.plot(r["time"], r["jerk"], color=COLORS[k], lw=0.6, label=LABELS[k])
        ax2.plot(r["time"], jerk_lowpass(r["time"], r["a"], 10.0), label=LABELS[k], **_ours(k))
    for k, ref in refs.items():
        ax2.plot(ref["time"], ref["jerk_lp10"], label=f"{REF_NOTE}: {k}", **_ref_kw(k))
    pc, pt, _ = PAPER["jerk"]
    for y, who, c in ((pc, "Conventional", COLORS["conventional"]), (pt, "TS-RBM", COLORS["tsrbm"])):
        ax2.axhline(-y, color=c, lw=1.0, ls=(0, (1, 3)),
                    label=f"[W21] Table 3 peak vehicle jerk, {who}: {y:g} m/s³ (drawn at −{y:g})")
    ax1.set_yscale("symlog", linthresh=10.0)
    ax1.set(ylabel="raw jerk [m/s³] (symlog)",
            title=f"Vehicle jerk, paper set (as [W21] Fig. 25)\n{SCENARIO}\n"
                  "raw jerk: every backlash impact is an impulse of ~10 µs")
    ax2.set(xlim=xlim, xlabel="time t [s]", ylabel="jerk, 10 Hz low-pass [m/s³]",
            title="jerk, 10 Hz low-pass (the comfort jerk) beside the paper's peak values")
    for ax in (ax1, ax2):
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return _save(fig, out / "fig25_jerk.png")


def arp_envelope(runs: dict, out: Path, xlim=(0.15, 0.55), window=(0.20, 0.22)):
    fig, ax = plt.subplots(figsize=(8, 4.8))
    first = True
    for k, r in runs.items():
        ax.plot(r["time"], r["a_rp"], color=COLORS[k], lw=0.3, alpha=0.35,
                label="signed a_rp samples of each run (faint; they form the band around 0)" if first else None)
        first = False
    for k, r in runs.items():
        ax.plot(r["time"], envelope(r["time"], r["a_rp"]), color=COLORS[k], ls=LS.get(k, "-"), lw=1.2,
                label=f"{LABELS[k]}: 1 ms envelope of |a_rp|")
    ax.axvspan(*window, color="0.85", zorder=0, label=f"paper RMS window {window[0]:.2f}–{window[1]:.2f} s")
    pc, pt, _ = PAPER["arp_rms"]
    for y, who, c in ((pc, "Conventional", COLORS["conventional"]), (pt, "TS-RBM", COLORS["tsrbm"])):
        ax.plot(window, (y, y), color=c, lw=3, ls=(0, (1, 1)), zorder=6,
                label=f"[W21] Table 3 RMS a_rp in the window, {who}: {y:g} m/s²")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set(xlim=xlim, xlabel="time t [s]", ylabel="ring–planet mesh acceleration a_rp [m/s²] (symlog)",
           title=f"PGEP torsional oscillation a_rp, planet mean, paper set (as [W21] Fig. 26)\n{SCENARIO}")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    return _save(fig, out / "fig26_arp_envelope.png")


def distributions(runs: dict, out: Path, xlim=(0.1, 0.6)):
    names = {1: "Hd-BD (electric share 0.2)", 2: "Eq-BD (0.5)", 3: "Ec-BD (1.0)"}
    colors = {1: "tab:green", 2: "tab:orange", 3: "tab:purple"}
    styles = {1: "-", 2: "--", 3: ":"}
    widths = {1: 3.0, 2: 2.0, 3: 1.2}
    fig, axes = plt.subplot_mosaic("AB;CD;EE", figsize=(11, 10.5), sharex=True)
    for d, r in runs.items():
        t = r["time"]
        kw = dict(color=colors[d], ls=styles[d], lw=widths[d], label=names[d])
        axes["A"].plot(t, r["T_m"], **kw)
        axes["B"].plot(t, r["T_hyd"], **kw)
        axes["C"].plot(t, 3.6 * (r["v"] - r["v_ref"]), **kw)
        axes["D"].plot(t, jerk_lowpass(t, r["a"], 10.0), **kw)
        axes["E"].plot(t, envelope(t, r["a_rp"]), **kw)
    axes["A"].set(ylabel="motor torque T_m [N·m]",
                  title="motor torque per distribution (all +50 N·m before t0, coinciding)")
    axes["B"].set(ylabel="hydraulic torque T_hyd [N·m]", title="hydraulic braking torque at the wheels")
    axes["C"].set(ylabel="3.6 (v − v_ref) [km/h]",
                  title="speed fluctuation v − v_ref (cf. [W21] Fig. 13, which plots v itself)")
    axes["D"].set(ylabel="jerk, 10 Hz low-pass [m/s³]", title="vehicle jerk, 10 Hz low-pass (cf. [W21] Fig. 14)")
    axes["E"].set_yscale("symlog", linthresh=1.0)
    axes["E"].set(ylabel="1 ms envelope of |a_rp| [m/s²] (symlog)",
                  title="torsional oscillation a_rp, planet mean, per distribution "
                        "(cf. [W21] Figs. 15–17: one figure per distribution)")
    for key, ax in axes.items():
        ax.set_xlim(*xlim)
        ax.set_xlabel("time t [s]")
        ax.tick_params(labelbottom=True)
        if key == "D" and len(runs) > 1:
            # the same total braking torque: the vehicle sees the same deceleration
            ax.legend(fontsize=8, loc="lower right", title="the curves coincide (same total braking)",
                      title_fontsize=8)
        else:
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("Braking distributions, Conventional-RBM, paper set, 80 km/h, MD 50 N·m → RB at t0 = 0.2 s, N = 4")
    return _save(fig, out / "fig13-17_distributions.png")


def backlash_sweep(rows: list[dict], out: Path):
    """rows: {'factor', 'backlash_um', 'shaper', metrics...}"""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    panels = [("jerk_peak_raw", "peak raw jerk [m/s³]"), ("jerk_peak_filt", "peak jerk, 10 Hz LP [m/s³]"),
              ("arp_rms_paper", "RMS a_rp 0.20–0.22 s [m/s²]"), ("arp_rms_long", "RMS a_rp 0.20–0.50 s [m/s²]")]
    for ax, (key, label) in zip(axes.flat, panels):
        for shaper, name, mk in ((0, "conventional", "o-"), (1, "tsrbm", "s--")):
            sel = sorted((r for r in rows if r["shaper"] == shaper), key=lambda r: r["backlash_um"])
            ax.plot([r["backlash_um"] for r in sel], [r[key] for r in sel], mk,
                    color=COLORS[name], label=LABELS[name])
        ax.set(ylabel=label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("half backlash Δb, sun and ring meshes [µm]")
    fig.suptitle("Backlash sweep, paper set: metrics per half backlash (cf. [W21] Figs. 18–20, time histories there): Ec-BD, 80 km/h, t0 = 0.2 s, N = 4, "
                 "backlash_sun = backlash_ring")
    return _save(fig, out / "fig18-20_backlash_sweep.png")


def backlash_time_histories(runs: dict, out: Path, xlim=(0.18, 0.40)):
    """runs: {backlash_um: result} for Conventional-RBM."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    cmap = plt.get_cmap("viridis")
    keys = sorted(runs)
    for i, b in enumerate(keys):
        r = runs[b]
        c = cmap(i / max(1, len(keys) - 1))
        ax1.plot(r["time"], envelope(r["time"], r["a_rp"]), color=c, label=f"Δb = {b:.1f} µm")
        ax2.plot(r["time"], r["delta_s1"] * 1e6, color=c, label=f"Δb = {b:.1f} µm")
    ax1.set_yscale("symlog", linthresh=1.0)
    ax1.set(ylabel="1 ms envelope of |a_rp| [m/s²] (symlog)",
            title="Backlash sweep, Conventional-RBM, paper set (cf. [W21] Fig. 20: a_rp envelope per backlash)\n" + SCENARIO)
    ax2.set(xlim=xlim, xlabel="time t [s]", ylabel="sun–planet 1 deflection δ_s1 [µm]")
    for ax in (ax1, ax2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, out / "fig18-20_backlash_time_histories.png")


def compliant_shapers(runs: dict, refs: dict, names: dict, windows: dict, out: Path, xlim=(0.15, 0.7)):
    """The compliant set (spec §15): motor torque, 10 Hz jerk and the a_rp envelope of every
    shaper, the reference implementation's Conventional and TS-RBM on top (dashed, black)."""
    colors = {"conventional": "tab:red", "tsrbm": "tab:blue", "ga_tsrbm": "tab:green",
              "ga_input_shaped": "tab:purple", "ga_two_stage_fill": "tab:orange"}
    styles = {"conventional": "-", "tsrbm": "--", "ga_tsrbm": "-.", "ga_input_shaped": "-",
              "ga_two_stage_fill": ":"}
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(13, 10.5), sharex=True)
    for k, r in runs.items():
        kw = dict(color=colors.get(k, "tab:gray"), ls=styles.get(k, "-"), lw=2.0, alpha=0.75,
                  label=names[k])
        t = r["time"]
        a1.plot(t, r["T_m"], **kw)
        a2.plot(t, jerk_lowpass(t, r["a"], 10.0), **kw)
        a3.plot(t, envelope(t, r["a_rp"]), **{**kw, "lw": 1.2})
    for k, ref in refs.items():
        kw = dict(color="k", lw=0.8, ls=REF_LS.get(k, "--"), zorder=5,
                  label=f"reference implementation (tests/data, 1e-4 s),\nthin black on top of ours "
                        f"(they coincide): {names.get(k, k)}")
        a1.plot(ref["time"], ref["T_m"], **kw)
        a2.plot(ref["time"], ref["jerk_lp10"], **kw)
    a1.annotate("every shaper: +50 N·m until t0 = 0.2 s\n(the curves coincide)", xy=(0.19, 50),
                xytext=(0.155, 10), fontsize=8, arrowprops=dict(arrowstyle="->", lw=0.6))
    wa, wl = windows["arp"], windows["arp_long"]
    a3.axvspan(*wa, color="0.85", zorder=0, label=f"paper RMS window {wa[0]:.2f}–{wa[1]:.2f} s")
    a3.axvspan(wa[1], wl[1], color="0.95", zorder=0,
               label=f"rest of the long RMS window {wl[0]:.2f}–{wl[1]:.2f} s")
    a3.set_yscale("symlog", linthresh=1.0)
    a1.set(ylabel="motor torque T_m [N·m]",
           title="Compliant set (spec §15: half-shafts and tyre), Ec-BD, 80 km/h, t0 = 0.2 s: "
                 "the shapers' motor torque")
    a2.set(ylabel="jerk, 10 Hz low-pass [m/s³]", title="vehicle jerk, 10 Hz low-pass (7 Hz shuffle mode)")
    a3.set(xlim=xlim, xlabel="time t [s]", ylabel="1 ms envelope of |a_rp| [m/s²] (symlog)",
           title="torsional oscillation a_rp, planet mean: 1 ms envelope")
    # legends beside the panels, off the curves
    a1.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="all panels",
              title_fontsize=7)
    a3.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    for ax in (a1, a2, a3):
        ax.grid(alpha=0.3)
    return _save(fig, out / "fig_compliant_shapers.png")


def summary_vs_paper(paper: dict, compliant: dict, names: dict, out: Path):
    """Ours beside [W21]: left, each metric's change vs Conventional [%] for the paper's
    TS-RBM (Table 3 / Fig. 24 text), ours on the paper set and ours on the compliant set;
    right, the absolute values where the paper gives them (log scale)."""
    metrics = [("jerk_peak_raw", "peak jerk, raw", "jerk"),
               ("jerk_peak_filt", "peak jerk, 10 Hz", "jerk"),
               ("arp_rms_paper", "RMS a_rp 0.20–0.22 s", "arp_rms"),
               ("arp_rms_long", "RMS a_rp long window", None),
               ("speed_fluct_kmh", "speed fluctuation", "speed_fluct")]
    series = [("[W21] TS-RBM (paper's numbers)", None, None)]
    for k in paper:
        if k != "conventional":
            series.append((f"paper set: {names.get(k, k)}", paper, k))
    for k in compliant:
        if k != "conventional":
            series.append((f"compliant set: {names.get(k, k)}", compliant, k))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(14, 5.8), gridspec_kw={"width_ratios": [2.2, 1]})
    x = np.arange(len(metrics))
    w = 0.8 / len(series)
    cmap = plt.get_cmap("tab10")
    for i, (label, mets, k) in enumerate(series):
        if mets is None:
            ys = [PAPER[p][2] if p else np.nan for _m, _l, p in metrics]
            kw = dict(color="k", hatch="//", edgecolor="w")
        else:
            ys = [change_pct(mets["conventional"][m], mets[k][m]) for m, _l, _p in metrics]
            kw = dict(color=cmap(i % 10), alpha=0.85 if mets is compliant else 0.5)
        ax1.bar(x - 0.4 + (i + 0.5) * w, np.clip(ys, -100, 100), w, label=label, **kw)
    ax1.axhline(0, color="k", lw=0.6)
    ax1.set_xticks(x, [f"{lab}\n(paper: {PAPER[p][2]:+.0f} %)" if p else f"{lab}\n(paper: none)"
                       for _m, lab, p in metrics], fontsize=8)
    ax1.set(ylabel="change vs Conventional [%] (negative = better; clipped at ±100)",
            title="Change vs Conventional: the paper's TS-RBM (black, hatched) beside ours")
    ax1.legend(fontsize=7, ncol=2)
    ax1.grid(alpha=0.3, axis="y")
    # absolute values where the paper has them
    abs_m = [("jerk_peak_filt", "peak jerk 10 Hz\n[m/s³]", "jerk"),
             ("arp_rms_paper", "RMS a_rp 0.20–0.22 s\n[m/s²]", "arp_rms"),
             ("speed_fluct_kmh", "speed fluct.\n[km/h]", "speed_fluct")]
    xa = np.arange(len(abs_m))
    for j, (who, off, mk) in enumerate((("conventional", -0.15, "o"), ("tsrbm", 0.15, "s"))):
        c = COLORS[who]
        ax2.plot(xa + off, [PAPER[p][j] for _m, _l, p in abs_m], **{**PAPER_KW, "color": c},
                 label=f"[W21]: {'Conventional' if j == 0 else 'TS-RBM'}")
        ax2.plot(xa + off, [paper[who][m] for m, _l, _p in abs_m], mk, color=c, mfc="none", ms=9,
                 label=f"ours, paper set: {'Conventional' if j == 0 else 'TS-RBM cubic'}")
        ax2.plot(xa + off, [compliant[who][m] for m, _l, _p in abs_m], mk, color=c, ms=6, alpha=0.7,
                 label=f"ours, compliant set: {'Conventional' if j == 0 else 'TS-RBM cubic'}")
    ax2.set_yscale("log")
    ax2.set_xticks(xa, [lab for _m, lab, _p in abs_m], fontsize=8)
    ax2.set(title="Values where the paper gives them\n([W21] Table 3 and the text beside Fig. 24)")
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3, which="both", axis="y")
    fig.suptitle("Does TS-RBM work? Ours (through the FMU) beside [W21]'s numbers "
                 "(src/data/paper-table3.toml)")
    return _save(fig, out / "fig_summary_ours_vs_paper.png")
