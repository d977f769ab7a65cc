"""pythonfmu slave: the outside vehicle body of PGEP.fmu's wheel-side coupling as an FMI 2.0
Co-Simulation FMU (built by scripts/build_vehicle_fmu.py into dist/PGEPVehicle.fmu).

Inputs T_wheel (← PGEP.T_wheel_coupling) and T_hyd_body (← PGEP.T_hyd_body) [N·m]; output v
(→ PGEP.v_body) [m/s] and a [m/s²]; the dynamics are vehicle_body.Body (spec §15.2, §6).
The torques are held over a communication step (a master's zero-order hold); a is reported
at the step end under the torques of the step. Needs a Python host (fmpy, OMSimulator's
Python API): pythonfmu FMUs run in the importing process's interpreter.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

from vehicle_body import Body


class PGEPVehicle(Fmi2Slave):
    """Longitudinal vehicle body for PGEP.fmu (vehicle_coupling = true)."""

    author = "PGEP FMU developers"
    description = ("Outside longitudinal vehicle body for PGEP.fmu's wheel-side coupling: "
                   "J_body dw/dt = T_wheel - T_res(v) - T_hyd_body, v = r_w w (spec 15.2, 6)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.J_body = 121.7624312     # kg.m2, = PGEP.J_body_coupling (compliant set)
        self.r_w = 0.289             # m
        self.mass = 1430.0           # kg
        self.f_r = 0.0165
        self.c_d = 0.30
        self.area = 1.56             # m2
        self.v0 = 80 / 3.6           # m/s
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
                          c_d=self.c_d, area=self.area, v=self.v0)
        self.v = self.v0
        self.a = self._body.accel(self.v, self.T_wheel, self.T_hyd_body)

    def do_step(self, current_time, step_size):
        b = self._body
        self.v = b.step(step_size, self.T_wheel, 0.0, self.T_hyd_body, 0.0)
        self.a = b.accel(self.v, self.T_wheel, self.T_hyd_body)
        return True
