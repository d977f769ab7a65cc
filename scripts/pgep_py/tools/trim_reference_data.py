"""Copy the PGEP reference data and the spec into the repository, trimmed: the documented
way to refresh tests/data, src/data/pgep-*.toml and modelDescription/documentation/*.md.

Usage (from the repository root):
    .venv/bin/python -m pgep_py.tools.trim_reference_data /path/to/shared [--out tests/data] [--gzip]
    PYTHONPATH=scripts python3 -m pgep_py.tools.trim_reference_data ...   # without the venv

`shared` is the folder that holds `reference/` (the independent reference implementation's
output) and `spec/` (the spec's text and TOML parameter sets). Only the Python standard
library is used, so this runs without the project's venv.

What it does
------------
* `reference/metrics.json`, `modes.json`, `compliant_metrics.json`, `compliant_modes.json`
  are copied byte for byte into `--out` (tests/data);
* `spec/pgep-reference.toml`, `spec/pgep-compliant.toml` are copied byte for byte into
  `src/data/` (the one copy: the crate compiles them in, pgep_py.params reads them);
* `spec/model-spec.md`, `spec/fmu-interface.md` are copied byte for byte into
  `modelDescription/documentation/` (the texts the code's `§N` references cite; `pgep pack`
  ships them in the FMU's documentation/ folder).
* The project's own extensions of these files (the spec's §17 and later, the parameter keys
  they add to the TOMLs) stand after an EXTENSION_MARKER line at the end of the repository's
  copy; a refresh copies the shared text and appends that part unchanged.
* The four reference runs are rewritten with a fixed column selection (by header name, in
  the order below); every row is kept (1e-4 s grid) and every value is copied as the
  original text (7 significant digits), so no precision is lost or invented.
* `SOURCES.sha256` (in `--out`) records the SHA-256 of every source file and every written
  file (written files outside `--out` by their path from the repository root).

With `--gzip` the CSVs are written as `.csv.gz`; by default they are plain `.csv`
(the four files total about 8.8 MB).
"""

from __future__ import annotations

import argparse
import csv
import gzip
import hashlib
import os
import shutil
import sys

PAPER_COLUMNS = (
    ["time", "v", "a", "jerk", "jerk_lp10", "a_rp", "T_m", "T_hyd",
     "w_sun", "w_carrier", "w_ring"]
    + [f"delta_s{i}" for i in range(1, 5)]
    + [f"delta_r{i}" for i in range(1, 5)]
    + [f"F_s{i}" for i in range(1, 5)]
    + [f"F_r{i}" for i in range(1, 5)]
    + ["v_ref", "a_rp_planet_rms"]
)
COMPLIANT_COLUMNS = PAPER_COLUMNS + [
    "jerk_lp2", "v_fd", "v_hub", "T_hs", "F_x", "a_rp_binrms", "a_rp_planet_binrms",
]

RUNS = {
    "paper_ecbd_conventional.csv": PAPER_COLUMNS,
    "paper_ecbd_tsrbm_dt090.csv": PAPER_COLUMNS,
    "compliant_ecbd_conventional.csv": COMPLIANT_COLUMNS,
    "compliant_ecbd_tsrbm_dt090.csv": COMPLIANT_COLUMNS,
}
REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
#: (shared sub-folder, file names, destination: None = --out, else a folder of the repository)
COPIES = [
    ("reference", ["metrics.json", "modes.json", "compliant_metrics.json", "compliant_modes.json"],
     None),
    ("spec", ["pgep-reference.toml", "pgep-compliant.toml"], os.path.join("src", "data")),
    ("spec", ["model-spec.md", "fmu-interface.md"], os.path.join("modelDescription", "documentation")),
]


#: the line after which a repository copy holds the project's own extensions (kept on refresh)
EXTENSION_MARKERS = (
    "<!-- project extensions below: not in the shared spec; "
    "`python -m pgep_py.tools.trim_reference_data` keeps them -->",
    "# ---- project extensions below: not in the shared spec; "
    "`python -m pgep_py.tools.trim_reference_data` keeps them",
)


def extensions(path: str) -> str:
    """The project's extension block of a repository copy (from its marker line to the end),
    or "" when the file has none."""
    if not os.path.exists(path):
        return ""
    text = open(path, encoding="utf-8").read()
    for m in EXTENSION_MARKERS:
        i = text.find("\n" + m + "\n")
        if i >= 0:
            return text[i + 1:]
    return ""


def copy_keeping_extensions(src: str, dst: str) -> None:
    """Copies the shared file byte for byte, then re-appends the project's extension block."""
    ext = extensions(dst)
    shutil.copyfile(src, dst)
    if ext:
        with open(dst, "a", encoding="utf-8") as f:
            f.write("\n" + ext)


def sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def trim_csv(src: str, dst: str, columns: list[str], use_gzip: bool) -> tuple[int, int]:
    with open(src, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        missing = [c for c in columns if c not in header]
        if missing:
            raise SystemExit(f"{src}: missing columns {missing}")
        idx = [header.index(c) for c in columns]
        opener = (lambda p: gzip.open(p, "wt", newline="", compresslevel=9)) if use_gzip \
            else (lambda p: open(p, "w", newline=""))
        rows = 0
        with opener(dst) as g:
            w = csv.writer(g, lineterminator="\n")
            w.writerow(columns)
            for row in reader:
                if not row:
                    continue
                if len(row) != len(header):
                    raise SystemExit(f"{src}: row {rows + 2} has {len(row)} fields")
                w.writerow([row[i] for i in idx])
                rows += 1
    return rows, len(header) - len(columns)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m pgep_py.tools.trim_reference_data",
                                 description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("shared", help="path of the shared folder (holds reference/ and spec/)")
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "data"),
                    help="folder of the reference data (default tests/data)")
    ap.add_argument("--gzip", action="store_true", help="write .csv.gz instead of .csv")
    args = ap.parse_args(argv)

    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    sums: list[str] = []

    for sub, names, dest in COPIES:
        folder = out if dest is None else os.path.join(REPO, dest)
        os.makedirs(folder, exist_ok=True)
        for name in names:
            src = os.path.join(args.shared, sub, name)
            dst = os.path.join(folder, name)
            copy_keeping_extensions(src, dst)
            label = name if dest is None else f"{dest}/{name}".replace(os.sep, "/")
            sums.append(f"{sha256(src)}  source:{sub}/{name}")
            sums.append(f"{sha256(dst)}  {label}")
            print(f"copied   {sub}/{name} -> {label if dest else os.path.join(args.out, name)}")

    for name, cols in RUNS.items():
        src = os.path.join(args.shared, "reference", name)
        dst = os.path.join(out, name + (".gz" if args.gzip else ""))
        rows, dropped = trim_csv(src, dst, cols, args.gzip)
        other = dst[:-3] if args.gzip else dst + ".gz"
        if os.path.exists(other):
            os.remove(other)
        sums.append(f"{sha256(src)}  source:reference/{name}")
        sums.append(f"{sha256(dst)}  {os.path.basename(dst)}")
        print(f"trimmed  reference/{name}: {rows} rows, {len(cols)} columns kept, "
              f"{dropped} dropped, {os.path.getsize(dst) / 1e6:.2f} MB")

    with open(os.path.join(out, "SOURCES.sha256"), "w") as f:
        f.write("# sha256 of the shared/ sources and of the files written here "
                "(python -m pgep_py.tools.trim_reference_data)\n")
        f.write("\n".join(sums) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
