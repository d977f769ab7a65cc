# shellcheck shell=bash
# Sourced by scripts/test and scripts/demo: make sure .venv exists and matches
# requirements.txt. Reuses an existing venv; reinstalls when requirements.txt changed
# (its SHA-256 is kept in .venv/.requirements.sha256). Expects the cwd to be the repo root.
# Also (re)writes .venv/.../site-packages/pgep_py.pth, one line with the absolute path of
# scripts/, so the venv imports the package scripts/pgep_py from anywhere: every Python tool
# runs as `.venv/bin/python -m pgep_py.<sub>.<tool> --help` (no install step, nothing to
# rebuild when a file changes; rewritten on every call, so a moved clone heals itself).
#   PYTHON=python3.11 scripts/test   chooses the interpreter for a new venv.
#   source scripts/_venv.sh && pgep_venv   sets up the venv by hand (e.g. on a fresh clone).

pgep_venv() {
    local py="${PYTHON:-python3}"
    local venv=".venv"
    local stamp="$venv/.requirements.sha256"
    local want
    want="$(sha256sum requirements.txt | cut -d' ' -f1)"

    if [[ -x "$venv/bin/python" ]] && ! "$venv/bin/python" -c 'import sys' >/dev/null 2>&1; then
        echo "==> .venv is broken (its interpreter does not run): recreating it"
        rm -rf "$venv"
    fi
    if [[ ! -x "$venv/bin/python" ]]; then
        if ! command -v "$py" >/dev/null 2>&1; then
            echo "error: $py not found (set PYTHON=/path/to/python3.11)" >&2
            return 1
        fi
        echo "==> creating .venv with $("$py" --version 2>&1) ($(command -v "$py"))"
        "$py" -m venv "$venv"
    fi
    if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
        echo "==> installing requirements.txt into .venv (quiet)"
        "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
            --no-input -r requirements.txt
        echo "$want" > "$stamp"
    else
        echo "==> .venv is up to date with requirements.txt"
    fi
    local site
    site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
    printf '%s\n' "$(pwd -P)/scripts" > "$site/pgep_py.pth"
}
