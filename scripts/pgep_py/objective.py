"""The objective J of spec §8 / §15.7, once in Python: the same keys, κ and lash guard as the
crate's ``metrics::objective`` (src/metrics.rs).

    J = κ1 ĵ_raw / ĵ_ref + κ2 RMS(a_rp) / RMS_ref      (long a_rp window, fixed windows)

with the Conventional run as the reference, and the explicit anti-gaming guard of §15.7:
J = 10 when the lash crossing (every sun mesh in coast-flank contact) is not reached by the end
of the long a_rp window minus 0.1 s (or never). κ1, κ2 and the window come from the parameter
set (``params.metric_constants``), not from constants here.

Metric dictionaries may use the Rust names (``t_lash``, the JSON of ``pgep simulate
--metrics-json``) or the Python names (``t_lash_crossed_s``, ``metrics.compute_metrics``).
"""

from __future__ import annotations

import math

from . import params as _params

#: J of a failed run or a candidate that misses the lash guard (§15.7)
PENALTY = 10.0
#: the lash crossing must happen this long before the end of the long a_rp window [s] (§15.7)
LASH_GUARD_MARGIN_S = 0.1
#: the two metrics J normalises (keys in both languages)
KEYS = ("jerk_peak_raw", "arp_rms_long")


def _number(x) -> float:
    return float("nan") if x is None else float(x)


def t_lash(m: dict) -> float:
    """The lash-crossing time of a metric dict (Rust ``t_lash`` or Python ``t_lash_crossed_s``),
    NaN when it never happened."""
    return _number(m["t_lash"] if "t_lash" in m else m.get("t_lash_crossed_s"))


def lash_guard(consts: _params.MetricConstants | None = None) -> float:
    """The latest admissible lash crossing [s]: long a_rp window end − 0.1 s (§15.7)."""
    c = consts or _params.metric_constants()
    return c.windows["arp_long"][1] - LASH_GUARD_MARGIN_S


def objective(m: dict, reference: dict, consts: _params.MetricConstants | None = None) -> float:
    """J of the metrics ``m`` against the Conventional ``reference`` (both dicts with
    jerk_peak_raw, arp_rms_long and t_lash / t_lash_crossed_s). ``consts``: κ1, κ2 and the
    windows (default: the reference set of src/data). Like the crate, a lash crossing that is
    missing (NaN/None) or later than the guard gives PENALTY; so does a non-finite metric."""
    c = consts or _params.metric_constants()
    tl = t_lash(m)
    if not (tl <= lash_guard(c)):          # NaN compares false, as `!(t_lash <= guard)` in Rust
        return PENALTY
    jerk, arp = (_number(m.get(k)) for k in KEYS)
    if not (math.isfinite(jerk) and math.isfinite(arp)):
        return PENALTY
    return c.kappa_jerk * jerk / reference["jerk_peak_raw"] + c.kappa_arp * arp / reference["arp_rms_long"]
