"""Closed-form parts of the model that tests can predict without integrating (spec §3, §6, §7).

Every constant is read from ``src/data/pgep-reference.toml`` (the spec's TOML, the one copy),
so there is one source of numbers. Only the braking demand, the front/rear split, the
regenerative command and the reference TS-RBM cubic are here; the dynamics live in the FMU.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .paths import REFERENCE_TOML

#: distribution code of the FMU parameter ``distribution`` -> TOML key of the electric share
DISTRIBUTIONS = {1: "Hd_BD", 2: "Eq_BD", 3: "Ec_BD"}


@dataclass(frozen=True)
class Constants:
    m: float            # vehicle mass [kg]
    g: float            # gravity [m/s2]
    L_F: float          # CG to front axle [m]
    L_R: float          # CG to rear axle [m]
    h_g: float          # CG height [m]
    r_w: float          # wheel radius [m]
    i0: float           # final-drive ratio [-]
    z_s: int
    z_r: int
    z_final: float      # braking severity at the end of the pedal ramp [-]
    T_p: float          # pedal ramp duration [s]
    t0: float           # MD-to-RB transition [s]
    T_md: float         # MD motor torque [N.m]
    P_max: float        # motor power [W]
    T_regen_max: float  # |peak regenerative torque| [N.m]
    shares: dict        # electric share of the front-axle braking per distribution code
    r_bs: float         # sun base radius [m]
    J_s: float          # rotor + sun inertia [kg m2]
    backlash: float     # half backlash along the transverse LOA [m]
    ts_dt: float        # reference TS-RBM duration [s]
    v0: float           # initial speed [m/s]

    @property
    def L(self) -> float:
        return self.L_F + self.L_R

    @property
    def i_sc(self) -> float:
        """Sun-to-carrier ratio 1 + z_r/z_s (ring held)."""
        return 1.0 + self.z_r / self.z_s

    @property
    def i_tot(self) -> float:
        """Motor-to-wheel ratio i0 (1 + z_r/z_s) = 12.1246."""
        return self.i0 * self.i_sc


@lru_cache(maxsize=4)
def constants(toml_path: str | Path = REFERENCE_TOML) -> Constants:
    with open(toml_path, "rb") as f:
        p = tomllib.load(f)
    return Constants(
        m=p["vehicle_mass_kg"], g=p["gravity_m_per_s2"],
        L_F=p["cg_to_front_axle_m"], L_R=p["cg_to_rear_axle_m"], h_g=p["cg_height_m"],
        r_w=p["wheel_radius_m"], i0=p["final_drive_ratio"],
        z_s=p["z_sun"], z_r=p["z_ring"],
        z_final=p["braking_severity_final"], T_p=p["pedal_ramp_s"],
        t0=p["transition_time_s"], T_md=p["md_motor_torque_Nm"],
        P_max=p["motor_max_power_W"], T_regen_max=abs(p["motor_peak_regen_torque_Nm"]),
        shares={code: p[f"electric_share_{name}"] for code, name in DISTRIBUTIONS.items()},
        r_bs=p["derived_base_radius_sun_mm"] * 1e-3,
        J_s=p["derived_sun_total_inertia_kg_m2"],
        backlash=p["derived_half_backlash_transverse_loa_mm"] * 1e-3,
        ts_dt=p["ts_delta_t_s"],
        v0=p["initial_speed_kmh"] / 3.6,
    )


def braking_severity(t, c: Constants | None = None, t0: float | None = None):
    """z(t) = z_final clip((t - t0)/T_p, 0, 1) (§7)."""
    c = c or constants()
    t0 = c.t0 if t0 is None else t0
    return c.z_final * np.clip((np.asarray(t, float) - t0) / c.T_p, 0.0, 1.0)


def axle_braking_forces(z, c: Constants | None = None):
    """(F_xF, F_xR) [N] for braking severity z (ideal split, §7)."""
    c = c or constants()
    z = np.asarray(z, float)
    F_b = z * c.m * c.g
    F_xF = F_b * (c.L_R + z * c.h_g) / c.L
    return F_xF, F_b - F_xF


def regen_torque(t, distribution: int = 3, v=None, c: Constants | None = None, t0=None):
    """Regenerative motor command T_reg(t) [N.m] (§7, Eq. 17), <= 0.

    With ``v`` (vehicle speed, m/s) the motor power cap min(180, P_max/w_s) is applied;
    without it only the share of the front braking counts (fine at 80 km/h, where the cap
    is not reached for any distribution).
    """
    c = c or constants()
    F_xF, _ = axle_braking_forces(braking_severity(t, c, t0), c)
    T_bFm = c.shares[distribution] * F_xF * c.r_w
    if v is not None:
        w_s = np.maximum(np.abs(np.asarray(v, float)) / c.r_w * c.i_tot, 1e-9)
        T_bFm = np.minimum(T_bFm, c.i_tot * np.minimum(c.T_regen_max, c.P_max / w_s))
    return -T_bFm / c.i_tot


def hydraulic_torque(t, distribution: int = 3, v=None, c: Constants | None = None, t0=None):
    """T_hyd = F_xF r_w - T_bF,m + F_xR r_w [N.m] (§7)."""
    c = c or constants()
    F_xF, F_xR = axle_braking_forces(braking_severity(t, c, t0), c)
    T_bFm = -regen_torque(t, distribution, v, c, t0) * c.i_tot
    return F_xF * c.r_w - T_bFm + F_xR * c.r_w


def reference_cubic(dt: float | None = None, distribution: int = 3, c: Constants | None = None):
    """Coefficients (c1, c2, c3, c4) of the reference smooth TS-RBM cubic (§7):
    f(0) = T_md, f'(0) = 0, f(dt) = T_reg(t0+dt), f'(dt) = dT_reg/dt at t0+dt."""
    c = c or constants()
    dt = c.ts_dt if dt is None else dt
    t1 = c.t0 + dt
    f1 = float(regen_torque(t1, distribution, c=c))
    h = 1e-7
    if t1 + h > c.t0 + c.T_p:      # past the ramp end: use the one-sided derivative
        d1 = float((regen_torque(t1, distribution, c=c) - regen_torque(t1 - h, distribution, c=c)) / h)
    else:
        d1 = float((regen_torque(t1 + h, distribution, c=c) - regen_torque(t1 - h, distribution, c=c)) / (2 * h))
    d0 = 0.0
    dT = f1 - c.T_md
    c3 = d0
    c2 = (3 * dT - (2 * d0 + d1) * dt) / dt**2
    c1 = (-2 * dT + (d0 + d1) * dt) / dt**3
    return c1, c2, c3, c.T_md


def tsrbm_torque(t, dt: float | None = None, distribution: int = 3, c: Constants | None = None):
    """Motor command of the reference TS-RBM: T_md before t0, the cubic on [t0, t0+dt],
    T_reg afterwards."""
    c = c or constants()
    dt = c.ts_dt if dt is None else dt
    t = np.asarray(t, float)
    c1, c2, c3, c4 = reference_cubic(dt, distribution, c)
    tau = t - c.t0
    cubic = ((c1 * tau + c2) * tau + c3) * tau + c4
    out = np.where(tau < 0, c.T_md, np.where(tau <= dt, cubic, regen_torque(t, distribution, c=c)))
    return out


def static_sun_mesh_force(N: int, T_m: float, sun_acc: float = 0.0, c: Constants | None = None):
    """Mean sun-planet mesh force [N] with the motor torque shared by N planets:
    (T_m - J_s dw_s/dt) / (N r_bs) (sun equation of motion, §5, averaged over mesh cycles)."""
    c = c or constants()
    return (T_m - c.J_s * sun_acc) / (N * c.r_bs)


def kmh(v):
    return np.asarray(v, float) * 3.6


__all__ = [
    "Constants", "constants", "braking_severity", "axle_braking_forces", "regen_torque",
    "hydraulic_torque", "reference_cubic", "tsrbm_torque", "static_sun_mesh_force",
    "DISTRIBUTIONS", "kmh", "math",
]
