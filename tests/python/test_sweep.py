"""pgep_py.sweep.sweep: serial and Dask (2-worker LocalCluster on loopback) give identical
tables; a failing case is reported with its parameters and does not stop the sweep."""

from __future__ import annotations

import math

import pytest

from pgep_py.sweep import sweep

pytest.importorskip("dask.distributed", reason="extras not installed (requirements-extras.txt: PGEP_EXTRAS=1 pgep_venv; scripts/test installs them)")
pd = pytest.importorskip("pandas", reason="extras not installed (requirements-extras.txt: PGEP_EXTRAS=1 pgep_venv; scripts/test installs them)")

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


# ---------------------------------------------------------------- issue 15 item 4
def _main(fmu_path, tmp_path, *args):
    return sweep.main(["--fmu", fmu_path, "--serial", "--no-progress",
                       "--out", str(tmp_path / "t"), *args])


@pytest.mark.parametrize("args, words", [
    (["--grid", "shapr=0,1"], ["'shapr'", "shaper"]),            # unknown name, near names
    (["--grid", "N=3,9"], ["'N' = 9", "[1, 8]"]),                 # out of range: all checked first
    (["--grid", "N=3.5"], ["'N' = 3.5", "integer"]),              # not an integer
    (["--set", "shaper=abc"], ["shaper", "'abc'"]),               # not a number
    (["--set", "driveline_compliance=1"], ["driveline_compliance", "true or false"]),
])
def test_cli_validates_every_name_and_value_before_it_starts(fmu_path, tmp_path, capsys, args, words):
    rc = _main(fmu_path, tmp_path, *args)
    err = capsys.readouterr().err
    assert rc == 2, err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "t.csv").exists()          # nothing ran


def test_cli_exits_nonzero_when_a_case_failed(fmu_path, tmp_path, capsys):
    # every name and value in range; the model's cross-field rule refuses the pair
    # (regen_fade_low 18 km/h above regen_fade_high 10 km/h)
    rc = _main(fmu_path, tmp_path, "--grid", "shaper=0,1", "--set", "regen_fade_low=5",
               "--stop-time", "0.21")
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "2 of 2 cases failed" in err
    assert (tmp_path / "t.csv").exists()              # the table of errors is still written


@pytest.fixture(scope="module")
def set_rows(fmu_path):
    """The Conventional run of each set with the default (per-set) windows and stop time."""
    return sweep.run_sweep([{}, {"driveline_compliance": True}], fmu_path, serial=True,
                           progress=False)


def test_metric_columns_carry_the_cli_names(set_rows):
    cols = set(set_rows.columns)
    assert {"jerk_peak_raw", "jerk_peak_lp10", "jerk_peak_lp2", "arp_rms_paper", "arp_rms_long",
            "arp_planet_rms_paper", "arp_planet_rms_long", "speed_fluct", "speed_dev_max",
            "speed_fluct_fd", "speed_fluct_hub", "speed_fluct_motor", "acc_min", "t_Tm_zero",
            "t_lash", "E_regen"} <= cols
    # no duplicate or differently named copies
    assert not cols & {"jerk_peak_filt", "speed_fluct_kmh", "speed_fluct_v_kmh", "E_regen_kJ",
                       "t_lash_crossed_s", "t_Tm_zero_s", "speed_fluct_v_fd_kmh"}


def test_each_case_uses_its_sets_windows_and_stop_time(set_rows):
    """Against `pgep simulate` at rtol 1e-9 (scripts/results/standard_scenario.json): the FMU's
    default rtol 1e-8 agrees to 2 % on the converged metrics (the compliant set's a_rp too)."""
    from pgep_py.tools import readme_results as R
    sc = R.load_scenarios()
    paper, compliant = set_rows.iloc[0], set_rows.iloc[1]
    assert (set_rows.status == "ok").all(), list(set_rows.error)
    for row, set_name in ((paper, "paper"), (compliant, "compliant")):
        cli = R.scenario(sc, set_name, "conventional")["metrics"]
        assert row.E_regen == pytest.approx(cli["e_regen_kj"], rel=0.02), set_name
        assert row.jerk_peak_lp10 == pytest.approx(cli["jerk_peak_filt"], rel=0.02), set_name
        assert row.t_lash == pytest.approx(cli["t_lash"], abs=1e-3), set_name
    # the compliant set's long window (to 0.70 s) and its 0.7 s stop: 71.45 m/s² and 23.9 kJ
    # (with the paper set's windows and 0.6 s: 92.2 and 10.2)
    cli = R.scenario(sc, "compliant", "conventional")["metrics"]
    assert compliant.arp_rms_long == pytest.approx(cli["arp_rms_long"], rel=0.02)
    for name, field in (("jerk_peak_lp2", "jerk_peak_lp2"), ("speed_fluct_fd", "speed_fluct_fd_kmh"),
                        ("speed_fluct_hub", "speed_fluct_hub_kmh")):
        assert compliant[name] == pytest.approx(cli[field], rel=0.02), name
    assert compliant.E_regen == pytest.approx(23.9, rel=0.01)
    assert sweep.case_stop_time({"driveline_compliance": True}) == pytest.approx(0.7)
    assert sweep.case_stop_time({}) == pytest.approx(0.5)


def test_output_grid_file_is_a_rerun(fmu_path):
    """scripts/results/output-grid.md (README's output-grid table, `--compare-grids`) is what the
    command writes now: the same runs give the same table."""
    from pgep_py.paths import REPO

    text = (REPO / "scripts" / "results" / "output-grid.md").read_text()
    command = text.split("`")[1]
    assert command == "python -m pgep_py.sweep --compare-grids scripts/results/output-grid.md"
    assert sweep.compare_grids_md(fmu_path, command) == text
