"""Loaders for the reference data copied into tests/data (see tests/data/README.md)."""

from __future__ import annotations

import gzip
import json
from functools import lru_cache
from pathlib import Path

import numpy as np

from .paths import DATA_DIR

#: profile key in metrics.json -> CSV stem
STANDARD_RUNS = {"conventional": "paper_ecbd_conventional", "tsrbm_dt090": "paper_ecbd_tsrbm_dt090"}
COMPLIANT_RUNS = {"conventional": "compliant_ecbd_conventional",
                  "tsrbm_dt090": "compliant_ecbd_tsrbm_dt090"}


def _find(stem: str, data_dir: Path) -> Path:
    for name in (f"{stem}.csv", f"{stem}.csv.gz"):
        p = Path(data_dir) / name
        if p.exists():
            return p
    raise FileNotFoundError(f"{stem}.csv(.gz) not in {data_dir}")


def load_csv(path: str | Path) -> np.ndarray:
    """A reference CSV (header line with column names) as a numpy structured array."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as f:
        names = f.readline().strip().split(",")
        values = np.loadtxt(f, delimiter=",", ndmin=2)
    if values.shape[1] != len(names):
        raise ValueError(f"{path}: {values.shape[1]} values per row, {len(names)} names")
    return np.rec.fromarrays(values.T, names=names)


@lru_cache(maxsize=8)
def reference_run(profile: str, compliant: bool = False, data_dir: str | Path = DATA_DIR) -> np.ndarray:
    runs = COMPLIANT_RUNS if compliant else STANDARD_RUNS
    return load_csv(_find(runs[profile], Path(data_dir)))


@lru_cache(maxsize=4)
def reference_metrics(compliant: bool = False, data_dir: str | Path = DATA_DIR) -> dict:
    name = "compliant_metrics.json" if compliant else "metrics.json"
    with open(Path(data_dir) / name) as f:
        return json.load(f)


def windows_from_json(metrics_json: dict) -> dict:
    w = metrics_json["windows"]
    return {k: tuple(w[k]) for k in ("jerk", "arp", "arp_long", "speed")}
