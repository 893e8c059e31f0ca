# AirJet: set-up, build and the two commands of the README.
# `make compare` and `make test` do all set-up on a fresh machine (virtual
# environment, Python packages, FMU build) before they run.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
FMU_INPUTS := $(filter-out airjet_gen/controllers.py,$(wildcard fmu_build/src/*.c fmu_build/src/*.h fmu_build/layouts/*.json airjet_gen/*.py)) fmu_build/generate.py fmu_build/build.py fmu_build/MODEL.md

.PHONY: bad-input-doc docs setup system-deps fmus release modelica compare demo test bench mutation clean wheel cross-check

setup: $(STAMP) build/.fmus

# '.[test]': the core and every extra the tests need ([modelica], [dask], [envs], pytest, build, ...)
$(STAMP): pyproject.toml setup.py
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

build/.fmus: $(STAMP) $(FMU_INPUTS)
	$(PY) fmu_build/build.py --out build --fmi3-scalar
	touch $@

fmus: build/.fmus

# the sdist and the manylinux wheels in dist/ (fmu_build/wheels.py): x86_64 and, with Debian's cross compiler
# (make system-deps), aarch64 (setup.py compiles the FMUs and the step shim with CC), each repaired by
# auditwheel to the manylinux tag of the glibc its binaries need, those inside the FMUs included
wheel: $(STAMP)
	$(PY) fmu_build/wheels.py --outdir dist

# Debian's cross compilers and qemu-user for the partner-platform builds and their tests, the
# Cortex-M compiler for the per-cell controller (tests/interop/test_export.py) and qemu-system-arm for the learning
# cell's bare-metal replay (tests/interop/test_learning_cells.py), and valgrind for the
# memory test; each entry is tool=package[,package...]
SYSTEM_TOOLS := x86_64-w64-mingw32-gcc=gcc-mingw-w64-x86-64 aarch64-linux-gnu-gcc=gcc-aarch64-linux-gnu,libc6-dev-arm64-cross \
	qemu-aarch64=qemu-user valgrind=valgrind arm-none-eabi-gcc=gcc-arm-none-eabi qemu-system-arm=qemu-system-arm
system-deps:
	@missing=; packages=; \
	for entry in $(SYSTEM_TOOLS); do \
	  tool=$${entry%%=*}; \
	  command -v $$tool >/dev/null 2>&1 || { missing="$$missing $$tool"; packages="$$packages $$(echo $${entry#*=} | tr , ' ')"; }; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing$$packages (for$$missing)"; \
	    apt-get update -qq && apt-get install -y -qq --no-install-recommends $$packages >/dev/null; \
	  else echo "note:$$missing missing (not root or no apt-get): the release and valgrind tests will be skipped"; fi; \
	fi

release: setup system-deps
	$(PY) fmu_build/build.py --out build --release

# the plant FMUs in the FMI Cross-Check layout (build/cross-check/fmus/...), checked by fmpy's validator
cross-check: setup
	$(PY) -m co_sim.interop.cross_check --out build/cross-check

modelica: $(STAMP)
	$(PY) fmu_build/generate.py --modelica modelica/AirJet

compare: setup
	$(VENV)/bin/airjet compare --quick --out out/compare --force

demo: setup
	$(VENV)/bin/airjet demo --out out/demo --force

# on every core (pytest-xdist); a test file's tests stay in one process (their module fixtures are shared)
# lint first (pyproject.toml's [tool.ruff]: line length, import order, no relative import out of its
# package), then the suite on every core
test: setup system-deps
	$(PY) -m ruff check .
	$(PY) tests/own_tmpdir.py -m pytest -n auto --dist loadfile

bench: setup
	$(PY) benchmarks/bench_fmu.py
	$(PY) benchmarks/bench_training.py

# mutation testing of the pure parts (not in CI: slow)
mutation: setup
	$(PY) tests/mutation/run.py

clean:
	rm -rf build out dist

# docs/BAD_INPUT.md from the tests' cases (tests/test_docs.py fails when it is stale)
bad-input-doc: setup
	$(PY) tests/bad_input_doc.py --write

# the API reference (numpydoc docstrings, the FMU's variable table, the CLI's help) into build/docs/,
# warnings as errors
docs: setup
	$(PY) -m pip install --quiet -e '.[docs]'
	$(PY) -m sphinx -W --keep-going -b html docs/api build/docs
