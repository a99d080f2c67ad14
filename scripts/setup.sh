#!/usr/bin/env bash
# Idempotent machine setup for sizingwb (Debian 12, run as root).
#
#   scripts/setup.sh          apt packages + link the repo into FreeCAD's Mod folder
#   scripts/setup.sh --venv   the same, plus .venv-np2 (PATH python3 + numpy>=2 + pytest)
#                             and .venv-py38 (Python 3.8 + numpy 1.24 + pytest)
#   scripts/setup.sh --venv-np2   .venv-np2 only (the FreeCAD 1.0 root has no Python 3.8)
#
# Every step checks first and does nothing when already done, so `make demo`
# and `make test` can call it on every run. Concurrent runs are serialised
# with flock.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WANT_VENV=0
WANT_VENV38=0
for arg in "$@"; do
    case "$arg" in
        --venv) WANT_VENV=1; WANT_VENV38=1 ;;
        --venv-np2) WANT_VENV=1 ;;
        *) echo "setup.sh: unknown argument $arg" >&2; exit 2 ;;
    esac
done

# One list for this machine and the FreeCAD 1.0 root (scripts/fc1_root.sh).
mapfile -t APT_PACKAGES < <(grep -v '^\s*#' "$REPO/scripts/apt-packages.txt" | tr -s ' \t' '\n' | grep .)
VENV="$REPO/.venv-np2"
VENV38="$REPO/.venv-py38"
SYS_PY=/usr/bin/python3

log() { echo "setup: $*"; }

as_root() {
    if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi
}

# A package whose program is already there counts as installed: Debian 13
# has no calculix-ccx, and scripts/fc1_root.sh puts Debian 12's ccx into
# the FreeCAD 1.0 root instead.
declare -A PROGRAM_OF=([calculix-ccx]=ccx)

is_installed() {
    [ "$(dpkg-query -W -f='${Status}' "$1" 2>/dev/null || true)" = "install ok installed" ] \
        || { [ -n "${PROGRAM_OF[$1]:-}" ] && command -v "${PROGRAM_OF[$1]}" >/dev/null 2>&1; }
}

apt_install_missing() {
    local missing=()
    for pkg in "$@"; do
        is_installed "$pkg" || missing+=("$pkg")
    done
    if [ ${#missing[@]} -eq 0 ]; then
        return 0
    fi
    log "installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    as_root apt-get update
    as_root apt-get install -y "${missing[@]}"
}

# FreeCAD decides its own user data folder (0.20/0.21/1.0 on Linux:
# ~/.local/share/FreeCAD/; 1.1 may add a version folder; FREECAD_USER_HOME
# overrides it). Ask it instead of guessing. `freecadcmd -c` runs the code
# without the banner.
user_mod_dir() {
    local out
    out="$(freecadcmd -c 'import FreeCAD; print("SIZINGWB_UAD=" + FreeCAD.getUserAppDataDir())' </dev/null 2>/dev/null || true)"
    out="$(printf '%s\n' "$out" | sed -n 's/^SIZINGWB_UAD=//p' | tail -n 1)"
    if [ -z "$out" ]; then
        out="$HOME/.local/share/FreeCAD/"
        log "freecadcmd did not report its user data folder; assuming $out" >&2
    fi
    printf '%s\n' "${out%/}/Mod"
}

link_mod() {
    local mod_dir link
    mod_dir="$(user_mod_dir)"
    link="$mod_dir/sizingwb"
    mkdir -p "$mod_dir"
    if [ -L "$link" ]; then
        if [ "$(readlink -f "$link")" = "$(readlink -f "$REPO")" ]; then
            return 0
        fi
        log "re-pointing $link -> $REPO (was $(readlink "$link"))"
        ln -sfn "$REPO" "$link"
    elif [ -e "$link" ]; then
        echo "setup: $link exists and is not a symlink; move it away to link this checkout" >&2
        exit 1
    else
        log "linking $link -> $REPO"
        ln -s "$REPO" "$link"
    fi
}

venv_works() {
    [ -x "$VENV/bin/python" ] && "$VENV/bin/python" - <<'EOF' >/dev/null 2>&1
import numpy, pytest
assert int(numpy.__version__.split(".")[0]) >= 2
EOF
}

build_venv() {
    if venv_works; then
        return 0
    fi
    local py
    py="$(command -v python3 || true)"
    if [ -z "$py" ]; then
        echo "setup: no python3 on PATH for $VENV" >&2
        exit 1
    fi
    # Debian's own python3 needs python3-venv for `-m venv` (pyenv's does not).
    case "$(readlink -f "$py")" in
        /usr/bin/*) apt_install_missing python3-venv ;;
    esac
    log "building $VENV with $py ($("$py" -V 2>&1)): numpy>=2, pytest"
    rm -rf "$VENV"
    "$py" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "numpy>=2" pytest
    venv_works || { echo "setup: $VENV does not work after building it" >&2; exit 1; }
}

# Python 3.8 (the FreeCAD 0.20/0.21 Windows bundles' version): from pyenv,
# or any python3.8 on PATH.
find_py38() {
    local p
    for p in "$(command -v python3.8 2>/dev/null || true)" \
             "$(pyenv which python3.8 2>/dev/null || true)" \
             "$HOME"/.pyenv/versions/3.8*/bin/python3.8; do
        if [ -n "$p" ] && [ -x "$p" ] \
                && "$p" -c 'import sys; assert sys.version_info[:2] == (3, 8)' 2>/dev/null; then
            printf '%s\n' "$p"
            return 0
        fi
    done
    return 1
}

venv38_works() {
    [ -x "$VENV38/bin/python" ] && "$VENV38/bin/python" - <<'EOF' >/dev/null 2>&1
import sys, numpy, pytest
assert sys.version_info[:2] == (3, 8) and numpy.__version__.startswith("1.24.")
EOF
}

build_venv38() {
    if venv38_works; then
        return 0
    fi
    local py
    py="$(find_py38)" || {
        echo "setup: no python3.8 (pyenv or PATH): the py38 stage cannot run" >&2; exit 1; }
    log "building $VENV38 with $py: numpy 1.24, pytest"
    rm -rf "$VENV38"
    "$py" -m venv "$VENV38"
    "$VENV38/bin/python" -m pip install --quiet --disable-pip-version-check "numpy==1.24.*" pytest
    venv38_works || { echo "setup: $VENV38 does not work after building it" >&2; exit 1; }
}

main() {
    apt_install_missing "${APT_PACKAGES[@]}"
    link_mod
    if [ "$WANT_VENV" -eq 1 ]; then
        build_venv
    fi
    if [ "$WANT_VENV38" -eq 1 ]; then
        build_venv38
    fi
}

LOCK="${TMPDIR:-/tmp}/sizingwb-setup.lock"
exec 9>"$LOCK"
flock 9
main
