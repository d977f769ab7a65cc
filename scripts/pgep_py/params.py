"""The physics numbers Python needs, read from the one copy of the spec's parameter sets
(``src/data/pgep-reference.toml``, ``src/data/pgep-compliant.toml``; the crate compiles the same
files in, src/params.rs). Nothing here is retyped: metric windows (§8, §15.7), κ1/κ2 (§8),
the low-pass cut-off (§16.2), the half backlash Δb (§3), r_w and i_tot = i0 (1 + z_r/z_s) (§6),
the axle slip stiffness C_κ = 2 C_Fκ (§15.2, §16.8) and the vehicle-body defaults (§6, §15.2).

FMU parameters override the TOML through the ``key`` column of
``modelDescription/variables.toml`` (FMU name → TOML key), so a sweep that varies
``wheel_radius``, ``tyre_slip_stiffness``, ``backlash_sun`` … gets metrics with its own values.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .paths import COMPLIANT_TOML, REFERENCE_TOML, VARIABLES_TOML

#: metric window name of metrics.compute_metrics -> TOML key
WINDOW_KEYS = {"jerk": "metric_jerk_window_s", "arp": "metric_arp_window_s",
               "arp_long": "metric_arp_window_long_s", "speed": "metric_speed_window_s"}


@lru_cache(maxsize=4)
def load(compliant: bool = False, path: str | Path | None = None) -> dict:
    """The parameter set as a dict (TOML keys, units in the names)."""
    path = Path(path) if path is not None else (COMPLIANT_TOML if compliant else REFERENCE_TOML)
    with open(path, "rb") as f:
        return tomllib.load(f)


@lru_cache(maxsize=1)
def fmu_keys() -> dict[str, tuple[str, str]]:
    """FMU parameter name -> (TOML key, conv) from modelDescription/variables.toml."""
    with open(VARIABLES_TOML, "rb") as f:
        table = tomllib.load(f)
    return {v["name"]: (v["key"], v.get("conv", "")) for v in table["var"]
            if v["causality"] == "parameter" and "key" in v}


def with_fmu_params(p: dict, fmu_params: dict | None) -> dict:
    """``p`` with FMU parameters (by FMU name) written onto their TOML keys. Only the SI-value
    mappings (conv "") and the half backlash (conv "half_backlash", a length in m) are applied;
    enum codes and the km/h speed are left to the FMU (the metrics do not read them)."""
    out = dict(p)
    keys = fmu_keys()
    for name, value in (fmu_params or {}).items():
        key, conv = keys.get(name, (None, None))
        if key is None or conv not in ("", "half_backlash"):
            continue
        out[key] = value
    return out


def half_backlash(p: dict) -> float:
    """Δb of the sun meshes [m]: the override ``backlash_sun_half_loa_m`` if set, else the
    spec's derived j_bn / (2 cos β_b) along the transverse line of action (§3, §11)."""
    b = p.get("backlash_sun_half_loa_m")
    return float(b) if b is not None else p["derived_half_backlash_transverse_loa_mm"] * 1e-3


def i_tot(p: dict) -> float:
    """Motor-to-wheel ratio i_tot = i0 (1 + z_r/z_s) (ring held, §6)."""
    return p["final_drive_ratio"] * (1.0 + p["z_ring"] / p["z_sun"])


def windows(p: dict) -> dict[str, tuple[float, float]]:
    """The metric windows of ``p`` (closed intervals [t_a, t_b], s)."""
    return {name: tuple(float(x) for x in p[key]) for name, key in WINDOW_KEYS.items()}


@dataclass(frozen=True)
class MetricConstants:
    """What ``metrics.compute_metrics`` and ``objective.objective`` read from a parameter set."""

    windows: dict           # jerk, arp, arp_long, speed: (t_a, t_b) [s]
    t0: float               # MD→RB transition [s]
    fc: float               # low-pass cut-off of the comfort jerk [Hz] (§16.2)
    backlash: float         # half backlash Δb of the sun meshes [m]
    r_w: float              # wheel radius [m]
    i_tot: float            # motor-to-wheel ratio [-]
    c_kappa: float          # axle slip stiffness C_κ = 2 C_Fκ [N] (§15.2)
    kappa_jerk: float       # κ1 of J (§8)
    kappa_arp: float        # κ2 of J (§8)


def metric_constants(compliant: bool = False, fmu_params: dict | None = None,
                     p: dict | None = None) -> MetricConstants:
    """The metric constants of the reference (or compliant) set, with ``fmu_params`` (FMU
    names, e.g. ``{"wheel_radius": 0.3}``) applied on top; ``p`` replaces the base set. The
    reference set has no tyre: its C_κ is the compliant set's (used only with an F_x column)."""
    q = with_fmu_params(load(compliant) if p is None else p, fmu_params)
    return MetricConstants(
        windows=windows(q), t0=float(q["transition_time_s"]), fc=float(q["jerk_lowpass_Hz"]),
        backlash=half_backlash(q), r_w=float(q["wheel_radius_m"]), i_tot=i_tot(q),
        c_kappa=2.0 * float(q.get("tyre_slip_stiffness_per_tyre_N",
                                   load(True)["tyre_slip_stiffness_per_tyre_N"])),
        kappa_jerk=float(q["kappa_jerk"]), kappa_arp=float(q["kappa_arp"]))


def body_defaults(compliant: bool = True) -> dict:
    """Defaults of the outside vehicle body (``cosim.body.Body``, the pythonfmu FMU): r_w, mass,
    f_r, C_D, A, g and the initial speed v0 [m/s] of the parameter set (§6)."""
    p = load(compliant)
    return {"r_w": p["wheel_radius_m"], "mass": p["vehicle_mass_kg"],
            "f_r": p["rolling_resistance_coeff"], "c_d": p["drag_coefficient"],
            "area": p["frontal_area_m2"], "g": p["gravity_m_per_s2"],
            "v": p["initial_speed_kmh"] / 3.6}


def body_inertia_coupling(compliant: bool = True) -> float:
    """J_body of the wheel-side coupling [kg·m²], angle-equivalent at the wheel (§15.2): the
    FMU's output ``J_body_coupling``, J_v − J_fd − J_h with J_v = δ m r_w² on the compliant set
    (J_v itself on the rigid set)."""
    p = load(compliant)
    j_v = p["rotating_mass_coeff"] * p["vehicle_mass_kg"] * p["wheel_radius_m"] ** 2
    if not p.get("driveline_compliance", False):
        return j_v
    return j_v - p["fd_output_inertia_kg_m2"] - p["front_hub_inertia_kg_m2"]
