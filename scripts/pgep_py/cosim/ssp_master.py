"""A small fixed-step co-simulation master for flat SSP 1.0 systems of FMI 2.0 CS FMUs, on
fmpy (fmpy.ssp.ssd reads and schema-validates the SSD; fmpy.fmi2 runs the FMUs).

It exists because fmpy's own ``simulate_ssp`` starts every connector at 0 and applies only the
parameter set passed by the caller: for a speed-in/torque-out port that means the first step
sees v_body = 0 (an 80 → 0 km/h jump of the body speed). This master

* applies each component's own ``ParameterBindings`` from the SSD (inline parameter sets);
* initializes the coupled inputs (FMI 2.0 lets a master set inputs in Initialization Mode): it
  reads the outputs and sets the connected inputs, a few passes, then exits, so the coupled
  inputs start at the outputs' initial values (v_body = the body's initial speed);
* steps Jacobi (every component from the values of t_k, zero-order hold), like fmpy and most
  SSP tools, or Gauss–Seidel in element order (``gauss_seidel=True``).

    .venv/bin/python -m pgep_py.tools.build_ssp      # writes dist/PGEP_driver.ssp, dist/PGEP_vehicle.ssp
    .venv/bin/python -m pgep_py.cosim.ssp_master dist/PGEP_vehicle.ssp --step 1e-3 --stop-time 0.7
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from .driver import Driver


def _typed(fmu, var, value):
    t = var.type
    if t == "Boolean":
        fmu.setBoolean([var.valueReference], [str(value).lower() in ("true", "1")])
    elif t in ("Integer", "Enumeration"):
        fmu.setInteger([var.valueReference], [int(value)])
    else:
        fmu.setReal([var.valueReference], [float(value)])


def _get(fmu, var) -> float:
    if var.type == "Boolean":
        return float(fmu.getBoolean([var.valueReference])[0])
    if var.type in ("Integer", "Enumeration"):
        return float(fmu.getInteger([var.valueReference])[0])
    return fmu.getReal([var.valueReference])[0]


def simulate(ssp_path, stop_time: float, step: float, inputs: dict | None = None,
             gauss_seidel: bool = False, init_passes: int = 3) -> dict:
    """Runs the SSP; ``inputs`` maps system input connectors to functions of time. Returns
    {"time": t, "<Element>.<connector>" | "<system connector>": values} at every step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(ssp_path), validate=True)
    system = ssd.system
    unzip = Path(extract(str(ssp_path)))
    comps, dirs = {}, []
    inputs = inputs or {}
    try:
        for el in system.elements:
            md = read_model_description(str(unzip / el.source), validate=False)
            d = extract(str(unzip / el.source))
            dirs.append(d)
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=d,
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=el.name)
            variables = {v.name: v for v in md.modelVariables}
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
            for binding in el.parameterBindings:
                for pv in binding.parameterValues:
                    for p in pv.parameters:
                        _typed(fmu, variables[p.name], p.value)
            comps[el.name] = (fmu, variables, el)
        # connections: (start element or None for the system, connector) -> end
        links = [((c.startElement or None, c.startConnector), (c.endElement or None, c.endConnector))
                 for c in system.connections]
        values: dict[tuple, float] = {}

        def propagate(t: float):
            for name, f in inputs.items():
                values[(None, name)] = f(t)
            for name, (fmu, variables, el) in comps.items():
                for con in el.connectors:
                    if con.kind == "output":
                        values[(name, con.name)] = _get(fmu, variables[con.name])
            for src, dst in links:
                if src in values:
                    values[dst] = values[src]

        def set_inputs(name):
            fmu, variables, el = comps[name]
            for con in el.connectors:
                if con.kind == "input" and (name, con.name) in values:
                    _typed(fmu, variables[con.name], values[(name, con.name)])

        for fmu, _, _ in comps.values():
            fmu.enterInitializationMode()
        for _ in range(init_passes):
            propagate(0.0)
            for name in comps:
                set_inputs(name)
        for fmu, _, _ in comps.values():
            fmu.exitInitializationMode()
        propagate(0.0)
        keys = sorted(k for k in values if k[0] is not None) + \
            sorted(k for k in values if k[0] is None)
        rows = [[0.0] + [values[k] for k in keys]]
        n = int(round(stop_time / step))
        for k in range(n):
            t = k * step
            for name, f in inputs.items():
                values[(None, name)] = f(t)
            for src, dst in links:
                if src[0] is None and src in values:
                    values[dst] = values[src]
            for name, (fmu, _, _) in comps.items():
                set_inputs(name)
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
                if gauss_seidel:
                    propagate(t + step)
            propagate((k + 1) * step)
            rows.append([(k + 1) * step] + [values[kk] for kk in keys])
        for fmu, _, _ in comps.values():
            fmu.terminate()
            fmu.freeInstance()
    finally:
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)
        shutil.rmtree(unzip, ignore_errors=True)
    a = np.array(rows)
    out = {"time": a[:, 0]}
    for i, (el, con) in enumerate(keys):
        out[f"{el}.{con}" if el else con] = a[:, i + 1]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pgep_py.cosim.ssp_master",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("ssp", help="SSP file (e.g. dist/PGEP_vehicle.ssp from pgep_py.tools.build_ssp)")
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--stop-time", type=float, default=0.7)
    ap.add_argument("--gauss-seidel", action="store_true")
    a = ap.parse_args(argv)
    d = Driver()
    r = simulate(a.ssp, a.stop_time, a.step, {"brake_pedal": lambda t: d.pedal(t)[0]},
                 a.gauss_seidel)
    cols = [c for c in r if c != "time"]
    print("time " + " ".join(cols))
    for i in range(0, len(r["time"]), max(1, len(r["time"]) // 14)):
        print(f"{r['time'][i]:.3f} " + " ".join(f"{r[c][i]:.5g}" for c in cols))
    return 0


if __name__ == "__main__":
    sys.exit(main())
