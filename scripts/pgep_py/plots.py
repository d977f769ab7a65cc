"""Figures of the demo (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.ndimage import maximum_filter1d  # noqa: E402

from .metrics import jerk_lowpass, sample_interval  # noqa: E402

SCENARIO = "Ec-BD, 80 km/h, MD 50 N·m → RB at t0 = 0.2 s, N = 4"
COLORS = {"conventional": "tab:red", "tsrbm": "tab:blue", "ga": "tab:green"}
LABELS = {"conventional": "Conventional-RBM (FMU)", "tsrbm": "TS-RBM cubic Δt = 0.09 s (FMU)",
          "ga": "GA-optimised TS-RBM cubic (FMU)"}
REF_STYLE = dict(color="k", lw=0.8, ls="--", alpha=0.7)
REF_LS = {"conventional": "--", "TS-RBM": ":"}


def _ref_kw(k):
    return {**REF_STYLE, "ls": REF_LS.get(k, "--")}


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
        ax.plot(r["time"], r["T_m"], color=COLORS[k], label=LABELS[k])
    for k, ref in refs.items():
        ax.plot(ref["time"], ref["T_m"], label=f"reference implementation, 1e-4 s CSV ({k})", **_ref_kw(k))
    ax.axhline(0, color="0.6", lw=0.6)
    ax.set(xlim=xlim, xlabel="time t [s]", ylabel="motor torque T_m [N·m]",
           title=f"Motor torque in the MD→RB transition (cf. [W21] Fig. 21)\n{SCENARIO}")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out / "fig21_motor_torque.png")


def vehicle_speed(runs: dict, refs: dict, out: Path, xlim=(0.1, 0.6)):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for k, r in runs.items():
        ax1.plot(r["time"], 3.6 * r["v"], color=COLORS[k], label=LABELS[k])
        ax2.plot(r["time"], 3.6 * (r["v"] - r["v_ref"]), color=COLORS[k], label=LABELS[k])
    first = True
    for k, r in runs.items():
        ax1.plot(r["time"], 3.6 * r["v_ref"], color="0.4", lw=0.8, ls=":",
                 label="rigid-driveline reference v_ref" if first else None)
        first = False
    for k, ref in refs.items():
        ax2.plot(ref["time"], 3.6 * (ref["v"] - ref["v_ref"]), label=f"reference implementation, 1e-4 s CSV ({k})", **_ref_kw(k))
    ax1.set(ylabel="vehicle speed v [km/h]",
            title=f"Vehicle speed (cf. [W21] Fig. 24)\n{SCENARIO}")
    ax2.set(xlim=xlim, xlabel="time t [s]", ylabel="speed fluctuation 3.6 (v − v_ref) [km/h]")
    for ax in (ax1, ax2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, out / "fig24_vehicle_speed.png")


def jerk(runs: dict, refs: dict, out: Path, xlim=(0.15, 0.55)):
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for k, r in runs.items():
        ax1.plot(r["time"], r["jerk"], color=COLORS[k], lw=0.6, label=LABELS[k])
        ax2.plot(r["time"], jerk_lowpass(r["time"], r["a"], 10.0), color=COLORS[k], label=LABELS[k])
    for k, ref in refs.items():
        ax2.plot(ref["time"], ref["jerk_lp10"], label=f"reference implementation, 1e-4 s CSV ({k})", **_ref_kw(k))
    ax1.set_yscale("symlog", linthresh=10.0)
    ax1.set(ylabel="raw jerk [m/s³] (symlog)",
            title=f"Vehicle jerk (cf. [W21] Fig. 25)\n{SCENARIO}")
    ax2.set(xlim=xlim, xlabel="time t [s]", ylabel="jerk, 10 Hz low-pass [m/s³]")
    for ax in (ax1, ax2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, out / "fig25_jerk.png")


def arp_envelope(runs: dict, out: Path, xlim=(0.15, 0.55)):
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, r in runs.items():
        ax.plot(r["time"], r["a_rp"], color=COLORS[k], lw=0.3, alpha=0.35)
        ax.plot(r["time"], envelope(r["time"], r["a_rp"]), color=COLORS[k], lw=1.2,
                label=f"{LABELS[k]}: 1 ms envelope of |a_rp|")
    ax.axvspan(0.20, 0.22, color="0.85", zorder=0, label="paper RMS window 0.20–0.22 s")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set(xlim=xlim, xlabel="time t [s]", ylabel="ring–planet mesh acceleration a_rp [m/s²] (symlog)",
           title=f"PGEP torsional oscillation a_rp (planet mean; cf. [W21] Fig. 26)\n{SCENARIO}")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out / "fig26_arp_envelope.png")


def distributions(runs: dict, out: Path, xlim=(0.1, 0.6)):
    names = {1: "Hd-BD (electric share 0.2)", 2: "Eq-BD (0.5)", 3: "Ec-BD (1.0)"}
    colors = {1: "tab:green", 2: "tab:orange", 3: "tab:purple"}
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    for d, r in runs.items():
        t = r["time"]
        kw = dict(color=colors[d], label=names[d])
        axes[0, 0].plot(t, r["T_m"], **kw)
        axes[0, 1].plot(t, r["T_hyd"], **kw)
        axes[1, 0].plot(t, 3.6 * (r["v"] - r["v_ref"]), **kw)
        axes[1, 1].plot(t, jerk_lowpass(t, r["a"], 10.0), **kw)
    axes[0, 0].set(ylabel="motor torque T_m [N·m]", title="motor torque (cf. Figs. 15–17)")
    axes[0, 1].set(ylabel="hydraulic torque T_hyd [N·m]", title="hydraulic braking torque at the wheels")
    axes[1, 0].set(xlabel="time t [s]", ylabel="3.6 (v − v_ref) [km/h]", title="speed fluctuation (cf. Fig. 13)")
    axes[1, 1].set(xlabel="time t [s]", ylabel="jerk, 10 Hz low-pass [m/s³]", title="vehicle jerk (cf. Fig. 14)")
    for ax in axes.flat:
        ax.set_xlim(*xlim)
        ax.set_xlabel("time t [s]")
        ax.tick_params(labelbottom=True)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle("Braking distributions, Conventional-RBM, 80 km/h, MD 50 N·m → RB at t0 = 0.2 s, N = 4")
    return _save(fig, out / "fig13-17_distributions.png")


def backlash_sweep(rows: list[dict], out: Path):
    """rows: {'factor', 'backlash_um', 'shaper', metrics...}"""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    panels = [("jerk_peak_raw", "peak raw jerk [m/s³]"), ("jerk_peak_filt", "peak jerk, 10 Hz LP [m/s³]"),
              ("arp_rms_paper", "RMS a_rp 0.20–0.22 s [m/s²]"), ("arp_rms_long", "RMS a_rp 0.20–0.50 s [m/s²]")]
    for ax, (key, label) in zip(axes.flat, panels):
        for shaper, name in ((0, "conventional"), (1, "tsrbm")):
            sel = sorted((r for r in rows if r["shaper"] == shaper), key=lambda r: r["backlash_um"])
            ax.plot([r["backlash_um"] for r in sel], [r[key] for r in sel], "o-",
                    color=COLORS[name], label=LABELS[name])
        ax.set(ylabel=label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("half backlash Δb, sun and ring meshes [µm]")
    fig.suptitle("Backlash sweep (cf. [W21] Figs. 18–20): Ec-BD, 80 km/h, t0 = 0.2 s, N = 4, "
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
            title="Backlash sweep, Conventional-RBM (cf. [W21] Figs. 18–20)\n" + SCENARIO)
    ax2.set(xlim=xlim, xlabel="time t [s]", ylabel="sun–planet 1 deflection δ_s1 [µm]")
    for ax in (ax1, ax2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, out / "fig18-20_backlash_time_histories.png")
