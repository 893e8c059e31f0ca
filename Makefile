# AirJet: set-up, build and the two commands of the README.
# `make compare` and `make test` do all set-up on a fresh machine (virtual
# environment, Python packages, FMU build) before they run.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
FMU_INPUTS := $(wildcard fmu_build/src/*.c fmu_build/src/*.h fmu_build/layouts/*.json) fmu_build/generate.py fmu_build/build.py fmu_build/MODEL.md

.PHONY: setup fmus modelica compare demo test bench clean

setup: $(STAMP) build/.fmus

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

build/.fmus: $(STAMP) $(FMU_INPUTS)
	$(PY) fmu_build/build.py --out build
	touch $@

fmus: build/.fmus

modelica: $(STAMP)
	$(PY) fmu_build/generate.py --modelica modelica/AirJet

compare: setup
	$(VENV)/bin/airjet compare --quick --out out/compare --force

demo: setup
	$(VENV)/bin/airjet demo --out out/demo --force

test: setup
	$(PY) -m pytest

bench: setup
	$(PY) benchmarks/bench_fmu.py
	$(PY) benchmarks/bench_training.py

clean:
	rm -rf build out
