"""pythonfmu slave: the outside vehicle body of PGEP.fmu's wheel-side coupling as an FMI 2.0
Co-Simulation FMU (built by ``python -m pgep_py.tools.build_vehicle_fmu`` into
dist/PGEPVehicle.fmu).

Inputs T_wheel (← PGEP.T_wheel_coupling) and T_hyd_body (← PGEP.T_hyd_body) [N·m]; output v
(→ PGEP.v_body) [m/s] and a [m/s²]; the dynamics are ``pgep_py.cosim.body.Body`` (spec §15.2,
§6), bundled by the builder as the flat module ``body`` next to this file in the FMU's
resources, with the parameter defaults of the compliant set (src/data) in
``body_defaults.json`` (written by the builder; nothing is retyped here).
The torques are held over a communication step (a master's zero-order hold); a is reported
at the step end under the torques of the step. Needs a Python host (fmpy, OMSimulator's
Python API): pythonfmu FMUs run in the importing process's interpreter.
"""

import json
from pathlib import Path

from body import Body  # the bundled copy of pgep_py/cosim/body.py (FMU resources)
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

#: the defaults file the builder bundles (keys: J_body, r_w, mass, f_r, c_d, area, g, v0)
DEFAULTS = "body_defaults.json"


class PGEPVehicle(Fmi2Slave):
    """Longitudinal vehicle body for PGEP.fmu (vehicle_coupling = true)."""

    author = "PGEP FMU developers"
    description = ("Outside longitudinal vehicle body for PGEP.fmu's wheel-side coupling: "
                   "J_body dw/dt = T_wheel - T_res(v) - T_hyd_body, v = r_w w (spec 15.2, 6)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = json.loads((Path(self.resources) / DEFAULTS).read_text())
        self.J_body = d["J_body"]    # kg.m2, = PGEP.J_body_coupling (compliant set)
        self.r_w = d["r_w"]          # m
        self.mass = d["mass"]        # kg
        self.f_r = d["f_r"]
        self.c_d = d["c_d"]
        self.area = d["area"]        # m2
        self.g = d["g"]              # m/s2 (not an FMU variable)
        self.v0 = d["v0"]            # m/s
        self.T_wheel = 0.0
        self.T_hyd_body = 0.0
        self.v = self.v0
        self.a = 0.0
        self._body = None
        par = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name, what in (("J_body", "body inertia at the wheel [kg.m2] (PGEP J_body_coupling)"),
                           ("r_w", "wheel radius [m]"), ("mass", "vehicle mass [kg] (resistance)"),
                           ("f_r", "rolling resistance coefficient [1]"),
                           ("c_d", "drag coefficient [1]"), ("area", "frontal area [m2]"),
                           ("v0", "initial speed [m/s]")):
            self.register_variable(Real(name, description=what, **par))
        self.register_variable(Real("T_wheel", causality=Fmi2Causality.input,
                                    description="torque on the body at the wheel [N.m] (PGEP T_wheel_coupling)"))
        self.register_variable(Real("T_hyd_body", causality=Fmi2Causality.input,
                                    description="hydraulic torque on the body [N.m] (PGEP T_hyd_body)"))
        self.register_variable(Real("v", causality=Fmi2Causality.output,
                                    description="body speed [m/s] (to PGEP v_body)"))
        self.register_variable(Real("a", causality=Fmi2Causality.output,
                                    description="body acceleration [m/s2]"))

    def enter_initialization_mode(self):
        # the initial speed is an initial output: a master propagates it before the first step
        self.v = self.v0

    def exit_initialization_mode(self):
        self._body = Body(j_body=self.J_body, r_w=self.r_w, mass=self.mass, f_r=self.f_r,
                          c_d=self.c_d, area=self.area, g=self.g, v=self.v0)
        self.v = self.v0
        self.a = self._body.accel(self.v, self.T_wheel, self.T_hyd_body)

    def do_step(self, current_time, step_size):
        b = self._body
        self.v = b.step(step_size, self.T_wheel, 0.0, self.T_hyd_body, 0.0)
        self.a = b.accel(self.v, self.T_wheel, self.T_hyd_body)
        return True
