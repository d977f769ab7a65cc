"""Parameters set by name change the result as the physics predicts (spec §5, §7)."""

from __future__ import annotations

import numpy as np
import pytest

from pgep_py import fmu as pfmu
from pgep_py import metrics as M
from pgep_py import physics

DT = 1e-4
MD_WINDOW = (0.1, 0.2 - DT)        # motor-driven stage, before t0


def _md_mesh_force(res, n):
    """Mean over the MD window of the N sun-mesh forces, and the sun's mean acceleration."""
    t = res["time"]
    m = M.window_mask(t, MD_WINDOW)
    acc = np.polyfit(t[m], res["w_sun"][m], 1)[0]
    forces = [float(np.mean(res[f"F_s{i}"][m])) for i in range(1, n + 1)]
    return forces, acc


@pytest.fixture(scope="module")
def md_runs(sim):
    out = {}
    for n in (3, 4, 5):
        outs = ["v", "a", "T_m", "w_sun"] + pfmu.mesh_outputs(n, ("F_s", "delta_s"))
        out[n] = sim({"N": n}, 0.2, DT, outs)
    return out


@pytest.mark.parametrize("n", [3, 4, 5])
def test_static_mesh_force_scales_like_one_over_N(md_runs, consts, n):
    """F_sn = (T_md - J_s dw_s/dt) / (N r_bs) on average before t0 (r_bs = 0.0592189 m;
    the rotor-inertia term is 3.6 % of T_md at the 1.1 m/s2 of the MD stage)."""
    forces, acc = _md_mesh_force(md_runs[n], n)
    expected = physics.static_sun_mesh_force(n, consts.T_md, acc)
    for i, f in enumerate(forces, 1):
        assert f == pytest.approx(expected, rel=0.03), (
            f"N={n}: mean F_s{i} = {f:.2f} N, expected {expected:.2f} N "
            f"(= T_md/(N r_bs) {consts.T_md / (n * consts.r_bs):.2f} N less J_s·{acc:.2f} rad/s2)")


def test_mesh_force_ratio_N3_N5(md_runs):
    f3, _ = _md_mesh_force(md_runs[3], 3)
    f5, _ = _md_mesh_force(md_runs[5], 5)
    assert np.mean(f3) / np.mean(f5) == pytest.approx(5 / 3, rel=0.03)


@pytest.mark.parametrize("n", [3, 5])
def test_N_runs_through_the_transition(sim, n):
    res = sim({"N": n}, 0.3, DT, ["v", "a", "a_rp", "T_m"] + pfmu.mesh_outputs(n, ("delta_s",)))
    for name in res.dtype.names:
        assert np.all(np.isfinite(res[name])), f"N={n}: {name} not finite"
    assert res["time"][-1] == pytest.approx(0.3)


def test_initial_speed(sim):
    v0 = 60 / 3.6
    res = sim({"v0": v0}, 0.01, DT, ["v", "v_ref"])
    assert res["v"][0] == pytest.approx(16.667, abs=1e-3)
    assert res["v_ref"][0] == pytest.approx(v0, abs=1e-3)
    assert res["v"][-1] == pytest.approx(v0, abs=0.05)


@pytest.mark.parametrize("bound", ["min", "max"])
def test_initial_speed_at_its_declared_bounds(sim, model_description, bound):
    """v0 at the declared min (0.25 m/s; v0 = 0, a launch from rest, is outside the range) and
    max (300 km/h) is accepted and starts the vehicle there."""
    v = next(x for x in model_description.modelVariables if x.name == "v0")
    v0 = float(getattr(v, bound))
    res = sim({"v0": v0}, 0.01, DT, ["v", "v_ref"])
    assert res["v"][0] == pytest.approx(v0, rel=1e-3, abs=1e-4)
    assert np.all(np.isfinite(res["v"]))


@pytest.mark.parametrize("dist", [1, 2, 3])
def test_distribution_sets_the_electric_share(sim, consts, dist):
    """T_m(0.55) = -share F_xF r_w / 12.1246 with F_xF = 0.35 m g (L_R + 0.35 h_g)/L and
    share 0.2 / 0.5 / 1.0 (Hd-BD / Eq-BD / Ec-BD); T_hyd carries the rest (§7)."""
    res = sim({"distribution": dist}, 0.56, DT, ["v", "T_m", "T_hyd"])
    share = {1: 0.2, 2: 0.5, 3: 1.0}[dist]
    F_xF = 0.35 * 1430 * 9.81 * (1.5 + 0.35 * 0.6) / 2.6          # 3228.9 N
    F_xR = 0.35 * 1430 * 9.81 - F_xF
    k = int(np.argmin(np.abs(res["time"] - 0.55)))
    assert res["T_m"][k] == pytest.approx(-share * F_xF * 0.289 / 12.1246, rel=0.01)
    assert res["T_hyd"][k] == pytest.approx((1 - share) * F_xF * 0.289 + F_xR * 0.289, rel=0.01)
    # the whole command after t0 (power cap included) follows the closed form
    m = res["time"] >= consts.t0 + DT / 2
    want = physics.regen_torque(res["time"][m], dist, v=res["v"][m])
    assert np.max(np.abs(res["T_m"][m] - want)) < 0.01 * 77.0


def test_distributions_differ(sim):
    t_m = [sim({"distribution": d}, 0.56, DT, ["v", "T_m", "T_hyd"])["T_m"][-1] for d in (1, 2, 3)]
    assert t_m[0] > t_m[1] > t_m[2]


def test_tsrbm_shaper_is_continuous_and_tracks_regen(sim, consts):
    res = sim({"shaper": 1, "tsrbm_dt": 0.09}, 0.6, DT, pfmu.standard_outputs(4))
    t, T_m = res["time"], res["T_m"]
    k0 = int(np.argmin(np.abs(t - consts.t0)))
    assert T_m[k0] == pytest.approx(50.0, abs=0.5)
    assert np.max(np.abs(np.diff(T_m))) < 1.0
    # on the cubic: the reference coefficients
    m = (t > consts.t0) & (t < consts.t0 + 0.09)
    assert np.max(np.abs(T_m[m] - physics.tsrbm_torque(t[m]))) < 0.5
    # after t0 + dt: the regenerative command
    m = t >= consts.t0 + 0.09 + DT / 2
    assert np.max(np.abs(T_m[m] - physics.regen_torque(t[m], 3, v=res["v"][m]))) < 0.5


def test_tsrbm_dt_changes_the_transition(sim, consts):
    res = sim({"shaper": 1, "tsrbm_dt": 0.15}, 0.4, DT, ["v", "T_m"])
    t, T_m = res["time"], res["T_m"]
    m = (t > consts.t0) & (t < consts.t0 + 0.15)
    assert np.max(np.abs(T_m[m] - physics.tsrbm_torque(t[m], dt=0.15))) < 0.5
    t_zero = M.first_time(t, T_m <= 0, consts.t0)
    assert t_zero > 0.2606 + 0.01          # later than with dt = 0.09


def test_larger_sun_backlash_delays_the_first_impact(sim, consts):
    outs = ["v", "a_rp"] + pfmu.mesh_outputs(4, ("delta_s",))
    times = {}
    for f in (1.0, 2.0):
        b = f * 5.682e-5
        res = sim({"backlash_sun": b}, 0.3, DT, outs)
        sep, imp = M.first_sun_impact(res["time"], res["delta_s1"], b, consts.t0)
        assert sep is not None and imp is not None, f"backlash x{f}: no separation/impact found"
        times[f] = (sep, imp)
    assert times[2.0][1] > times[1.0][1] + 1e-4, f"impact times {times}"
    assert times[2.0][1] - times[2.0][0] > times[1.0][1] - times[1.0][0], f"flight times {times}"


def test_mesh_stiffness_scale_zero_removes_mesh_ripple(sim):
    outs = ["v", "w_sun", "F_s1", "F_r1"]
    ripple = {}
    for s in (1.0, 0.0):
        res = sim({"mesh_stiffness_scale": s}, 0.2, DT, outs)
        m = M.window_mask(res["time"], MD_WINDOW)
        ripple[s] = float(np.std(res["F_s1"][m]))
    assert ripple[1.0] > 1.0, f"no mesh ripple with the nominal stiffness: std {ripple[1.0]:.3g} N"
    assert ripple[0.0] < ripple[1.0] / 10, f"std of F_s1: {ripple}"
