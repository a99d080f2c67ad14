#!/usr/bin/env bash
# Runs the test stages of `make test` (after scripts/setup.sh --venv):
#
#   lint       pyflakes over sizingwb tests bench InitGui.py Init.py
#   core       tests/core under Debian's /usr/bin/python3 (numpy 1.24)
#   core-np2   tests/core under .venv-np2 (numpy 2.x, no FreeCAD)
#   freecad    tests/cad tests/freecad tests/app tests/gui under /usr/bin/python3
#
# Usage: scripts/run_tests.sh [STAGE...] (default: all, in that order).
# Every stage runs even after one fails; the exit code is 1 if any failed.
# pytest's exit code 5 (no tests collected) passes for a stage whose folders
# have no tests yet, but a run in which no stage ran a test fails.
set -uo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"

SYS_PY=/usr/bin/python3
NP2_PY="$REPO/.venv-np2/bin/python"
LINT_PATHS=(sizingwb tests bench InitGui.py Init.py)
FREECAD_DIRS=(tests/cad tests/freecad tests/app tests/gui)

STAGES=("$@")
[ ${#STAGES[@]} -eq 0 ] && STAGES=(lint core core-np2 freecad)

declare -a SUMMARY=()
FAILED=0
RAN_TESTS=0
CURRENT_STAGE=none
JUNIT_DIR="$(mktemp -d "${TMPDIR:-/tmp}/sizingwb-junit.XXXXXX")"
trap 'rm -rf "$JUNIT_DIR"' EXIT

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
    "$py" -m pytest --junitxml="$JUNIT_DIR/$CURRENT_STAGE.xml" "${dirs[@]}"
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

stage_freecad() { run_pytest "$SYS_PY" "${FREECAD_DIRS[@]}"; }

for stage in "${STAGES[@]}"; do
    if ! declare -F "stage_$stage" >/dev/null; then
        echo "run_tests.sh: unknown stage $stage" >&2
        exit 2
    fi
    echo
    echo "=== $stage ==="
    CURRENT_STAGE="$stage"
    if "stage_$stage"; then
        SUMMARY+=("ok      $stage")
    else
        SUMMARY+=("FAILED  $stage")
        FAILED=1
    fi
done

echo
echo "=== summary ==="
printf '%s\n' "${SUMMARY[@]}"
# One closing line over all pytest stages, counted from their JUnit reports.
"$SYS_PY" - "$JUNIT_DIR" <<'PY'
import glob, os, sys
import xml.etree.ElementTree as ET
tests = failed = skipped = 0
paths = glob.glob(os.path.join(sys.argv[1], "*.xml"))
if not paths:
    sys.exit(0)
for path in paths:
    for suite in ET.parse(path).getroot().iter("testsuite"):
        tests += int(suite.get("tests", 0))
        failed += int(suite.get("failures", 0)) + int(suite.get("errors", 0))
        skipped += int(suite.get("skipped", 0))
print(f"tests: {tests - failed - skipped} passed, {failed} failed, {skipped} skipped")
PY
if [ $FAILED -eq 0 ] && [ $RAN_TESTS -eq 0 ] && [ ${#STAGES[@]} -gt 1 ]; then
    echo "no stage ran a test" >&2
    FAILED=1
fi
exit $FAILED
