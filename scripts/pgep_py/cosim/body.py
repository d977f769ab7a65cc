"""The outside longitudinal vehicle body of the wheel-side coupling (``vehicle_coupling``),
pure Python (``math`` only, no package imports) so that it runs in ``pgep_py.cosim.vehicle``
and, bundled as a flat module, inside the pythonfmu FMU of ``cosim/vehicle_fmu/PGEPVehicle.py``
alike. Its parameters have no defaults here: :meth:`Body.from_params` (and the FMU builder)
take them from src/data (``pgep_py.params.body_defaults``).

Angle-equivalent at the wheel (spec §15.2 body equation, §6 resistance):

    J_body dω_v/dt = T_wheel − T_res(v) − T_hyd_body ,   v = r_w ω_v ,
    T_res(v) = r_w (m g f_r + C_D A v_kmh² / 21.15) sgn v .

J_body is the FMU's output ``J_body_coupling`` (J_v − J_fd − J_h with driveline_compliance,
J_v = δ m r_w² on the rigid set); the translational equivalent mass is J_body / r_w².
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class Body:
    """The vehicle body: parameters in SI, state ``v`` [m/s]. RK4 with ``substeps`` per
    communication step, on torques linear in time over the step."""

    j_body: float            # kg·m², angle-equivalent at the wheel
    r_w: float               # m
    mass: float              # kg (resistance only: the inertia is j_body)
    f_r: float               # rolling resistance coefficient
    c_d: float               # drag coefficient
    area: float              # frontal area, m²
    g: float                 # m/s²
    v: float                 # m/s, state
    substeps: int = 4

    @classmethod
    def from_params(cls, j_body: float, compliant: bool = True, **overrides) -> "Body":
        """A body with the parameter set's values (src/data TOML; ``overrides`` by field)."""
        from ..params import body_defaults   # only here: the FMU copy imports nothing

        return cls(j_body=j_body, **{**body_defaults(compliant), **overrides})

    def resistance(self, v: float) -> float:
        """T_res at the wheel [N·m] (spec §6, v in km/h in the aerodynamic term)."""
        if v == 0.0:
            return 0.0
        vk = 3.6 * v
        f = self.mass * self.g * self.f_r + self.c_d * self.area * vk * vk / 21.15
        return math.copysign(self.r_w * f, v)

    def accel(self, v: float, t_wheel: float, t_hyd: float) -> float:
        """Body acceleration dv/dt [m/s²] at speed v under the two torques [N·m]."""
        return self.r_w * (t_wheel - self.resistance(v) - t_hyd) / self.j_body

    def step(self, h: float, t_wheel: float, dt_wheel: float = 0.0, t_hyd: float = 0.0,
             dt_hyd: float = 0.0) -> float:
        """Advances ``v`` by h [s] with T(τ) = T + Ṫ τ; returns the new speed."""
        n = self.substeps
        dt = h / n
        v = self.v

        def f(tau: float, x: float) -> float:
            return self.accel(x, t_wheel + dt_wheel * tau, t_hyd + dt_hyd * tau)

        for i in range(n):
            tau = i * dt
            k1 = f(tau, v)
            k2 = f(tau + dt / 2, v + dt / 2 * k1)
            k3 = f(tau + dt / 2, v + dt / 2 * k2)
            k4 = f(tau + dt, v + dt * k3)
            v += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.v = v
        return v
