# AirJet: set-up, build and the two commands of the README.
# `make compare` and `make test` do all set-up on a fresh machine (virtual
# environment, Python packages, FMU build) before they run.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
FMU_INPUTS := $(wildcard fmu_build/src/*.c fmu_build/src/*.h fmu_build/layouts/*.json) fmu_build/generate.py fmu_build/build.py fmu_build/MODEL.md

.PHONY: setup system-deps fmus release modelica compare demo test bench clean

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

# Debian's cross compilers and qemu-user for the partner-platform builds and their tests
CROSS_TOOLS := x86_64-w64-mingw32-gcc aarch64-linux-gnu-gcc qemu-aarch64
system-deps:
	@missing=$$(for t in $(CROSS_TOOLS); do command -v $$t >/dev/null 2>&1 || echo $$t; done); \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    apt-get update -qq && apt-get install -y -qq gcc-mingw-w64-x86-64 gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user >/dev/null; \
	  else echo "note: $$missing missing (not root or no apt-get): the release tests will be skipped"; fi; \
	fi

release: setup system-deps
	$(PY) fmu_build/build.py --out build --release

modelica: $(STAMP)
	$(PY) fmu_build/generate.py --modelica modelica/AirJet

compare: setup
	$(VENV)/bin/airjet compare --quick --out out/compare --force

demo: setup
	$(VENV)/bin/airjet demo --out out/demo --force

test: setup system-deps
	$(PY) -m pytest

bench: setup
	$(PY) benchmarks/bench_fmu.py
	$(PY) benchmarks/bench_training.py

clean:
	rm -rf build out
