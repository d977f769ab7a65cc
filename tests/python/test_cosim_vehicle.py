"""pgep_py.cosim.vehicle: PGEP.fmu coupled at the wheels (vehicle_coupling: v_body in,
T_wheel_coupling and T_hyd_body out) to an outside vehicle body and an outside driver.

The outside body's motion matches the FMU's internal-vehicle run: v and a within 1 %, the
10 Hz low-pass jerk peak within 5 %, at communication steps 1e-4 s and 1e-3 s, on the compliant
set (coupling through the tyre, the realistic case) and on the rigid paper set (coupling
through the output shaft; its raw a carries the 174 Hz shaft mode and the mesh-frequency
ringing, which needs 1e-5 s). The error grows with the step at the order of the scheme, and the
coupling goes unstable near the explicit-coupling limit 2/ω of the coupling element."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pgep_py.cosim import driver as cosim_driver
from pgep_py.cosim import vehicle as cv

STEPS = (1e-4, 1e-3, 1e-2)


@pytest.fixture(scope="module")
def reference(fmu_path):
    return cv.cosimulate(fmu_path, 1e-4, 0.7, compliant=True, outside=False)


@pytest.fixture(scope="module")
def table(fmu_path, reference):
    return cosim_driver.error_table(
        lambda h, der: cv.cosimulate(fmu_path, h, 0.7, compliant=True, output_derivatives=der),
        reference, STEPS, errors_fn=cv.errors,
        title="compliant set, coupled vs internal, flag = output derivatives")


@pytest.mark.parametrize("h", [1e-4, 1e-3])
def test_coupled_run_matches_the_internal_vehicle_run(table, h, record_property):
    e = table[(True, h)]
    record_property(f"errors_h{h:g}", e)
    assert e["v"] < 0.01 and e["a"] < 0.01 and e["jerk10"] < 0.05, e


def test_error_grows_with_the_step_at_the_order_of_the_scheme(table):
    """Torques extrapolated to first order (output derivatives): a second-order error; held
    torques: first order. Ratios per decade of step: ~100 and ~10."""
    for der, order in ((True, 2), (False, 1)):
        a = [table[(der, h)]["a"] for h in STEPS]
        assert a[0] < a[1] < a[2], a
        for lo, hi in zip(a, a[1:]):
            assert 10 ** (order - 0.3) < hi / lo < 10 ** (order + 0.3), (der, a)
    # output derivatives measurably help the coupled accuracy (here > 10x at 1e-3 s)
    assert table[(True, 1e-3)]["a"] * 10 < table[(False, 1e-3)]["a"]


def test_coupled_run_is_the_internal_physics(fmu_path, reference):
    """The FMU's own outputs in the coupled run (tyre force, hydraulic torque on the body,
    final-drive speed, a_rp) follow the internal run too: the coupling moves only the body."""
    c = cv.cosimulate(fmu_path, 1e-4, 0.7, compliant=True)
    for name in ("T_wheel_coupling", "T_hyd_body", "v_fd"):
        err = np.max(np.abs(c[name] - reference[name])) / np.max(np.abs(reference[name]))
        assert err < 1e-3, (name, err)
    # the MD stage drives the body: the tyre pushes it forward at t = 0
    assert c["T_wheel_coupling"][0] > 0


def test_rigid_set_coupling_through_the_output_shaft(fmu_path):
    """On the paper set the coupling element is the stiff output shaft (174 Hz, with direct
    feedthrough through c_w): v and the 10 Hz jerk hold at 1e-4 s and 1e-3 s; the raw a
    (dominated by the shaft and mesh ringing) within 1 % needs 1e-5 s."""
    ref = cv.cosimulate(fmu_path, 1e-5, 0.6, compliant=False, outside=False)
    for h in (1e-4, 1e-3):
        e = cv.errors(cv.cosimulate(fmu_path, h, 0.6, compliant=False,
                                    output_derivatives=False), ref, window=(0.2, 0.5))
        print(f"rigid set, h = {h:g}: {e}")
        assert e["v"] < 0.01 and e["jerk10"] < 0.05, (h, e)
    e = cv.errors(cv.cosimulate(fmu_path, 1e-5, 0.6, compliant=False), ref, window=(0.2, 0.5))
    assert e["v"] < 0.01 and e["a"] < 0.01 and e["jerk10"] < 0.05, e


@pytest.mark.parametrize("compliant, stable, unstable", [(True, 0.05, 0.1), (False, 5e-3, 1e-2)])
def test_stability_limit_is_the_explicit_coupling_limit(fmu_path, compliant, stable, unstable):
    """Explicit coupling of the outside body J_b to a spring k is stable for h < 2/ω,
    ω = √(k/J_b): the tyre carcass (C_κ/σ) r_w² = 6.0e4 N·m/rad on J_veh = 121.76 kg·m² gives
    0.090 s; the output shaft i0² k_w = 1.11e7 N·m/rad on J_v = 124.2 kg·m² gives 6.7 ms."""
    k, j = ((2 * 9.0e4 / 0.25 * 0.289 ** 2, 124.2 - 0.15 - 2.3) if compliant
            else (4.3 ** 2 * 6.0e5, 124.2))
    limit = 2 / math.sqrt(k / j)
    assert stable < limit < unstable
    last, res = cv.stability_limit(fmu_path, compliant, steps=(stable, unstable), stop_time=1.4)
    print(f"compliant={compliant}: 2/omega = {limit:.3g} s, {res}")
    assert last == stable, res


def test_coupling_input_really_drives_the_body(fmu_path):
    """Switched on but held at its start value (80 km/h): the body speed stays at 80 km/h
    while the driveline brakes, so the tyre force keeps growing (a brake-on-a-dyno test)."""
    from fmpy import simulate_fmu

    r = simulate_fmu(fmu_path, stop_time=0.6, output_interval=1e-3,
                     start_values={"vehicle_coupling": True, "driveline_compliance": True},
                     output=["v", "T_wheel_coupling", "v_fd"])
    assert np.all(np.abs(r["v"] - 80 / 3.6) < 1e-9)
    assert r["T_wheel_coupling"][-1] < -500.0      # regenerative braking against the dyno
