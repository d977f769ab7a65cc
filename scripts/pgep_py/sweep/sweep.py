"""Parameter sweeps of dist/PGEP.fmu: a grid or a random sample over any FMU parameters, every
metric of ``pgep_py.metrics.compute_metrics`` in one table (CSV and Parquet).

Execution (the same task function in all three modes):

* default: a ``dask.distributed.LocalCluster`` on this machine (``--workers``, default 2,
  one thread each, loopback only, no dashboard), started and stopped by the script;
* ``--scheduler ADDRESS`` (e.g. ``tcp://10.0.0.5:8786``): an existing Dask cluster; the FMU is
  shipped to the workers as bytes (scattered once), the package as a zip and each case's metric
  constants (``params.metric_constants``) with the task, so they need only the Python
  dependencies, not the repository or a shared file system;
* ``--serial``: a plain loop in this process, no Dask.

The command line checks every name and value against the FMU's modelDescription before it
starts (unknown name, wrong type, out of range: a message naming the key and what it allows,
exit code 2). A run that still fails (a cross-field rule of the model, a solver failure)
becomes a row with ``status = "error"`` and the message in ``error``; the sweep goes on and the
command exits 1 when any case failed. ``run_sweep`` (the API) does no up-front check: every
failure is a row. Rows are ordered by ``case`` (the index in the sample), so the table does not
depend on the mode or on the order in which workers finish.

Metric columns carry the CLI's names (`pgep simulate`: ``jerk_peak_lp10``, ``speed_fluct``,
``t_lash``, ``E_regen``, ...). Each case uses the windows and the stop time of its own
parameter set: the compliant set's (``driveline_compliance = true``, spec §15.7, windows to
0.70 s) or the paper set's (to 0.50 s); the stop time is the end of the set's last metric
window unless ``--stop-time`` is given.

Examples::

    .venv/bin/python -m pgep_py.sweep.sweep --grid backlash_sun=3e-5,5.682e-5,1e-4 \\
        --grid mesh_stiffness_scale=0,1 --grid shaper=0,1 --grid v0=11.1,22.2 --out results/sweep
    .venv/bin/python -m pgep_py.sweep.sweep --random 200 --range backlash_sun=2e-5:1.2e-4 --range tsrbm_dt=0.03:0.2 \\
        --set shaper=1 --seed 1 --scheduler tcp://scheduler:8786 --out results/mc
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import os
import sys
import tempfile
import time
from pathlib import Path

from .. import params as pparams
from ..paths import PACKAGE

#: Integer parameters of the FMU (values are passed to fmpy as int)
INTEGER_PARAMS = {"N", "distribution", "shaper", "tsrbm_form", "mesh_harmonics"}
#: outputs recorded for the metrics (the mesh columns of planet 1..N are added per run)
BASE_OUTPUTS = ["v", "a", "jerk", "a_rp", "T_m", "T_hyd", "v_ref", "a_rp_planet_rms", "w_sun"]
#: with driveline_compliance also these, for the compliant set's metrics (§15.4: 2 Hz jerk, the
#: speed fluctuation of the final drive, the hubs and the motor, with the slip correction)
COMPLIANT_OUTPUTS = ["v_fd", "v_hub", "F_x"]


def _value(name: str, text: str):
    if name in INTEGER_PARAMS:
        x = float(text)
        return int(x) if x.is_integer() else x     # a non-integer is refused by validate_cases
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    return float(text)


def grid_cases(grid: dict[str, list], fixed: dict | None = None) -> list[dict]:
    """The Cartesian product of ``grid`` (name -> values), each merged over ``fixed``."""
    names = list(grid)
    cases = []
    for combo in itertools.product(*(grid[n] for n in names)):
        c = dict(fixed or {})
        c.update(zip(names, combo))
        cases.append(c)
    return cases


def random_cases(n: int, ranges: dict[str, tuple], fixed: dict | None = None, seed: int = 0) -> list[dict]:
    """``n`` uniform samples over ``ranges`` (name -> (lo, hi); integers inclusive)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        c = dict(fixed or {})
        for name, (lo, hi) in ranges.items():
            c[name] = int(rng.integers(int(lo), int(hi) + 1)) if name in INTEGER_PARAMS else float(rng.uniform(lo, hi))
        cases.append(c)
    return cases


def _fmu_file(fmu) -> str:
    """A local path for ``fmu``: a path as is; bytes (scattered to a remote worker) are written
    once per worker into the temp directory, named by their SHA-256."""
    if isinstance(fmu, (str, os.PathLike)):
        return str(fmu)
    digest = hashlib.sha256(fmu).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / f"pgep-sweep-{digest}.fmu"
    if not path.is_file():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(fmu)
        os.replace(tmp, path)
    return str(path)


def is_compliant(params: dict) -> bool:
    """Whether a case runs the compliant driveline (FMU parameter driveline_compliance)."""
    v = params.get("driveline_compliance", False)
    return v if isinstance(v, bool) else str(v).lower() in ("1", "true", "1.0")


def case_constants(params: dict) -> pparams.MetricConstants:
    """The metric constants of one case: its set's (the compliant set of src/data when
    ``driveline_compliance`` is on, else the reference set), with the case's FMU parameters
    applied (Δb from backlash_sun, r_w, C_κ, t0, ...)."""
    return pparams.metric_constants(is_compliant(params), fmu_params=params)


def case_stop_time(params: dict) -> float:
    """The stop time of a case: the end of its set's last metric window [s]."""
    return max(hi for _lo, hi in case_constants(params).windows.values())


def validate_cases(cases: list[dict], fmu_path: str | Path) -> None:
    """Checks every name and value of ``cases`` against the FMU's modelDescription before a
    sweep starts; raises ValueError naming the key and what it allows (the near names of an
    unknown one; the type; the range)."""
    import difflib

    from .. import fmu as pfmu

    md = pfmu.model_description(fmu_path)
    variables = {v.name: v for v in md.modelVariables if v.causality in ("parameter", "input")}
    for params in cases:
        for name, value in params.items():
            v = variables.get(name)
            if v is None:
                near = difflib.get_close_matches(name, list(variables), n=4, cutoff=0.5)
                hint = f"; did you mean {', '.join(near)}?" if near else ""
                raise ValueError(f"unknown parameter {name!r}: the FMU has no parameter or input "
                                 f"of that name{hint} (all names: `fmpy info {fmu_path}`)")
            if v.type == "Boolean":
                if not isinstance(value, bool):
                    raise ValueError(f"parameter {name!r} = {value!r}: a Boolean, allowed "
                                     "true or false")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"parameter {name!r} = {value!r}: a number ({v.type}) is expected")
            if v.type in ("Integer", "Enumeration") and float(value) != int(value):
                raise ValueError(f"parameter {name!r} = {value!r}: an integer is expected")
            lo = float(v.min) if v.min is not None else None
            hi = float(v.max) if v.max is not None else None
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                unit = f" {v.unit}" if getattr(v, "unit", None) else ""
                raise ValueError(f"parameter {name!r} = {value!r} is out of range: allowed "
                                 f"[{v.min}, {v.max}]{unit}")


def run_case(fmu, case: int, params: dict, stop_time: float | None, interval: float,
             windows: dict | None = None, consts: pparams.MetricConstants | None = None) -> dict:
    """One simulation and its metrics: a flat row (case, parameters, status, error, wall_s,
    metrics under the CLI's names). ``stop_time``: None = the end of the case's set's last
    metric window; ``windows``: metric windows (default the case's set's, clipped to
    ``stop_time``); ``consts``: the case's metric constants (default :func:`case_constants`,
    which reads src/data: a remote worker gets them from the client). Never raises: a failure
    is a row with status "error"."""
    t_start = time.perf_counter()
    row = {"case": case, **params, "status": "ok", "error": ""}
    if stop_time is None:
        stop_time = case_stop_time(params)
    messages: list[str] = []
    try:
        from .. import fmu as pfmu
        from .. import metrics as pmetrics

        from fmpy import simulate_fmu

        path = _fmu_file(fmu)
        n = int(params.get("N", 4))
        names = pfmu.variable_names(path)
        unknown = sorted(set(params) - names)
        if unknown:
            raise KeyError(f"the FMU has no parameter(s) {unknown}")
        outputs = BASE_OUTPUTS + (COMPLIANT_OUTPUTS if is_compliant(params) else []) \
            + [f"delta_s{i}" for i in range(1, max(1, min(n, 8)) + 1)]
        outputs = [o for o in outputs if o in names]

        def logger(_env, _name, status, _category, message):
            if status >= 3:     # fmi2Error, fmi2Fatal: keep the FMU's own message for the row
                messages.append(message.decode(errors="replace") if isinstance(message, bytes) else str(message))

        try:
            res = simulate_fmu(path, fmi_type="CoSimulation", start_time=0.0, stop_time=stop_time,
                               output_interval=interval, start_values=dict(params),
                               output=outputs, logger=logger)
        except Exception as e:
            if messages:
                raise RuntimeError("; ".join(messages)) from e
            raise
        consts = consts or case_constants(params)
        windows = {k: (lo, min(hi, stop_time))
                   for k, (lo, hi) in (windows or consts.windows).items()}
        m = pmetrics.cli_metrics(pmetrics.compute_metrics(res, windows=windows, n_planets=n,
                                                          consts=consts))
        for k, v in m.items():
            row[k] = float("nan") if v is None else float(v)
    except Exception as e:  # noqa: BLE001 (every failure becomes a row)
        row["status"] = "error"
        row["error"] = f"{type(e).__name__}: {e}"
    row["wall_s"] = time.perf_counter() - t_start
    return row


def _bar(total: int, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, desc="sweep", unit="run", disable=not enabled, dynamic_ncols=True,
                mininterval=0.5)


def _stop(stop_time: float | None, params: dict) -> float:
    """``stop_time``, or the case's own (computed here, on the client, from src/data)."""
    return case_stop_time(params) if stop_time is None else stop_time


def run_sweep(cases: list[dict], fmu_path: str | Path, stop_time: float | None = None,
              interval: float = 1e-5, serial: bool = False, scheduler: str | None = None,
              workers: int = 2, progress: bool = True, windows: dict | None = None,
              client=None):
    """Runs every case; returns a pandas DataFrame ordered by ``case``. ``stop_time``: None =
    each case's set's (:func:`case_stop_time`).

    ``serial``: in-process loop. Otherwise Dask: ``client`` = an open
    ``dask.distributed.Client`` (kept open, e.g. across an optimiser's generations), else
    ``scheduler`` = an address of a running scheduler, or None for a LocalCluster of
    ``workers`` single-threaded worker processes (started and stopped here)."""
    import pandas as pd

    rows = []
    if serial:
        with _bar(len(cases), progress) as bar:
            for i, p in enumerate(cases):
                rows.append(run_case(str(fmu_path), i, p, _stop(stop_time, p), interval,
                                     windows, case_constants(p)))
                bar.update(1)
    else:
        from dask.distributed import Client, LocalCluster, as_completed

        cluster, own = None, client is None
        if own and scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
        elif own:
            client = Client(scheduler)
        try:
            # the workers import pgep_py: ship it when the scheduler is remote (a LocalCluster
            # runs this venv's interpreter, which finds scripts/ through the .pth file)
            if scheduler is not None:
                client.upload_file(str(_zip_package()))
                fmu = client.scatter(Path(fmu_path).read_bytes(), broadcast=True)
            else:
                fmu = str(Path(fmu_path).resolve())
            futures = [client.submit(run_case, fmu, i, p, _stop(stop_time, p), interval, windows,
                                     case_constants(p), pure=False)
                       for i, p in enumerate(cases)]
            with _bar(len(cases), progress) as bar:
                for fut in as_completed(futures):
                    rows.append(fut.result())
                    bar.update(1)
        finally:
            if own:
                client.close()
            if cluster is not None:
                cluster.close()
    df = pd.DataFrame(rows).sort_values("case", kind="stable").reset_index(drop=True)
    return df


def _zip_package() -> Path:
    """pgep_py (every .py file, subpackages included) as a zip for ``client.upload_file``."""
    import zipfile
    out = Path(tempfile.gettempdir()) / "pgep_py.zip"
    with zipfile.ZipFile(out, "w") as z:
        for f in sorted(PACKAGE.rglob("*.py")):
            z.write(f, f"pgep_py/{f.relative_to(PACKAGE).as_posix()}")
    return out


def write_table(df, out: str | Path) -> tuple[Path, Path]:
    """Writes ``out``.csv and ``out``.parquet (pyarrow); returns both paths."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    csv, pq = out.with_suffix(".csv"), out.with_suffix(".parquet")
    df.to_csv(csv, index=False)
    df.to_parquet(pq, index=False)
    return csv, pq


#: the output-grid comparison (`--compare-grids`): the Conventional standard scenario of each
#: set, the metrics compared, the two output intervals [s]
GRID_CASES = (("paper set", {}), ("compliant set", {"driveline_compliance": True}))
GRID_METRICS = ("jerk_peak_raw", "jerk_peak_lp10", "arp_rms_paper", "arp_rms_long",
                "speed_fluct", "E_regen")
GRIDS = (1e-5, 1e-4)


def compare_grids_md(fmu_path, command: str) -> str:
    """README's output-grid table (scripts/results/output-grid.md), headed by ``command``: every
    GRID_METRICS of the GRID_CASES runs (serial) on both GRIDS, and the coarse grid's change."""
    runs = {h: run_sweep([c for _, c in GRID_CASES], fmu_path, None, h, serial=True,
                         progress=False) for h in GRIDS}
    fine, coarse = (f"{h:.0e}".replace("e-0", "e-") for h in GRIDS)
    out = [f"Command: `{command}` (the Conventional standard scenario of both sets, each to the "
           f"end of its set's last metric window; metrics of `scripts/pgep_py/metrics.py` on "
           f"the output samples). Change of the {coarse} s grid against the {fine} s grid, on "
           "which the metrics are authoritative.", "",
           f"| set | metric | {fine} s grid | {coarse} s grid | change |", "|---|---|---|---|---|"]
    for i, (name, _) in enumerate(GRID_CASES):
        for m in GRID_METRICS:
            a, b = (float(runs[h][m].iloc[i]) for h in GRIDS)
            ch = f"{100 * (b - a) / a:+.1f} %".replace("-", "−") if a else "–"
            out.append(f"| {name} | {m} | {a:.4g} | {b:.4g} | {ch} |")
    return "\n".join(out) + "\n"


def _kv(items, conv):
    d = {}
    for it in items or []:
        name, _, val = it.partition("=")
        if not val:
            raise ValueError(f"expected NAME=VALUE, got {it!r}")
        try:
            d[name.strip()] = conv(name.strip(), val)
        except ValueError as e:
            raise ValueError(f"{name.strip()}: cannot read {val!r} ({e})") from None
    return d


def _range(name: str, text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    if not sep:
        raise ValueError("expected LO:HI")
    return float(lo), float(hi)


def main(argv=None) -> int:
    from ..paths import DIST_FMU

    ap = argparse.ArgumentParser(prog="python -m pgep_py.sweep.sweep",
                                 description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=str(DIST_FMU), help="FMU file (default dist/PGEP.fmu)")
    ap.add_argument("--grid", action="append", metavar="NAME=V1,V2,...",
                    help="grid axis (repeat); the cases are the Cartesian product")
    ap.add_argument("--random", type=int, metavar="N", help="N random cases over --range instead of a grid")
    ap.add_argument("--range", action="append", metavar="NAME=LO:HI", help="range of a random axis (repeat)")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE", help="fixed parameter of every case")
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument("--stop-time", type=float, default=None,
                    help="stop time [s] of every case (default: the end of the last metric "
                         "window of the case's set, 0.5 s paper set, 0.7 s compliant set)")
    ap.add_argument("--interval", type=float, default=1e-5,
                    help="output interval [s] (default 1e-5, the grid on which the metrics are "
                         "authoritative; 1e-4 for quick screening: it aliases the a_rp RMS and "
                         "the raw jerk peak, see --compare-grids)")
    ap.add_argument("--compare-grids", metavar="PATH",
                    help="instead of a sweep: run the Conventional standard scenario of both "
                         "sets on the 1e-5 s and the 1e-4 s output grid (serial) and write the "
                         "metrics of both to PATH (README's table)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--serial", action="store_true", help="run in this process, no Dask")
    mode.add_argument("--scheduler", metavar="ADDRESS", help="address of a running Dask scheduler")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    ap.add_argument("--out", default="results/sweep", help="output prefix: PREFIX.csv and PREFIX.parquet")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    if a.compare_grids:
        args = argv if argv is not None else sys.argv[1:]
        text = compare_grids_md(a.fmu, "python -m pgep_py.sweep " + " ".join(args))
        Path(a.compare_grids).write_text(text)
        print(text, end="")
        return 0

    try:
        fixed = _kv(a.set, _value)
        if a.random:
            ranges = _kv(a.range, _range)
            cases = random_cases(a.random, ranges, fixed, a.seed)
        else:
            grid = _kv(a.grid, lambda n, v: [_value(n, x) for x in v.split(",")])
            cases = grid_cases(grid, fixed) if grid else [fixed]
        if not Path(a.fmu).is_file():
            raise ValueError(f"FMU {a.fmu} does not exist (run scripts/build-fmu)")
        validate_cases(cases, a.fmu)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t = time.perf_counter()
    df = run_sweep(cases, a.fmu, a.stop_time, a.interval, a.serial, a.scheduler, a.workers,
                   not a.no_progress)
    wall = time.perf_counter() - t
    csv, pq = write_table(df, a.out)
    bad = df[df.status != "ok"]
    mode_s = "serial" if a.serial else (a.scheduler or f"LocalCluster({a.workers})")
    print(f"{len(df)} runs in {wall:.1f} s ({len(df) / wall:.2f} runs/s, {mode_s}); "
          f"{len(bad)} failed; wrote {csv} and {pq}")
    for _, r in bad.iterrows():
        params = {k: r[k] for k in cases[int(r.case)]}
        print(f"  case {r.case} {params}: {r.error}", file=sys.stderr)
    if len(bad):
        print(f"error: {len(bad)} of {len(df)} cases failed (status = error in {csv})",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
