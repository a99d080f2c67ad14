#!/usr/bin/env bash
# Runs the test stages of `make test` (after scripts/setup.sh --venv):
#
#   lint       pyflakes over sizingwb tests bench scripts InitGui.py Init.py
#   core       tests/core under Debian's /usr/bin/python3 (numpy 1.24)
#   core-np2   tests/core under .venv-np2 (numpy 2.x, no FreeCAD)
#   py38       every file byte-compiled by Python 3.8, its standard-library
#              names checked (scripts/check_py38.py), then tests/core under
#              .venv-py38 (Python 3.8, numpy 1.24)
#   freecad    tests/cad tests/freecad tests/app tests/gui under /usr/bin/python3
#   fc1        lint, core and freecad again on FreeCAD 1.0 (Debian 13 root,
#              Python 3.13, numpy 2, OCCT 7.8; scripts/fc1_root.sh builds it
#              once, under /var/cache/sizingwb/trixie)
#
# Usage: scripts/run_tests.sh [STAGE...]
#   default: all of them, in that order (`make test`);
#   `quick`: every stage but fc1 (`make test-quick`).
# fc1 runs beside the other stages (SIZINGWB_SERIAL=1: after them).
# Every stage runs even after one fails; the exit code is 1 if any failed.
# pytest's exit code 5 (no tests collected) passes for a stage whose folders
# have no tests yet, but a run in which no stage ran a test fails.
# SIZINGWB_JUNIT_DIR keeps the JUnit reports there (the fc1 stage reads the
# reports of the run inside the root that way).
set -uo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"

SYS_PY=/usr/bin/python3
NP2_PY="$REPO/.venv-np2/bin/python"
PY38_PY="$REPO/.venv-py38/bin/python"
LINT_PATHS=(sizingwb tests bench scripts InitGui.py Init.py)
FREECAD_DIRS=(tests/cad tests/freecad tests/app tests/gui)
ALL_STAGES=(lint core core-np2 py38 freecad fc1)
QUICK_STAGES=(lint core core-np2 py38 freecad)

STAGES=("$@")
[ ${#STAGES[@]} -eq 0 ] && STAGES=("${ALL_STAGES[@]}")
[ "${STAGES[*]}" = quick ] && STAGES=("${QUICK_STAGES[@]}")

declare -a SUMMARY=()
FAILED=0
RAN_TESTS=0
CURRENT_STAGE=none
if [ -n "${SIZINGWB_JUNIT_DIR:-}" ]; then
    JUNIT_DIR="$SIZINGWB_JUNIT_DIR"
    rm -rf "$JUNIT_DIR"
    mkdir -p "$JUNIT_DIR"
else
    JUNIT_DIR="$(mktemp -d "${TMPDIR:-/tmp}/sizingwb-junit.XXXXXX")"
    trap 'rm -rf "$JUNIT_DIR"' EXIT
fi
# Reports of this machine's stages go to native/, the root's to fc1/; each
# folder's `label` names its FreeCAD for the closing lines.
mkdir -p "$JUNIT_DIR/native"
"$SYS_PY" - > "$JUNIT_DIR/native/label" 2>/dev/null <<'PY' || echo "this machine" > "$JUNIT_DIR/native/label"
import platform, sys
sys.path.append("/usr/lib/freecad-python3/lib")
import FreeCAD
name = dict(l.split("=", 1) for l in open("/etc/os-release").read().split("\n") if "=" in l)
print("FreeCAD %s (%s, Python %s)" % (".".join(FreeCAD.Version()[:3]),
      name.get("PRETTY_NAME", "?").strip('"'), platform.python_version()))
PY

existing() {
    local p
    for p in "$@"; do [ -e "$p" ] && printf '%s\n' "$p"; done
}

# Python files under the lint paths, leaving out hidden folders (.venv, ...).
lint_files() {
    local p
    for p in $(existing "${LINT_PATHS[@]}"); do
        find "$p" -name '.*' -prune -o -name __pycache__ -prune -o -name '*.py' -type f -print
    done | sort
}

stage_lint() {
    mapfile -t files < <(lint_files)
    echo "pyflakes: ${#files[@]} files"
    [ ${#files[@]} -eq 0 ] && return 0
    "$SYS_PY" -m pyflakes "${files[@]}"
}

# run_pytest PYTHON DIR...: pytest on the folders that exist; exit 5 -> 0.
run_pytest() {
    local py="$1"; shift
    mapfile -t dirs < <(existing "$@")
    if [ ${#dirs[@]} -eq 0 ]; then
        echo "no test folders among: $*"
        return 0
    fi
    "$py" -m pytest --junitxml="$JUNIT_DIR/native/$CURRENT_STAGE.xml" "${dirs[@]}"
    local rc=$?
    if [ $rc -eq 5 ]; then
        echo "no tests collected in ${dirs[*]} (yet): not a failure"
        return 0
    fi
    [ $rc -eq 0 ] && RAN_TESTS=1
    return $rc
}

stage_core() { run_pytest "$SYS_PY" tests/core; }

stage_core-np2() {
    if [ ! -x "$NP2_PY" ]; then
        echo "missing $NP2_PY: run scripts/setup.sh --venv" >&2
        return 1
    fi
    "$NP2_PY" -c 'import numpy; print("numpy", numpy.__version__)'
    run_pytest "$NP2_PY" tests/core
}

stage_py38() {
    if [ ! -x "$PY38_PY" ]; then
        echo "missing $PY38_PY: run scripts/setup.sh --venv" >&2
        return 1
    fi
    "$PY38_PY" scripts/check_py38.py "${LINT_PATHS[@]}" || return 1
    run_pytest "$PY38_PY" tests/core
}

stage_freecad() { run_pytest "$SYS_PY" "${FREECAD_DIRS[@]}"; }

# The same checks on FreeCAD 1.0, inside the Debian 13 root: a fresh copy of
# this checkout there, set up by the same scripts/setup.sh, then lint, core
# and freecad. Its JUnit reports come back to fc1/.
stage_fc1() {
    local root="${SIZINGWB_FC1_ROOT:-/var/cache/sizingwb/trixie}" rc=0
    bash scripts/fc1_root.sh build || return 1
    # Xvfb's abstract sockets are shared with this machine's: start the
    # root's displays at :199, away from the native GUI tests' :99 and up
    bash scripts/fc1_root.sh run env SIZINGWB_JUNIT_DIR=/work/junit SIZINGWB_XVFB_SERVERNUM=199 \
        bash -c 'bash scripts/setup.sh --venv-np2 && bash scripts/run_tests.sh lint core freecad' || rc=$?
    rm -rf "$JUNIT_DIR/fc1"
    if [ -d "$root/work/junit/native" ]; then
        cp -r "$root/work/junit/native" "$JUNIT_DIR/fc1"
        compgen -G "$JUNIT_DIR/fc1/*.xml" >/dev/null && RAN_TESTS=1
    fi
    return $rc
}

for stage in "${STAGES[@]}"; do
    if ! declare -F "stage_$stage" >/dev/null; then
        echo "run_tests.sh: unknown stage $stage" >&2
        exit 2
    fi
done

# With other stages to run, fc1 runs beside them (the tests are single-
# threaded, and the machine has two cores); its output follows theirs.
# SIZINGWB_SERIAL=1 runs it in turn instead.
FC1_BG=0
if [ ${#STAGES[@]} -gt 1 ] && [[ " ${STAGES[*]} " == *" fc1 "* ]] && [ -z "${SIZINGWB_SERIAL:-}" ]; then
    FC1_BG=1
    FC1_T0=$SECONDS
    echo "=== fc1 (FreeCAD 1.0) runs in the background; its output follows the other stages ==="
    ( CURRENT_STAGE=fc1; stage_fc1 > "$JUNIT_DIR/fc1.log" 2>&1; echo $? > "$JUNIT_DIR/fc1.rc" ) &
    FC1_PID=$!
fi

for stage in "${STAGES[@]}"; do
    [ "$stage" = fc1 ] && [ $FC1_BG -eq 1 ] && continue
    echo
    echo "=== $stage ==="
    CURRENT_STAGE="$stage"
    t0=$SECONDS
    if "stage_$stage"; then
        SUMMARY+=("ok      $stage ($((SECONDS - t0)) s)")
    else
        SUMMARY+=("FAILED  $stage ($((SECONDS - t0)) s)")
        FAILED=1
    fi
done

if [ $FC1_BG -eq 1 ]; then
    wait "$FC1_PID"
    echo
    echo "=== fc1 ==="
    cat "$JUNIT_DIR/fc1.log"
    compgen -G "$JUNIT_DIR/fc1/*.xml" >/dev/null && RAN_TESTS=1
    if [ "$(cat "$JUNIT_DIR/fc1.rc" 2>/dev/null)" = 0 ]; then
        SUMMARY+=("ok      fc1 ($((SECONDS - FC1_T0)) s, beside the others)")
    else
        SUMMARY+=("FAILED  fc1 ($((SECONDS - FC1_T0)) s, beside the others)")
        FAILED=1
    fi
fi

echo
echo "=== summary ==="
printf '%s\n' "${SUMMARY[@]}"
# Closing lines counted from the JUnit reports: one per FreeCAD version,
# then the total over both alone on the last line.
"$SYS_PY" - "$JUNIT_DIR" <<'PY'
import glob, os, sys
import xml.etree.ElementTree as ET

def count(folder):
    tests = failed = skipped = 0
    for path in glob.glob(os.path.join(folder, "*.xml")):
        for suite in ET.parse(path).getroot().iter("testsuite"):
            tests += int(suite.get("tests", 0))
            failed += int(suite.get("failures", 0)) + int(suite.get("errors", 0))
            skipped += int(suite.get("skipped", 0))
    return tests - failed - skipped, failed, skipped

total = [0, 0, 0]
groups = [g for g in ("native", "fc1") if glob.glob(os.path.join(sys.argv[1], g, "*.xml"))]
for g in groups:
    folder = os.path.join(sys.argv[1], g)
    label = open(os.path.join(folder, "label")).read().strip() \
        if os.path.exists(os.path.join(folder, "label")) else g
    c = count(folder)
    total = [a + b for a, b in zip(total, c)]
    if len(groups) > 1:
        print("  %s -- %d passed, %d failed, %d skipped" % ((label,) + c))
if groups:
    print("tests: %d passed, %d failed, %d skipped" % tuple(total))
PY
if [ $FAILED -eq 0 ] && [ $RAN_TESTS -eq 0 ] && [ ${#STAGES[@]} -gt 1 ]; then
    echo "no stage ran a test" >&2
    FAILED=1
fi
exit $FAILED
