"""Co-simulation example (fmpy as master): dist/PGEP.fmu driven by an outside driver model.

The driver (written here in Python) presses the brake pedal: a ramp from 0 at ``t0`` to
``pedal_final`` over ``ramp`` seconds, the same manoeuvre as the FMU's internal scenario. The
master sets ``use_brake_pedal_input = true``, and at every communication point sends the pedal
position (``fmi2SetReal``) and, with ``--derivatives`` (default), its rate
(``fmi2SetRealInputDerivatives``, order 1: the FMU sees the pedal linear over the step).

Optionally (``--controller``) an outside motor controller sends ``T_m_cmd`` with
``shaper = 5`` (external): T_md before t0, then the FMU's own regenerative command ``T_reg`` of
the last communication point (a one-step-delayed feedback loop: the conventional RBM).

    .venv/bin/python -m pgep_py.cosim.driver --steps 1e-3            # coupled run vs the internal run
    .venv/bin/python -m pgep_py.cosim.driver --steps 1e-4,1e-3,1e-2  # error growth with the step
    .venv/bin/python -m pgep_py.cosim.driver --md scripts/results/cosim-driver.md  # README's table
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from .. import metrics as pm
from .. import params as pparams

OUTPUTS = ["v", "a", "jerk", "T_m", "T_hyd", "T_reg", "z"]


class Driver:
    """Outside driver: brake-pedal ramp 0 -> pedal_final over [t0, t0 + ramp] (value, rate).
    Defaults: the reference set's transition_time_s, pedal_ramp_s, pedal_final (§7)."""

    def __init__(self, t0=None, ramp=None, pedal_final=None):
        p = pparams.load(False)
        self.t0 = p["transition_time_s"] if t0 is None else t0
        self.ramp = p["pedal_ramp_s"] if ramp is None else ramp
        self.final = p["pedal_final"] if pedal_final is None else pedal_final

    def pedal(self, t: float) -> tuple[float, float]:
        eps = 1e-12
        if t + eps < self.t0:
            return 0.0, 0.0
        if t + eps < self.t0 + self.ramp:
            return self.final * (t - self.t0) / self.ramp, self.final / self.ramp
        return self.final, 0.0


def cosimulate(fmu_path, step: float, stop_time: float = 0.6, derivatives: bool = True,
               controller: bool = False, outside: bool = True, t_md: float | None = None) -> dict:
    """Runs the FMU with fixed communication steps; returns {name: array} incl. ``time``.
    ``outside=False`` runs the FMU's internal scenario with the same steps (the reference).
    ``t_md``: the outside controller's MD torque (default the set's md_motor_torque_Nm)."""
    t_md = pparams.load(False)["md_motor_torque_Nm"] if t_md is None else t_md
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="pgep")
    driver = Driver()
    rows = []
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
        fmu.enterInitializationMode()
        if outside:
            fmu.setBoolean([vr["use_brake_pedal_input"]], [True])
            if controller:
                fmu.setInteger([vr["shaper"]], [5])
        fmu.exitInitializationMode()
        out_vrs = [vr[n] for n in OUTPUTS]
        n = int(round(stop_time / step))
        t_reg = 0.0
        rows.append([0.0] + fmu.getReal(out_vrs))
        for k in range(n):
            t = k * step
            if outside:
                u, du = driver.pedal(t)
                fmu.setReal([vr["brake_pedal"]], [u])
                if derivatives:
                    fmu.setRealInputDerivatives([vr["brake_pedal"]], [1], [du])
                if controller:
                    fmu.setReal([vr["T_m_cmd"]], [t_md if t + 1e-12 < driver.t0 else t_reg])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            vals = fmu.getReal(out_vrs)
            t_reg = vals[OUTPUTS.index("T_reg")]
            rows.append([(k + 1) * step] + vals)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)
    a = np.array(rows)
    return {name: a[:, i] for i, name in enumerate(["time"] + OUTPUTS)}


def errors(coupled: dict, ref: dict, window=(0.2, 0.5), columns=("v", "a")) -> dict:
    """Relative errors of the coupled run against the reference (a finer-step run that has
    every coupled communication point), both sampled at the coupled communication points (so
    the comparison shows the coupling error, not the output sampling): max |dv| / max |v|,
    max |da| / max |a|, and the 10 Hz low-pass jerk peak in `window` (NaN when the step cannot
    resolve 10 Hz). ``columns``: the names of v and a in both records."""
    t = coupled["time"]
    idx = np.searchsorted(ref["time"], t - 1e-9)
    if not np.allclose(ref["time"][idx], t, atol=1e-9):
        raise ValueError("the reference grid must contain the coupled communication points")
    cv, ca = (coupled[c] for c in columns)
    rv, ra = (ref[c][idx] for c in columns)
    e = {"v": float(np.max(np.abs(cv - rv)) / np.max(np.abs(rv))),
         "a": float(np.max(np.abs(ca - ra)) / np.max(np.abs(ra))),
         "jerk10": float("nan")}
    if t[1] - t[0] < 1.0 / (2 * 10.0) and np.sum((t >= window[0]) & (t <= window[1])) > 8:
        jr = pm.peak_abs(t, pm.jerk_lowpass(t, ra, 10.0), window)
        jc = pm.peak_abs(t, pm.jerk_lowpass(t, ca, 10.0), window)
        e["jerk10"] = float(abs(jc - jr) / jr)
    return e


def error_table(run, reference: dict, steps, flags=(True, False), errors_fn=None,
                title: str = "") -> dict:
    """{(flag, step): errors} of ``run(step, flag)`` (a coupled record) against ``reference``
    for every flag and step, printed as a table under ``title``. ``errors_fn``: the comparison
    (default :func:`errors`)."""
    errors_fn = errors_fn or errors
    rows = {(f, h): errors_fn(run(h, f), reference) for f in flags for h in steps}
    print(f"\n{title} (relative errors): flag, step, v, a, jerk10")
    for (f, h), e in rows.items():
        print(f"  {str(f):5} {h:7.0e}  {e['v']:.2e}  {e['a']:.2e}  {e['jerk10']:.2e}")
    return rows


def fmt_err(x: float) -> str:
    """A relative error at two significant digits (``4.3e-9``); "–" when not resolved (NaN)."""
    if not np.isfinite(x):
        return "–"
    m, e = f"{x:.1e}".split("e")
    return f"{m}e{int(e)}"


def fmt_step(h: float) -> str:
    """A communication step as README writes it: 1e-4, 2.5e-3."""
    m, e = f"{h:e}".split("e")
    return f"{m.rstrip('0').rstrip('.')}e{int(e)}"


def md_cells(e: dict) -> str:
    """``v / a / jerk10`` of one errors() dict."""
    return " / ".join(fmt_err(e[k]) for k in ("v", "a", "jerk10"))


def md_row(text: str, h: float) -> list[str]:
    """The cells after the step of the first table row of ``text`` at the step ``h`` (a file of
    :func:`results_md`); ValueError when there is none."""
    for ln in text.splitlines():
        if ln.startswith(f"| {fmt_step(h)} |"):
            return [c.strip() for c in ln.strip("|").split("|")][1:]
    raise ValueError(f"no table row for the step {h:g}")


#: README's driver table: (column, pedal input derivatives, outside controller); the
#: controller's T_m_cmd is sent without a rate (held over the step)
MD_COLUMNS = (("pedal + derivatives", True, False), ("pedal, zero-order hold", False, False),
              ("pedal + derivatives, outside controller (T_m_cmd held)", True, True))


def results_md(fmu_path, steps, stop_time: float, command: str) -> str:
    """The markdown table of README (scripts/results/cosim-driver.md): the coupled run's errors
    against the internal run for every step and every MD_COLUMNS variant, headed by ``command``."""
    ref = cosimulate(fmu_path, 1e-4, stop_time, outside=False)
    out = ["# Outside driver and motor controller through the FMU (fmpy master)", "",
           f"Command: `{command}` (paper set, standard scenario to {stop_time:g} s, communication "
           f"steps {', '.join(fmt_step(h) for h in steps)} s). Relative errors against the FMU's "
           "internal run at 1e-4 s, both sampled at the coupled communication points: max |Δv| / "
           "max |v|, max |Δa| / max |a| and the 10 Hz low-pass jerk peak in 0.2–0.5 s (– where the "
           "step cannot resolve 10 Hz).", "",
           "| step [s] | " + " | ".join(f"{c}: v / a / jerk10" for c, _, _ in MD_COLUMNS) + " |",
           "|---|" + "---|" * len(MD_COLUMNS)]
    for h in steps:
        cells = [md_cells(errors(cosimulate(fmu_path, h, stop_time, der, ctl), ref))
                 for _, der, ctl in MD_COLUMNS]
        out.append(f"| {fmt_step(h)} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    from ..paths import DIST_FMU

    ap = argparse.ArgumentParser(prog="python -m pgep_py.cosim.driver",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(DIST_FMU))
    ap.add_argument("--steps", default="1e-4,1e-3,1e-2", help="communication steps [s]")
    ap.add_argument("--stop-time", type=float, default=0.6)
    ap.add_argument("--no-derivatives", action="store_true", help="zero-order hold of the pedal")
    ap.add_argument("--controller", action="store_true", help="outside T_m_cmd (shaper = 5)")
    ap.add_argument("--md", metavar="PATH", help="write README's table of every variant (with "
                    "and without derivatives, with the controller) to PATH instead")
    a = ap.parse_args(argv)
    steps = [float(x) for x in a.steps.split(",")]
    if a.md:
        cmd = "python -m pgep_py.cosim.driver " + " ".join(argv if argv is not None else sys.argv[1:])
        text = results_md(a.fmu, steps, a.stop_time, cmd.strip())
        Path(a.md).write_text(text)
        print(text, end="")
        return 0
    ref = cosimulate(a.fmu, 1e-4, a.stop_time, outside=False)
    print(f"{'step [s]':>9} {'v err':>10} {'a err':>10} {'jerk10 err':>11}")
    for h in steps:
        c = cosimulate(a.fmu, h, a.stop_time, not a.no_derivatives, a.controller)
        e = errors(c, ref)
        print(f"{h:9.0e} {e['v']:10.2e} {e['a']:10.2e} {e['jerk10']:11.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
