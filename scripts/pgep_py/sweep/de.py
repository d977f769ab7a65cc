"""The optimiser's population on Dask: scipy's differential evolution of the TS-RBM cubic
(spec §7, §15.7) through dist/PGEP.fmu, each generation evaluated by ``sweep.run_sweep``, the
same task function as the parameter sweeps, on a LocalCluster or a remote scheduler.

Decision variables (Hermite form, ``tsrbm_form = 1``): Δt ∈ [0.03, 0.20] s, u0, u1 ∈ [0, 3].
Objective (§8, §15.7): ``pgep_py.objective.objective``, J = κ1 ĵ_raw/ĵ_ref + κ2
RMS(a_rp)/RMS_ref on fixed windows (κ and windows from src/data), the references from the
Conventional run; a failed run or a candidate whose lash crossing is not reached by the long
window's end − 0.1 s scores J = 10 (the §15.7 guard, as in the crate's ``metrics::objective``).
Default set: the compliant driveline (windows of pgep-compliant.toml), where shaping matters
(§15.8).

    .venv/bin/python -m pgep_py.sweep.de --popsize 4 --maxiter 2 --seed 1   # LocalCluster, 2 workers
    .venv/bin/python -m pgep_py.sweep.de --serial ...                        # same result, one process
    .venv/bin/python -m pgep_py.sweep.de --scheduler tcp://host:8786 ...     # a real cluster

The Rust optimisers (``pgep optimize``, GA and NSGA-II) are faster per evaluation and use all
local cores; this path is for populations spread over machines.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import objective as pobjective
from .. import params as pparams
from . import sweep

#: decision box of §7 / §15.7: Δt [s], u0, u1
BOUNDS = [(0.03, 0.20), (0.0, 3.0), (0.0, 3.0)]
PENALTY = pobjective.PENALTY


def problem(compliant: bool = True) -> dict:
    """Fixed parameters, stop time, windows and metric constants (κ, lash guard) of the
    optimisation set; the windows and κ are those of the set's TOML in src/data."""
    # output grid 1e-5 s: a_rp RMS needs it (a 1e-4 s grid is nearly synchronous with the
    # 85 µs mesh period and under-reads the compliant Conventional a_rp RMS by a third)
    base = {"distribution": 3}
    if compliant:
        base["driveline_compliance"] = True
    consts = pparams.metric_constants(compliant)
    return {"base": base, "stop_time": consts.windows["arp_long"][1],
            "windows": dict(consts.windows), "interval": 1e-5, "consts": consts}


def candidate(x, prob: dict) -> dict:
    """FMU parameters of one decision vector (Δt, u0, u1)."""
    return {**prob["base"], "shaper": 1, "tsrbm_form": 1, "tsrbm_dt": float(x[0]),
            "tsrbm_u0": float(x[1]), "tsrbm_u1": float(x[2])}


def score(row: dict, refs: dict, consts: pparams.MetricConstants | None = None) -> float:
    """J of one sweep row (§8, §15.7): ``objective.objective`` (κ from the TOML, the lash
    guard), and the penalty for a failed run."""
    if row.get("status") != "ok":
        return PENALTY
    return pobjective.objective(row, refs, consts)


def objective(x, fmu, prob: dict, refs: dict) -> float:
    """J of one candidate, one run (the serial form of what :class:`Population` maps)."""
    row = sweep.run_case(str(fmu), 0, candidate(x, prob), prob["stop_time"], prob["interval"],
                         prob["windows"])
    return score(row, refs, prob["consts"])


class Population:
    """A map-like callable for ``differential_evolution(workers=...)``: evaluates a whole
    generation of :func:`objective` with one ``sweep.run_sweep`` call (serial, or on the Dask
    ``client``): the same run_case and score per candidate, batched as one sweep."""

    def __init__(self, fmu, prob: dict, refs: dict, client=None):
        self.fmu, self.prob, self.refs, self.client = fmu, prob, refs, client
        self.evaluations = 0

    def __call__(self, func, xs):   # noqa: ARG002 (func = objective, batched here as a sweep)
        xs = list(xs)
        df = sweep.run_sweep([candidate(x, self.prob) for x in xs], self.fmu,
                             stop_time=self.prob["stop_time"], interval=self.prob["interval"],
                             serial=self.client is None,
                             client=self.client, progress=False, windows=self.prob["windows"])
        self.evaluations += len(xs)
        return [score(r, self.refs, self.prob["consts"]) for r in df.to_dict("records")]


def references(fmu, prob: dict) -> dict:
    """The Conventional run's raw jerk peak and long-window a_rp RMS (the J normalisers)."""
    row = sweep.run_case(str(fmu), 0, {**prob["base"], "shaper": 0}, prob["stop_time"],
                         prob["interval"], prob["windows"])
    if row["status"] != "ok":
        raise RuntimeError(f"the Conventional reference run failed: {row['error']}")
    return {"jerk_peak_raw": row["jerk_peak_raw"], "arp_rms_long": row["arp_rms_long"]}


def optimize(fmu, popsize: int = 4, maxiter: int = 2, seed: int = 1, compliant: bool = True,
             serial: bool = False, scheduler: str | None = None, workers: int = 2) -> dict:
    """Runs the DE; returns x, J, the references, evaluations and wall time."""
    from scipy.optimize import differential_evolution

    prob = problem(compliant)
    refs = references(fmu, prob)
    client = cluster = None
    t0 = time.perf_counter()
    try:
        if not serial:
            from dask.distributed import Client, LocalCluster

            if scheduler is None:
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
                client = Client(cluster)
            else:
                client = Client(scheduler)
        pop = Population(str(Path(fmu).resolve()), prob, refs, client)
        res = differential_evolution(objective, BOUNDS, args=(pop.fmu, prob, refs),
                                     popsize=popsize, maxiter=maxiter, seed=seed, polish=False,
                                     updating="deferred", workers=pop, tol=0.0)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return {"x": [float(v) for v in res.x], "J": float(res.fun), "refs": refs,
            "evaluations": pop.evaluations, "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    from ..paths import DIST_FMU

    ap = argparse.ArgumentParser(prog="python -m pgep_py.sweep.de",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(DIST_FMU))
    ap.add_argument("--popsize", type=int, default=4, help="DE popsize (x 3 members)")
    ap.add_argument("--maxiter", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rigid", action="store_true", help="the paper set instead of §15")
    ap.add_argument("--serial", action="store_true")
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    r = optimize(a.fmu, a.popsize, a.maxiter, a.seed, not a.rigid, a.serial, a.scheduler,
                 a.workers)
    dt, u0, u1 = r["x"]
    print(f"DE optimum: dt = {dt:.4f} s, u0 = {u0:.3f}, u1 = {u1:.3f}, J = {r['J']:.4f} "
          f"({r['evaluations']} evaluations, {r['wall_s']:.1f} s, "
          f"{r['evaluations'] / r['wall_s']:.2f} evaluations/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
