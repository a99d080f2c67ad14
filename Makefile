# sizingwb: `make demo` (the main job) and `make test` (the whole suite).
# Both first run the idempotent scripts/setup.sh (apt packages, FreeCAD Mod
# link; `test` also builds .venv-np2). Always Debian's /usr/bin/python3: the
# python3 first on PATH may be another interpreter without FreeCAD.

SYS_PY := /usr/bin/python3
FREECAD_LIB := /usr/lib/freecad-python3/lib

.PHONY: all demo test test-quick setup setup-test lint test-core test-core-np2 test-py38 test-freecad test-fc1 clean

all: test

setup:
	bash scripts/setup.sh

setup-test:
	bash scripts/setup.sh --venv

# The main job: mesh the bundled sample part with the batch command line
# (mesh, JSON quality report, PNG coloured by target size), then draw the
# paper's figures into the same folder.
demo: setup
	PYTHONPATH="$(CURDIR):$(FREECAD_LIB)" $(SYS_PY) -m sizingwb mesh --angle 15 -o out/demo/sample_part.stl
	PYTHONPATH="$(CURDIR):$(FREECAD_LIB)" $(SYS_PY) -m sizingwb.demo out/demo

# The whole suite: this machine's FreeCAD 0.20.2 stages, then the same on
# FreeCAD 1.0 in a Debian 13 root (built once by scripts/fc1_root.sh).
test: setup-test
	bash scripts/run_tests.sh

# Every stage but FreeCAD 1.0, for quicker local runs.
test-quick: setup-test
	bash scripts/run_tests.sh quick

# Single stages, for quicker local runs.
lint:
	bash scripts/run_tests.sh lint

test-core:
	bash scripts/run_tests.sh core

test-core-np2: setup-test
	bash scripts/run_tests.sh core-np2

test-py38: setup-test
	bash scripts/run_tests.sh py38

test-freecad: setup
	bash scripts/run_tests.sh freecad

test-fc1:
	bash scripts/run_tests.sh fc1

clean:
	rm -rf .venv-np2 .venv-py38 .pytest_cache
	find . -name '.?*' -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
