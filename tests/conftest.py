"""Shared fixtures: the built FMUs, their model descriptions, and the model core via ctypes."""

from __future__ import annotations

import contextlib
import ctypes
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from hypothesis import settings

ROOT = Path(__file__).resolve().parent.parent
BUILD = Path(os.environ.get("AIRJET_FMU_DIR", ROOT / "build"))
LAYOUTS = ("surface", "strip")


def _ensure_built() -> None:
    if not all((BUILD / sub / f"AirJet{n.capitalize()}.fmu").is_file() for n in LAYOUTS for sub in (".", "fmi3")):
        subprocess.run([sys.executable, str(ROOT / "fmu_build" / "build.py"), "--out", str(BUILD)], check=True)


_ensure_built()


#: the fuzzers' on-demand size (tests/cli/test_cli_fuzz.py, tests/studies/test_readers.py):
#: ``pytest --hypothesis-profile nightly``
NIGHTLY_EXAMPLES = 20000
settings.register_profile("nightly", max_examples=NIGHTLY_EXAMPLES, deadline=None)


@pytest.fixture
def fuzz_examples(request):
    """``size(ci)``: how many examples a fuzzer draws: ``AIRJET_FUZZ_EXAMPLES`` if set, NIGHTLY_EXAMPLES under
    ``--hypothesis-profile nightly``, else ``ci``."""
    def size(ci: int) -> int:
        if os.environ.get("AIRJET_FUZZ_EXAMPLES"):
            return int(os.environ["AIRJET_FUZZ_EXAMPLES"])
        return NIGHTLY_EXAMPLES if request.config.getoption("hypothesis_profile", None) == "nightly" else ci
    return size


@contextlib.contextmanager
def address_space(bound: int):
    """This process's address space bounded to ``bound`` bytes inside the block (RLIMIT_AS, as ``ulimit -v``): an
    allocation past it fails, as a MemoryError (a traceback, for a size read from a file and trusted)."""
    limit = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (bound, limit[1]))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, limit)


def fmu_path(layout: str) -> Path:
    return BUILD / f"AirJet{layout.capitalize()}.fmu"


@pytest.fixture(params=LAYOUTS)
def layout_name(request) -> str:
    return request.param


class Core:
    """The model core of one layout (no FMI layer), through its test entry points."""

    def __init__(self, layout: str):
        self.lib = lib = ctypes.CDLL(str(BUILD / "test" / f"libairjet_{layout}.so"))
        vp, d, u, i = ctypes.c_void_p, ctypes.c_double, ctypes.c_uint, ctypes.c_int
        dp = ctypes.POINTER(ctypes.c_double)
        lib.airjet_test_new.restype = vp
        lib.airjet_test_free.argtypes = [vp]
        lib.airjet_test_set.argtypes = [vp, u, d]
        lib.airjet_test_get.argtypes = [vp, u]
        lib.airjet_test_get.restype = d
        lib.airjet_test_state.argtypes = [vp]
        lib.airjet_test_state.restype = dp
        lib.airjet_test_time.argtypes = [vp]
        lib.airjet_test_time.restype = d
        lib.airjet_test_advance.argtypes = [vp, d]
        lib.airjet_rhs.argtypes = [vp, dp, ctypes.c_long, dp]
        lib.airjet_initialize.argtypes = [vp, d, ctypes.c_char_p, ctypes.c_size_t]
        lib.airjet_uniform.argtypes = [i, u, ctypes.c_long, ctypes.c_long]
        lib.airjet_uniform.restype = d
        lib.airjet_failed.argtypes = [vp, ctypes.c_long, i, i]
        lib.airjet_cell_of.argtypes = [d, d]
        lib.airjet_cell_of.restype = ctypes.c_long
        lib.airjet_test_variable_name.argtypes = [u]
        lib.airjet_test_variable_name.restype = ctypes.c_char_p
        lib.airjet_test_nozzle.argtypes = [i, dp, dp, ctypes.POINTER(i)]
        lib.airjet_test_detector.argtypes = [i, dp, dp]
        self.md = fmu_md = read_model_description(str(fmu_path(layout)), validate=False)
        self.vr = {v.name: v.valueReference for v in fmu_md.modelVariables}

    def new(self, **values) -> int:
        md = self.lib.airjet_test_new()
        for name, value in values.items():
            self.set(md, name, value)
        msg = ctypes.create_string_buffer(512)
        assert self.lib.airjet_initialize(md, 0.0, msg, 512) == 0, msg.value
        return md

    def set(self, md, name, value) -> None:
        assert self.lib.airjet_test_set(md, self.vr[name], float(value)) == 0, (name, value)

    def state(self, md) -> np.ndarray:
        return np.ctypeslib.as_array(self.lib.airjet_test_state(md), shape=(6,))

    def rhs(self, md, s, cell: int = 0) -> np.ndarray:
        s = np.ascontiguousarray(s, dtype=float)
        ds = np.zeros(6)
        dp = ctypes.POINTER(ctypes.c_double)
        self.lib.airjet_rhs(md, s.ctypes.data_as(dp), cell, ds.ctypes.data_as(dp))
        return ds


@pytest.fixture(scope="session")
def surface_core() -> Core:
    return Core("surface")


@pytest.fixture(scope="session")
def strip_core() -> Core:
    return Core("strip")


#: the test files that take longest (seconds of one worker, measured with ``pytest -n 2 --dist loadfile
#: --durations=0`` on 2 cores), scheduled first: ``--dist loadfile`` hands the files out in collection order,
#: and a long file that starts last leaves the other worker idle at the end
LONGEST_FIRST = ("test_export.py", "test_study.py", "test_wheel.py", "test_modelica_strip.py", "test_reliability.py",
                 "test_cli.py", "test_signals.py", "test_games.py", "test_compare.py", "test_docs.py",
                 "test_learning.py", "test_release.py", "test_batch.py", "test_ecosystem.py",
                 "test_atomic_outputs.py", "test_api_docs.py")


def pytest_collection_modifyitems(config, items):
    """The longest files first (:data:`LONGEST_FIRST`), every other item in its collection order after them."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # a stable sort: the order within a file stays


def run_libcosim(fmu, start: dict, valves, outputs=("x", "y", "theta", "vx", "vy", "omega")):
    """One run of a plant FMU in libcosim (libcosimpy; skips without it), stepped every 0.01 s: its parameters
    ``start`` set before initialization, ``valves[k]`` over step k (an (n, M) array: n steps), the ``outputs``
    after each step as an (n, len(outputs)) array."""
    import numpy as np

    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=10_000_000)  # ns: 0.01 s
    slave = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="plant"))
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    override = CosimManipulator.create_override()
    ex.add_manipulator(override)
    for name, value in start.items():
        {"Real": lambda: ex.real_initial_value(slave, vr[name], float(value)),
         "Boolean": lambda: ex.boolean_initial_value(slave, vr[name], bool(value))}.get(
            types[name], lambda: ex.integer_initial_value(slave, vr[name], int(value)))()
    valves = np.asarray(valves)
    valve_vr = [vr[f"valve[{i + 1}]"] for i in range(valves.shape[1])]
    out_vr = [vr[k] for k in outputs]
    rows = []
    for v in valves:
        override.slave_integer_values(slave, valve_vr, [int(a) for a in v])
        assert ex.step()
        rows.append(observer.last_real_values(slave, out_vr))
    return np.array(rows)


@contextlib.contextmanager
def local_cluster(space: Path, **options):
    """A Dask LocalCluster (processes, no dashboard) whose scheduler and workers keep their temporary files in
    ``space`` (Dask's scratch space and lock files, the workers' AirJet roots), not in the suite's TMPDIR.  A worker
    the cluster stops while it runs a task dies with its folders; at the close, what it left is what
    :func:`airjet_ctrl.scratch.sweep_stale` removes (a dead process's root), and nothing else of AirJet's stays."""
    import tempfile

    distributed = pytest.importorskip("distributed")
    from airjet_ctrl import scratch

    space.mkdir(parents=True, exist_ok=True)
    saved = os.environ.get("TMPDIR"), tempfile.tempdir, os.environ.pop("AIRJET_SCRATCH", None)
    os.environ["TMPDIR"], tempfile.tempdir = str(space), str(space)
    try:
        with distributed.LocalCluster(processes=True, dashboard_address=None, local_directory=str(space),
                                      **options) as cluster:
            yield cluster
    finally:
        tmp, tempfile.tempdir, ours = saved
        os.environ.pop("TMPDIR", None) if tmp is None else os.environ.__setitem__("TMPDIR", tmp)
        if ours is not None:
            os.environ["AIRJET_SCRATCH"] = ours
    scratch.sweep_stale(space, min_age=0.0)
    left = sorted(p.name for p in space.iterdir() if p.name.startswith("airjet-"))
    assert left == [], f"a Dask worker's AirJet folders outlived the sweep: {left}"


@contextlib.contextmanager
def mount_tmpfs(path: Path, options: str):
    """A tmpfs mounted at ``path`` with mount ``options`` (``size=160k``, ``ro,size=64k``) for the block, unmounted
    after it; skips the test where that is impossible (not root, no mount), saying why (CI runs as root)."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root (CI runs as root)")
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"mount unavailable here: {r.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def compile_harness(source: str, out: Path, cc: str = "gcc", *, debug: bool = False) -> Path:
    """benchmarks/harnesses.py's ``compile_harness``: the one way the C harnesses are compiled (the sample period
    given to them from the FMU)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("airjet_bench_harnesses", ROOT / "benchmarks" / "harnesses.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.compile_harness(source, out, cc, debug=debug)
