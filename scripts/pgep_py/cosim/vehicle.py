"""Co-simulation example (fmpy as master): dist/PGEP.fmu coupled at the wheels to an outside
longitudinal vehicle model and an outside driver, both written here in Python.

Causality (speed in, torque out, the usual power coupling at a mechanical port):

    driver ──brake_pedal──▶ PGEP.fmu ──T_wheel_coupling, T_hyd_body──▶ Vehicle (body)
                               ▲                                         │
                               └───────────────v_body────────────────────┘

* Inside the FMU (``vehicle_coupling = true``): motor, gear set, output shaft, final drive and,
  with ``driveline_compliance``, the half-shafts, hub and the tyre's Maxwell element (§15). The
  FMU takes the body speed ``v_body`` and returns the torque it puts on the body through its
  last compliance, ``T_wheel_coupling`` = r_w F_x (tyre), and the hydraulic torque that acts on
  the body, ``T_hyd_body`` (rear axle; the front brake acts on the hub inside). On the rigid
  paper set the wheel and the body are one DOF: the coupling element is then the output shaft
  (k_w, c_w), ``T_wheel_coupling`` = i0 T_sh and ``T_hyd_body`` is all of T_hyd.
* Outside (``cosim.body.Body``, also packaged as an FMU by ``pgep_py.tools.build_vehicle_fmu``):
  the body inertia ``J_body_coupling`` (read from the FMU,
  angle-equivalent at the wheel: J_v − J_fd − J_h), the driving resistance of spec §6 and the
  hydraulic torque on the body: J_body dω_v/dt = T_wheel − T_res(v) − T_hyd_body, v = r_w ω_v.

Master algorithm (``--scheme``):

* ``gs`` (default), Gauss–Seidel, vehicle first: the vehicle integrates [t_k, t_k + h] with the
  FMU's torques of t_k extrapolated to first order with fmi2GetRealOutputDerivatives
  (``--no-output-derivatives``: held constant), then the FMU steps with the vehicle's speed
  as a line from v_k to v_{k+1} (fmi2SetReal + fmi2SetRealInputDerivatives, order 1).
* ``jacobi``: both step in parallel from the values of t_k (speed and acceleration to the FMU,
  torque and its rate to the vehicle).

    .venv/bin/python -m pgep_py.cosim.vehicle             # compliant set, steps 1e-4, 1e-3, 1e-2
    .venv/bin/python -m pgep_py.cosim.vehicle --rigid --steps 1e-5,1e-4,1e-3
    .venv/bin/python -m pgep_py.cosim.vehicle --stability # largest stable communication step
    .venv/bin/python -m pgep_py.cosim.vehicle --md scripts/results/cosim-vehicle.md  # README's tables
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from .. import params as pparams
from .body import Body  # the outside vehicle body
from .driver import Driver  # the outside driver: brake-pedal ramp
from .driver import errors as driver_errors
from .driver import fmt_err, fmt_step, md_cells

OUTPUTS = ["v", "a", "jerk", "T_m", "T_hyd", "T_wheel_coupling", "T_hyd_body", "a_rp", "v_fd"]
COUPLING = ["T_wheel_coupling", "T_hyd_body"]


def _open(fmu_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    start = {v.name: v.start for v in md.modelVariables}
    unzip = extract(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="pgep")
    return fmu, vr, start, unzip


def cosimulate(fmu_path, step: float, stop_time: float = 0.7, compliant: bool = True,
               outside: bool = True, scheme: str = "gs", output_derivatives: bool = True,
               input_derivatives: bool = True, params: dict | None = None) -> dict:
    """Runs PGEP.fmu with fixed communication steps ``step``; returns {name: array} with
    ``time`` and the body's ``v_body``/``a_body`` (outside vehicle; the FMU's own v, a when
    ``outside=False``: the internal-vehicle run with the same steps, the reference)."""
    fmu, vr, start, unzip = _open(fmu_path)
    driver = Driver()
    rows = []
    veh = Body.from_params(j_body=1.0)     # placeholder until J_body_coupling is known
    out_vrs = [vr[n] for n in OUTPUTS]
    cpl_vrs = [vr[n] for n in COUPLING]
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
        fmu.enterInitializationMode()
        fmu.setBoolean([vr["driveline_compliance"]], [compliant])
        fmu.setBoolean([vr["use_brake_pedal_input"]], [True])
        for name, value in (params or {}).items():
            (fmu.setBoolean if isinstance(value, bool) else
             fmu.setInteger if isinstance(value, int) else fmu.setReal)([vr[name]], [value])
        v0 = float(start["v0"]) if "v0" not in (params or {}) else params["v0"]
        if outside:
            fmu.setBoolean([vr["vehicle_coupling"]], [True])
            fmu.setReal([vr["v_body"]], [v0])
        fmu.exitInitializationMode()
        def value(name):    # the run's FMU parameter: an override, else the FMU's start value
            return float((params or {}).get(name, start[name]))

        veh = Body(j_body=fmu.getReal([vr["J_body_coupling"]])[0], g=veh.g,
                   r_w=value("wheel_radius"), mass=value("vehicle_mass"),
                   f_r=value("rolling_resistance_coeff"), c_d=value("drag_coefficient"),
                   area=value("frontal_area"), v=v0)
        n = int(round(stop_time / step))
        vals = fmu.getReal(out_vrs)
        a_body = vals[OUTPUTS.index("a")]    # the FMU's quasi-static initial acceleration
        rows.append([0.0, veh.v, a_body] + vals)
        for k in range(n):
            t = k * step
            u, du = driver.pedal(t)
            fmu.setReal([vr["brake_pedal"]], [u])
            if input_derivatives:
                fmu.setRealInputDerivatives([vr["brake_pedal"]], [1], [du])
            if outside:
                tw, th = (vals[OUTPUTS.index(c)] for c in COUPLING)
                dtw, dth = (fmu.getRealOutputDerivatives(cpl_vrs, [1, 1])
                            if output_derivatives else (0.0, 0.0))
                v_k = veh.v
                if scheme == "gs":
                    veh.step(step, tw, dtw, th, dth)
                    slope = (veh.v - v_k) / step
                else:  # jacobi: the FMU gets the body's state of t_k
                    slope = veh.accel(v_k, tw, th)
                fmu.setReal([vr["v_body"]], [v_k])
                if input_derivatives:
                    fmu.setRealInputDerivatives([vr["v_body"]], [1], [slope])
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
                if scheme != "gs":
                    veh.step(step, tw, dtw, th, dth)
            else:
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            vals = fmu.getReal(out_vrs)
            if outside:
                # the body's acceleration at t_k+1 under the torques the FMU now delivers
                a_body = veh.accel(veh.v, *(vals[OUTPUTS.index(c)] for c in COUPLING))
            else:
                veh.v, a_body = vals[0], vals[1]
            if not (math.isfinite(veh.v) and abs(veh.v) < 1e3):
                raise FloatingPointError(f"coupled run diverged at t = {t + step:g} s (h = {step:g} s)")
            rows.append([(k + 1) * step, veh.v, a_body] + vals)
        fmu.terminate()
    except Exception as exc:  # fmpy's FMICallException: an input the FMU refused (diverged)
        if type(exc).__name__ != "FMICallException":
            raise
        raise FloatingPointError(f"coupled run failed at h = {step:g} s: {exc} "
                                 f"(last body speed {veh.v:.4g} m/s)") from exc
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)
    a = np.array(rows)
    return {name: a[:, i] for i, name in enumerate(["time", "v_body", "a_body"] + OUTPUTS)}


def errors(coupled: dict, ref: dict, window=(0.2, 0.7)) -> dict:
    """Relative errors of the outside body's motion (``v_body``, ``a_body``) against the
    internal-vehicle run at the coupled communication points: ``driver.errors``."""
    return driver_errors(coupled, ref, window, columns=("v_body", "a_body"))


STABILITY_STEPS = (1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.175, 0.35)


def stability_limit(fmu_path, compliant: bool = True, scheme: str = "gs",
                    output_derivatives: bool = True, steps=STABILITY_STEPS,
                    stop_time: float = 1.4, bound: float = 0.5) -> tuple[float | None, dict]:
    """Largest communication step of ``steps`` (each a multiple of 1e-3 s dividing
    ``stop_time``) below which every coupled run stays bounded: a run counts as unstable when
    it diverges or its body-acceleration error exceeds ``bound`` (relative to max |a|).
    Returns the limit and {step: errors or the divergence message}."""
    ref = cosimulate(fmu_path, 1e-3, stop_time, compliant, outside=False)
    res, last, broken = {}, None, False
    for h in steps:
        try:
            c = cosimulate(fmu_path, h, stop_time, compliant, scheme=scheme,
                           output_derivatives=output_derivatives)
            e = errors(c, ref)
        except FloatingPointError as exc:
            res[h], broken = str(exc), True
            continue
        res[h] = e
        if e["a"] >= bound:
            broken = True
        elif not broken:
            last = h
    return last, res


def coupling_time_scales() -> tuple[float, float]:
    """(2 J_b / c, σ / |v|) [s] of the compliant set at its initial speed: the explicit
    coupling's stability bound with the torques held, where the body J_b (the FMU's
    ``J_body_coupling``) sees the tyres' slip damper c = C_κ r_w² / |v| (C_κ = 2 C_Fκ, the axle,
    §15), and the tyre's relaxation time."""
    p = pparams.load(True)
    v = p["initial_speed_kmh"] / 3.6
    c = 2 * p["tyre_slip_stiffness_per_tyre_N"] * p["wheel_radius_m"] ** 2 / v
    return 2 * pparams.body_inertia_coupling(True) / c, p["tyre_relaxation_length_m"] / v


#: README's tables: (set, compliant, steps, stop time, window of the 10 Hz jerk peak)
MD_SETS = (("compliant set", True, (1e-4, 1e-3, 1e-2), 0.7, (0.2, 0.7)),
           ("rigid paper set (`--rigid`)", False, (1e-5, 1e-4, 1e-3), 0.7, (0.2, 0.7)))


def results_md(fmu_path, command: str) -> str:
    """README's tables (scripts/results/cosim-vehicle.md), headed by ``command``: for each of
    MD_SETS the outside body's errors against the internal-vehicle run (Gauss–Seidel, with the
    torques' output derivatives and held), and the stability search of the compliant set with
    the torques held (:func:`stability_limit`)."""
    out = ["# Outside vehicle body through the FMU (fmpy master, Gauss–Seidel)", "",
           f"Command: `{command}`. Relative errors of the outside body's v, a and 10 Hz low-pass "
           "jerk peak against the FMU's internal-vehicle run at the finest step of the table, "
           "both at the coupled communication points (max |Δv| / max |v|, max |Δa| / max |a|; "
           "– where the step cannot resolve 10 Hz).", ""]
    for title, compliant, steps, stop, window in MD_SETS:
        ref = cosimulate(fmu_path, min(steps), stop, compliant, outside=False)
        out += [f"**{title}**, standard scenario to {stop:g} s, jerk window "
                f"{window[0]:g}–{window[1]:g} s:", "",
                "| step [s] | with output derivatives: v / a / jerk10 | torques held: v / a / jerk10 |",
                "|---|---|---|"]
        for h in steps:
            cells = [md_cells(errors(cosimulate(fmu_path, h, stop, compliant, output_derivatives=d),
                                     ref, window)) for d in (True, False)]
            out.append(f"| {fmt_step(h)} | " + " | ".join(cells) + " |")
        out.append("")
    last, res = stability_limit(fmu_path, True, output_derivatives=False)
    rows = [f"{fmt_step(h)}: " + (f"a {fmt_err(e['a'])}" if isinstance(e, dict) else "diverged")
            for h, e in res.items()]
    lim = f"{last:g} s" if last is not None else "none of the steps"
    bound, relax = coupling_time_scales()
    out += [f"**Stability** (compliant set, torques held, 1.4 s, a run counts as unstable when it "
            f"diverges or its a error reaches 0.5): largest stable step {lim}; a error per step: "
            + ", ".join(rows) + f". From the parameters at the initial speed: the explicit "
            f"coupling's bound 2 J_b / c = {bound:.2f} s, the tyre's relaxation time σ / |v| = "
            f"{1e3 * relax:.1f} ms (`coupling_time_scales`)."]
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    from ..paths import DIST_FMU

    ap = argparse.ArgumentParser(prog="python -m pgep_py.cosim.vehicle",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(DIST_FMU))
    ap.add_argument("--steps", default="1e-4,1e-3,1e-2", help="communication steps [s]")
    ap.add_argument("--stop-time", type=float, default=0.7)
    ap.add_argument("--rigid", action="store_true", help="the paper set (coupling through k_w)")
    ap.add_argument("--scheme", choices=("gs", "jacobi"), default="gs")
    ap.add_argument("--no-output-derivatives", action="store_true")
    ap.add_argument("--stability", action="store_true", help="search the stable step range")
    ap.add_argument("--md", metavar="PATH", help="write README's tables (both sets, with and "
                    "without output derivatives, the stability search) to PATH instead")
    a = ap.parse_args(argv)
    if a.md:
        cmd = "python -m pgep_py.cosim.vehicle " + " ".join(argv if argv is not None else sys.argv[1:])
        text = results_md(a.fmu, cmd.strip())
        Path(a.md).write_text(text)
        print(text, end="")
        return 0
    compliant = not a.rigid
    steps = [float(x) for x in a.steps.split(",")]
    if a.stability:
        last, res = stability_limit(a.fmu, compliant, a.scheme, not a.no_output_derivatives)
        for h, e in res.items():
            print(f"{h:9g} {e}")
        print(f"largest stable step: {last}")
        return 0
    ref = cosimulate(a.fmu, min(steps), a.stop_time, compliant, outside=False)
    print(f"{'step [s]':>9} {'v err':>10} {'a err':>10} {'jerk10 err':>11}")
    for h in steps:
        c = cosimulate(a.fmu, h, a.stop_time, compliant, scheme=a.scheme,
                       output_derivatives=not a.no_output_derivatives)
        e = errors(c, ref)
        print(f"{h:9.0e} {e['v']:10.2e} {e['a']:10.2e} {e['jerk10']:11.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
