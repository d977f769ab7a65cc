"""The FMU's standard scenario against the independent reference implementation.

Acceptance as recommended by tests/data/README.md (= shared/reference/README.md):
* fmpy-style band checks (±10 % of the signal's range around a 20-sample min/max envelope of
  the reference) on v, a, the 10 Hz LP jerk (recomputed from our `a`), T_m, T_hyd, w_sun,
  w_carrier over the whole record, and on the gear quantities (mesh deflections and forces,
  a_rp, raw jerk, w_ring, per-planet a_rp) only up to the first sun-mesh backlash impact
  (0.2060 s conventional, 0.2688 s TS-RBM): after it the rattle is not reproducible pointwise;
* metrics recomputed from the 1e-4 s outputs (same definitions as `metrics_from_csv`):
  within 2 % of metrics_from_csv for Conventional; for TS-RBM within 2 % on the converged
  metrics (10 Hz jerk, speed fluctuation, a_rp RMS in the paper window) and 15 % on the
  per-planet long-window RMS. The TS-RBM raw-jerk peak and planet-mean long-window a_rp are
  post-impact rattle quantities of ~10 us impulses: point samples every 1e-4 s alias them
  (spec §16.1, reference README "decimation"), so two implementations' 1e-4 s samples cannot
  be compared; they are compared on the authoritative 1e-5 s grid instead
  (`test_fine_grid_metrics_match_reference`, `metrics_dt1e5`, 2 % / 15 % as recommended).
"""

from __future__ import annotations

import pytest

from pgep_py import fmu as pfmu
from pgep_py import metrics as M

STOP = 0.6
DT = 1e-4
# the reference data were made at rtol 1e-9 (reference README "Solver"); run the FMU alike
RTOL = 1e-9
SCENARIOS = {
    "conventional": {"shaper": 0},
    "tsrbm_dt090": {"shaper": 1, "tsrbm_dt": 0.09},
}
WHOLE_RECORD = ["v", "a", "T_m", "T_hyd", "w_sun", "w_carrier"]
BEFORE_IMPACT = (["a_rp", "jerk", "w_ring", "a_rp_planet_rms"]
                 + pfmu.mesh_outputs(4))
TOL = {
    "conventional": {k: 0.02 for k in M.CORE_KEYS},
    "tsrbm_dt090": {"jerk_peak_filt": 0.02, "speed_fluct_kmh": 0.02, "arp_rms_paper": 0.02,
                    "arp_planet_rms_long": 0.15},
}
# authoritative 1e-5 s grid (metrics_dt1e5): the reference README's acceptance
TOL_FINE = {
    "conventional": {k: 0.02 for k in M.CORE_KEYS},
    "tsrbm_dt090": {"jerk_peak_filt": 0.02, "speed_fluct_kmh": 0.02, "arp_rms_paper": 0.02,
                    "jerk_peak_raw": 0.15, "arp_rms_long": 0.15, "arp_planet_rms_long": 0.05},
}
# arp_planet_rms_long is a long-window a_rp metric of the post-impact rattle: perturbing only
# the step pattern (max_step 0.08..0.1/f_m, or the FMU's 1e-5 s communication stops) moves it
# over 96.7..99.4 m/s² (±1.4 %) around the reference's 96.87, so 5 % (not 2 %) is its bound.


@pytest.fixture(scope="module", params=list(SCENARIOS))
def run(request, sim, reference):
    profile = request.param
    res = sim(SCENARIOS[profile], STOP, DT, pfmu.standard_outputs(4), rtol=RTOL)
    return profile, res, reference[profile]


def test_record_covers_the_scenario(run):
    profile, res, ref = run
    t = res["time"]
    assert t[0] == pytest.approx(0.0)
    assert t[-1] == pytest.approx(STOP, abs=1e-9)
    assert len(t) == len(ref["time"]), f"{len(t)} samples, reference {len(ref['time'])}"


@pytest.mark.parametrize("name", WHOLE_RECORD + ["jerk_lp10"])
def test_band_whole_record(run, name):
    profile, res, ref = run
    if name == "jerk_lp10":
        ours = M.jerk_lowpass(res["time"], res["a"], 10.0)
    else:
        ours = res[name]
    r = M.band_check(res["time"], ours, ref["time"], ref[name], name=f"{profile}/{name}")
    assert r.ok, str(r)


@pytest.mark.parametrize("name", BEFORE_IMPACT)
def test_band_until_first_impact(run, reference, name):
    profile, res, ref = run
    t_imp = reference["metrics"]["sensitivity"][profile]["first_impact_sun_mesh1_s"]
    r = M.band_check(res["time"], res[name], ref["time"], ref[name], window=(0.0, t_imp),
                     name=f"{profile}/{name} [0, {t_imp}]")
    assert r.ok, str(r)


def test_first_sun_mesh_impact_time(run, reference, consts):
    profile, res, ref = run
    s = reference["metrics"]["sensitivity"][profile]
    sep, imp = M.first_sun_impact(res["time"], res["delta_s1"], consts.backlash, consts.t0)
    assert sep == pytest.approx(s["first_separation_sun_mesh1_s"], abs=2.01e-4)
    assert imp == pytest.approx(s["first_impact_sun_mesh1_s"], abs=2.01e-4)


def _assert_metrics(ours, expected, tolerances, label):
    """Every metric of `tolerances` within its relative tolerance of `expected`."""
    rows, bad = [], []
    for k, tol in tolerances.items():
        rel = ours[k] / expected[k] - 1
        rows.append(f"{k:22s} ours {ours[k]:12.6g}  reference {expected[k]:12.6g}  "
                    f"{100 * rel:+7.2f} % (tol {100 * tol:.0f} %)")
        if not abs(rel) <= tol:
            bad.append(k)
    print(f"\n{label}:\n  " + "\n  ".join(rows))
    assert not bad, f"{label}: {bad} outside tolerance\n  " + "\n  ".join(rows)


def test_metrics_match_reference(run, reference):
    profile, res, ref = run
    ours = M.compute_metrics(res, reference["windows"])
    expected = reference["metrics"]["profiles"][profile]["metrics_from_csv"]
    _assert_metrics(ours, expected, TOL[profile], f"{profile} (1e-4 s outputs vs metrics_from_csv)")


@pytest.mark.parametrize("profile", list(SCENARIOS))
def test_fine_grid_metrics_match_reference(sim, reference, profile):
    res = sim(SCENARIOS[profile], STOP, 1e-5, ["a", "jerk", "a_rp", "a_rp_planet_rms", "v", "v_ref"],
              rtol=RTOL)
    ours = M.compute_metrics(res, reference["windows"])
    expected = reference["metrics"]["profiles"][profile]["metrics_dt1e5"]
    _assert_metrics(ours, expected, TOL_FINE[profile], f"{profile} (1e-5 s outputs vs metrics_dt1e5)")


def test_tsrbm_is_continuous_and_conventional_steps(sim):
    conv = sim(SCENARIOS["conventional"], STOP, DT, pfmu.standard_outputs(4))
    ts = sim(SCENARIOS["tsrbm_dt090"], STOP, DT, pfmu.standard_outputs(4))
    import numpy as np
    jump = lambda r: float(np.max(np.abs(np.diff(r["T_m"]))))  # noqa: E731
    assert jump(conv) > 40.0       # 50 -> 0 N.m at t0
    assert jump(ts) < 1.0          # C1 cubic: < 1 N.m per 1e-4 s
