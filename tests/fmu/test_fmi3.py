"""The FMI 3.0 variant of both FMUs: same model core, array variables, states; the FMI 2.0 trajectory."""

from __future__ import annotations

import subprocess
import zipfile

import numpy as np
import pytest
from conftest import BUILD
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from airjet_ctrl import scratch
from co_sim import Plant

START = {"x0": 0.006, "y0": 0.007, "theta0": 0.2, "vx0": 0.01}
SEED = 5


def fmu3(layout: str):
    return BUILD / "fmi3" / f"AirJet{layout.capitalize()}.fmu"


class Slave3:
    """A bare FMI 3.0 run through fmpy's FMU3Slave."""

    def __init__(self, path, folder=None):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.n = next(v.dimensions[0].start for v in self.md.modelVariables if v.name == "valve")
        folder = folder or extract(str(path), unzipdir=scratch.folder("fmi3"))
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=folder,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="fmi3")
        self.fmu.instantiate()

    def start(self, **params):
        f, vr = self.fmu, self.vr
        f.enterInitializationMode(startTime=0.0)
        f.setFloat64([vr[k] for k in START], list(START.values()))
        f.setInt32([vr["seed"]], [SEED])
        for k, v in params.items():
            f.setFloat64([vr[k]], [v])
        f.exitInitializationMode()

    def run(self, schedule):
        rows = []
        for k, valves in enumerate(schedule):
            self.fmu.setInt8([self.vr["valve"]], [int(a) for a in valves])
            self.fmu.doStep(k * 0.01, (k + 1) * 0.01 - k * 0.01)
            rows.append(self.fmu.getFloat64([self.vr[n] for n in ("x", "y", "theta", "vx", "vy", "omega")]))
        return np.array(rows)


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_fmi3_fmus_validate_and_simulate(layout):
    assert validate_fmu(str(fmu3(layout))) == []
    result = simulate_fmu(str(fmu3(layout)), output=["x", "y"])
    assert len(result) == 101
    md = read_model_description(str(fmu3(layout)))
    assert md.fmiVersion == "3.0" and md.guid.startswith("{")
    arrays = {v.name: (v.type, v.dimensions[0].start) for v in md.modelVariables if v.dimensions}
    n = 96 if layout == "surface" else 38
    assert arrays == {"valve": ("Int8", n), "sensor": ("Boolean", 100 if layout == "surface" else 38)}
    with zipfile.ZipFile(fmu3(layout)) as z:
        build_description = z.read("sources/buildDescription.xml").decode()
    assert 'language="C99"' in build_description and "fmi3_wrapper.c" in build_description


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_fmi3_gives_the_fmi2_trajectory(layout):
    """Same core, same inputs (failures on, fixed seed), same instants: the same bits."""
    s3 = Slave3(fmu3(layout))
    schedule = np.random.default_rng(8).integers(-1, 2, (80, s3.n))
    s3.start()
    a = s3.run(schedule)
    with Plant(layout, {**START, "seed": SEED}) as p:
        p.reset()
        b = []
        for v in schedule:
            p.step(v)
            b.append(p.outputs[:6].copy())
        n_sensors = len(p.sensors)
    b = np.array(b)
    assert np.abs(b[-1, :2] - b[0, :2]).max() > 1e-4
    assert np.array_equal(a, b)
    sensors = s3.fmu.getBoolean([s3.vr["sensor"]], nValues=n_sensors)
    assert len(sensors) == n_sensors


def test_fmi3_state_and_serialization_round_trip():
    s3 = Slave3(fmu3("surface"))
    s3.start()
    schedule = np.random.default_rng(9).integers(-1, 2, (40, 96))
    s3.run(schedule[:10])
    state = s3.fmu.getFMUState()
    data = s3.fmu.serializeFMUState(state)
    rows = []
    for k, v in enumerate(schedule[10:], start=10):
        s3.fmu.setInt8([s3.vr["valve"]], [int(a) for a in v])
        s3.fmu.doStep(k * 0.01, (k + 1) * 0.01 - k * 0.01)
        rows.append(s3.fmu.getFloat64([s3.vr["x"], s3.vr["y"]]))
    s3.fmu.setFMUState(s3.fmu.deserializeFMUState(data))
    again = []
    for k, v in enumerate(schedule[10:], start=10):
        s3.fmu.setInt8([s3.vr["valve"]], [int(a) for a in v])
        s3.fmu.doStep(k * 0.01, (k + 1) * 0.01 - k * 0.01)
        again.append(s3.fmu.getFloat64([s3.vr["x"], s3.vr["y"]]))
    assert np.array_equal(np.array(rows), np.array(again))
    bad = bytearray(data)
    bad[200] ^= 0xFF
    with pytest.raises(Exception, match="fmi3DeserializeFMUState"):
        s3.fmu.deserializeFMUState(bytes(bad))


def test_fmi3_bad_array_value_is_refused():
    s3 = Slave3(fmu3("strip"))
    s3.start()
    with pytest.raises(Exception, match="fmi3SetInt8"):
        s3.fmu.setInt8([s3.vr["valve"]], [0] * 37 + [3])


def test_fmi3_sources_compile_alone(tmp_path):
    folder = tmp_path / "fmu"
    extract(str(fmu3("strip")), str(folder))
    so = folder / "binaries" / "x86_64-linux" / "AirJetStrip.so"
    so.unlink()
    subprocess.run(["gcc", "-shared", "-fPIC", *map(str, sorted((folder / "sources").glob("*.c"))), "-o", str(so),
                    "-lm"], check=True, capture_output=True)
    s3 = Slave3(fmu3("strip"), str(folder))
    s3.start()
    out = s3.run(np.ones((20, 38), dtype=int))
    assert np.all(np.isfinite(out)) and out[-1, 1] != out[0, 1]


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_fmi3_documentation_names_fmi3(layout):
    """Each FMU's documentation names its own FMI version and functions."""
    with zipfile.ZipFile(fmu3(layout)) as z:
        page = z.read("documentation/index.html").decode()
        model_md = z.read("documentation/MODEL.md").decode()
    assert "FMI 3.0 co-simulation, instantiation token {" in page and "FMI 2.0" not in page
    assert "fmi2" not in page and "fmi2" not in model_md
    assert "fmi3DoStep" in model_md and "fmi3EnterInitializationMode" in model_md
    md = read_model_description(str(fmu3(layout)))
    assert f"<td>valve</td><td>{next(v.valueReference for v in md.modelVariables if v.name == 'valve')}</td>" in page


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_fmi3_scalar_variant_has_no_arrays_and_gives_the_array_trajectory(layout):
    """The build option for importers without array variables: valve_1 ... and sensor_1 ... scalars, same bits."""
    path = BUILD / "fmi3-scalar" / f"AirJet{layout.capitalize()}.fmu"
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        xml = z.read("modelDescription.xml").decode()
    assert "<Dimension" not in xml and 'name="valve_1"' in xml and 'name="sensor_1"' in xml
    md = read_model_description(str(path))
    assert md.guid != read_model_description(str(fmu3(layout))).guid  # its own instantiation token
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = sum(1 for v in md.modelVariables if v.name.startswith("valve_"))
    d = sum(1 for v in md.modelVariables if v.name.startswith("sensor_"))
    s = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=scratch.folder("fmi3")),
                  modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="scalar")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.setFloat64([vr[k] for k in START], list(START.values()))
    s.setInt32([vr["seed"]], [SEED])
    s.exitInitializationMode()
    schedule = np.random.default_rng(8).integers(-1, 2, (80, n))
    rows, covered = [], []
    for k, valves in enumerate(schedule):
        s.setInt8([vr[f"valve_{i + 1}"] for i in range(n)], [int(a) for a in valves])
        s.doStep(k * 0.01, (k + 1) * 0.01 - k * 0.01)
        rows.append(s.getFloat64([vr[q] for q in ("x", "y", "theta", "vx", "vy", "omega")]))
        covered.append(s.getBoolean([vr[f"sensor_{j + 1}"] for j in range(d)]))
    s3 = Slave3(fmu3(layout))
    s3.start()
    a = s3.run(schedule)
    assert np.abs(a[-1, :2] - a[0, :2]).max() > 1e-4
    assert np.array_equal(np.array(rows), a)
    assert list(covered[-1]) == list(s3.fmu.getBoolean([s3.vr["sensor"]], nValues=d))
