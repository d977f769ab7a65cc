"""The Python metric implementation (scripts/pgep_py) against the reference data itself.

Needs no FMU: recomputes ``metrics_from_csv`` of tests/data/metrics.json and
compliant_metrics.json from the trimmed reference CSVs, and checks the closed-form commands of
§7 (T_reg, T_hyd, the reference TS-RBM cubic) against the reference columns.
"""

from __future__ import annotations

import numpy as np
import pytest

from pgep_py import data as pdata
from pgep_py import metrics as M
from pgep_py import physics

REL = 5e-3          # 0.5 %
PROFILES = ["conventional", "tsrbm_dt090"]


def _speed_quantum_kmh(rec) -> float:
    """Largest error of a p-p of 3.6 (v - v_ref) from the CSV's 7 significant digits:
    each of v and v_ref is rounded by at most half a unit in the 7th digit."""
    half_ulp = lambda x: 0.5 * 10.0 ** (np.floor(np.log10(np.max(np.abs(x)))) - 6)  # noqa: E731
    return 3.6 * 2 * (half_ulp(rec["v"]) + half_ulp(rec["v_ref"]))


@pytest.mark.parametrize("profile", PROFILES)
def test_standard_metrics_from_csv(profile):
    mj = pdata.reference_metrics()
    rec = pdata.reference_run(profile)
    got = M.compute_metrics(rec, pdata.windows_from_json(mj))
    ref = mj["profiles"][profile]["metrics_from_csv"]
    assert set(M.CORE_KEYS) <= set(ref)
    bad = []
    for k in M.CORE_KEYS:
        if k == "speed_fluct_kmh":
            # The reference computed it from full-precision v, v_ref; the CSV has 7 digits
            # (1e-5 m/s at 22 m/s), i.e. up to ~1.3 % of a 0.0056 km/h p-p.
            tol = max(REL * ref[k], _speed_quantum_kmh(rec))
        else:
            tol = REL * abs(ref[k])
        if not abs(got[k] - ref[k]) <= tol:
            bad.append(f"{k}: ours {got[k]:.6g}, metrics_from_csv {ref[k]:.6g}, tol {tol:.3g}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("profile", PROFILES)
def test_jerk_lp10_column_reproduced(profile):
    """Our 10 Hz LP jerk from the 1e-4 s `a` column vs the reference's jerk_lp10 (filtered on
    the 1e-5 s grid, then decimated): the filter is the same up to the grid."""
    rec = pdata.reference_run(profile)
    ours = M.jerk_lowpass(rec["time"], rec["a"], 10.0)
    ref = rec["jerk_lp10"]
    m = M.window_mask(rec["time"], (0.01, 0.59))        # away from the record ends
    err = np.max(np.abs(ours[m] - ref[m]))
    assert err <= 0.01 * np.ptp(ref), f"max |Δ jerk_lp10| = {err:.4g} m/s3"


@pytest.mark.parametrize("profile", PROFILES)
def test_compliant_metrics_from_csv(profile):
    mj = pdata.reference_metrics(compliant=True)
    rec = pdata.reference_run(profile, compliant=True)
    c = physics.constants()
    v_motor = c.r_w * rec["w_sun"] / c.i_tot
    t_reg = physics.regen_torque(rec["time"], 3, v=v_motor)
    got = M.compute_metrics(rec, pdata.windows_from_json(mj), t_reg=t_reg)
    ref = mj["profiles"][profile]["metrics_from_csv"]
    bad = []
    checked = 0
    for k, r in ref.items():
        if k not in got or got[k] is None:
            bad.append(f"{k}: not computed")
            continue
        checked += 1
        if k.endswith("_s"):            # times: within one CSV sample
            tol = 1.0001e-4
        elif k.startswith("speed_fluct_v_kmh") or k in ("speed_fluct_kmh", "speed_dev_max_v_kmh"):
            tol = max(REL * abs(r), _speed_quantum_kmh(rec))
        else:
            tol = REL * abs(r)
        if not abs(got[k] - r) <= tol:
            bad.append(f"{k}: ours {got[k]:.6g}, metrics_from_csv {r:.6g}, tol {tol:.3g}")
    assert checked >= 25
    assert not bad, "\n".join(bad)


def test_band_check_accepts_reference_and_rejects_offset():
    rec = pdata.reference_run("conventional")
    t, v = rec["time"], rec["v"]
    assert M.band_check(t, v, t, v, name="v").ok
    r = M.band_check(t, v + 0.2 * np.ptp(v), t, v, name="v+20%")
    assert not r.ok and r.n_out == r.n_checked
    # a shift by a few samples stays inside the 20-sample envelope
    assert M.band_check(t[3:], v[:-3], t, v).ok


def test_first_sun_impact_times_match_sensitivity_study():
    """First separation / impact of sun mesh 1 (metrics.json -> sensitivity, 1e-5 s grid)
    found on the 1e-4 s CSV within one sample."""
    mj = pdata.reference_metrics()
    c = physics.constants()
    for profile in PROFILES:
        rec = pdata.reference_run(profile)
        sep, imp = M.first_sun_impact(rec["time"], rec["delta_s1"], c.backlash, c.t0)
        s = mj["sensitivity"][profile]
        assert sep == pytest.approx(s["first_separation_sun_mesh1_s"], abs=1.01e-4)
        assert imp == pytest.approx(s["first_impact_sun_mesh1_s"], abs=1.01e-4)


def test_closed_form_commands_match_reference_columns():
    c = physics.constants()
    conv = pdata.reference_run("conventional")
    ts = pdata.reference_run("tsrbm_dt090")
    t = conv["time"]
    after = t >= c.t0 - 1e-9
    assert np.max(np.abs(conv["T_m"][after] - physics.regen_torque(t[after], 3, v=conv["v"][after]))) < 1e-4
    assert np.max(np.abs(conv["T_m"][~after] - c.T_md)) < 1e-9
    assert np.max(np.abs(conv["T_hyd"] - physics.hydraulic_torque(t, 3, v=conv["v"]))) < 1e-3
    assert np.max(np.abs(ts["T_m"] - physics.tsrbm_torque(ts["time"]))) < 1e-4
    ref_c = pdata.reference_metrics()["profiles"]["tsrbm_dt090"]["cubic_coeffs_c1_c2_c3_c4"]
    ours = physics.reference_cubic()
    for a, b in zip(ours, ref_c):
        assert a == pytest.approx(b, rel=1e-6, abs=1e-9)


def test_static_sun_mesh_force_with_rotor_inertia():
    """Mean F_sn over 0.1-0.2 s = (T_md - J_s dw_s/dt)/(N r_bs) on the reference run (the
    check test_parameters applies to the FMU with N = 3 and 5)."""
    c = physics.constants()
    rec = pdata.reference_run("conventional")
    m = M.window_mask(rec["time"], (0.1, 0.2 - 1e-4))
    acc = np.polyfit(rec["time"][m], rec["w_sun"][m], 1)[0]
    expected = physics.static_sun_mesh_force(4, c.T_md, acc)
    for i in range(1, 5):
        assert np.mean(rec[f"F_s{i}"][m]) == pytest.approx(expected, rel=1e-3)
    # without the inertia term the estimate is 3.7 % high: the correction is needed
    assert physics.static_sun_mesh_force(4, c.T_md) / expected - 1 > 0.03


def test_regen_torque_at_end_of_ramp():
    c = physics.constants()
    F_xF = 0.35 * 1430 * 9.81 * (1.5 + 0.35 * 0.6) / 2.6
    for dist, share in ((1, 0.2), (2, 0.5), (3, 1.0)):
        assert float(physics.regen_torque(0.55, dist)) == pytest.approx(-share * F_xF * 0.289 / 12.1246, rel=1e-4)
    assert c.i_tot == pytest.approx(12.1246, rel=1e-5)
