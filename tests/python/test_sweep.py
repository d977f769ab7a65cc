"""pgep_py.sweep.sweep: serial and Dask (2-worker LocalCluster on loopback) give identical
tables; a failing case is reported with its parameters and does not stop the sweep."""

from __future__ import annotations

import math

import pytest

from pgep_py.sweep import sweep

pytest.importorskip("dask.distributed")
pd = pytest.importorskip("pandas")

STOP = 0.23     # s: 30 ms past t0, enough for the transition metrics, fast
CASES = sweep.grid_cases({"shaper": [0, 1], "backlash_sun": [3e-5, 5.682e-5], "N": [4, 9]},
                         {"mesh_stiffness_scale": 1.0})


@pytest.fixture(scope="module")
def tables(fmu_path):
    serial = sweep.run_sweep(CASES, fmu_path, STOP, 1e-4, serial=True, progress=False)
    dask = sweep.run_sweep(CASES, fmu_path, STOP, 1e-4, serial=False, workers=2, progress=False)
    return serial, dask


def _comparable(df):
    return df.drop(columns=["wall_s"])


def test_grid_is_the_cartesian_product():
    assert len(CASES) == 8
    assert {(c["shaper"], c["backlash_sun"], c["N"]) for c in CASES} == {
        (s, b, n) for s in (0, 1) for b in (3e-5, 5.682e-5) for n in (4, 9)}


def test_two_workers_give_exactly_the_serial_results(tables):
    serial, dask = tables
    assert list(serial.case) == list(range(len(CASES)))
    pd.testing.assert_frame_equal(_comparable(serial), _comparable(dask), check_exact=True)


def test_failing_case_is_reported_and_the_sweep_goes_on(tables):
    serial, _ = tables
    bad = serial[serial.N == 9]
    good = serial[serial.N == 4]
    assert len(bad) == 4 and (bad.status == "error").all()
    for msg in bad.error:
        assert "N = 9" in msg and "[1, 8]" in msg, msg
    assert (good.status == "ok").all() and (good.error == "").all()
    assert all(math.isfinite(x) and x > 0 for x in good.jerk_peak_raw)
    assert bad.jerk_peak_raw.isna().all()
    # the parameters of each failing row are in the row
    assert set(bad.shaper) == {0, 1} and set(bad.backlash_sun) == {3e-5, 5.682e-5}


def test_shaper_reduces_the_jerk_in_the_table(tables):
    serial, _ = tables
    g = serial[serial.status == "ok"].set_index(["backlash_sun", "shaper"]).jerk_peak_raw
    for b in (3e-5, 5.682e-5):
        assert g[(b, 1)] < g[(b, 0)]


def test_csv_and_parquet_round_trip(tables, tmp_path):
    serial, _ = tables
    csv, pq = sweep.write_table(serial, tmp_path / "sweep")
    back = pd.read_parquet(pq)
    pd.testing.assert_frame_equal(back, serial, check_exact=True)
    assert len(pd.read_csv(csv)) == len(serial)


def test_cli_serial_random_sample(fmu_path, tmp_path, capsys):
    rc = sweep.main(["--fmu", fmu_path, "--serial", "--random", "2", "--range",
                     "backlash_sun=2e-5:1e-4", "--set", "shaper=1", "--seed", "3",
                     "--stop-time", "0.21", "--out", str(tmp_path / "mc"), "--no-progress"])
    assert rc == 0
    df = pd.read_parquet(tmp_path / "mc.parquet")
    assert len(df) == 2 and (df.status == "ok").all() and (df.shaper == 1).all()
    assert df.backlash_sun.between(2e-5, 1e-4).all()
    assert "runs/s" in capsys.readouterr().out
