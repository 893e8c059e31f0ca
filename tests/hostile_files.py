"""Files of every kind AirJet reads, valid, and damaged in the ways a file is: the fuzzers' shared stock.

:func:`make_valid_files` writes one valid file of each kind of :data:`co_sim.studies.files.KINDS`;
:func:`hostile_files` draws one of them, copied and then kept, truncated, with bytes flipped, with a
word of its text replaced by a hostile value, or (policies and checkpoints) with one field of its
record or one table replaced by a hostile one and the checksum made anew, so that only the record's
own checks can refuse it.  Used by tests/studies/test_readers.py (the readers) and tests/cli/test_cli_fuzz.py
(the command).
"""

from __future__ import annotations

import itertools
import shutil
import zipfile
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from airjet_ctrl.dynamic_vf import ThrustMap
from airjet_ctrl.learners import LearnerConfig, QLearners
from airjet_ctrl.policy_files import read_policy, write_policy
from airjet_ctrl.tabular import TabularController
from airjet_ctrl.tiles import stabilization_tiling
from co_sim.core.plant import find_fmu, fmu_layout
from co_sim.studies.training import TrainConfig, _write_checkpoint

#: values a forged record or text puts where a field was
HOSTILE = [None, -1, 0, 1, 10**12, -(10**12), 1e300, float("nan"), "x", "", [], {}, True, [1, 2], {"a": 1}]
HOSTILE_WORDS = ["nan", "-1", "1e300", '"x"', "[]", "{}", "null", "true", "", "99999999999"]
SWEEP = '[sweep]\ntask = "stabilization"\ncontroller = ["q", "pvf"]\nepisodes = 2\nseed = [1, 2]\n'


def write_policy_file(path: Path, n_agents: int = 10) -> TabularController:
    """A semi-decentralized Q-learning policy of the stabilization task on the strip (38 nozzles)."""
    tiling = stabilization_tiling()
    layout = fmu_layout("strip")
    ctl = TabularController(QLearners(n_agents, tiling.n_states, 3, LearnerConfig()), tiling,
                            np.arange(layout.n_nozzles) % n_agents, "y", meta={"task": "stabilization"})
    ctl.save(path)
    return ctl


def make_valid_files(d: Path) -> dict[str, Path]:
    """One valid file of every kind in folder ``d``: {kind: path}."""
    from co_sim.cli import main

    ctl = write_policy_file(d / "policy.npz")
    cfg = TrainConfig.paper("stabilization", trials=4)
    _write_checkpoint(d / "checkpoint.npz", ctl, cfg, 2, {"return": [-3.0, 1.5], "steps": [200, 41], "success": [0, 1]})
    (d / "sweep.toml").write_text(SWEEP)
    with zipfile.ZipFile(find_fmu("strip")) as z:
        (d / "layout.json").write_bytes(z.read("resources/layout.json"))
    ThrustMap(np.linspace(-2, 2, 5), np.linspace(-1, 1, 3), np.ones((2, 5, 3, 2))).save(d / "map.npz")
    assert main(["simulate", "--task", "stabilization", "--controller", "pvf", "--duration", "0.05",
                 "--out", str(d / "run")]) == 0
    shutil.copy2(find_fmu("strip"), d / "strip.fmu")
    write_state_file(d / "strip.fmustate")
    write_tables_file(d / "tables.bin")
    return {"policy": d / "policy.npz", "checkpoint": d / "checkpoint.npz", "sweep": d / "sweep.toml",
            "run": d / "run", "layout": d / "layout.json", "thrust-map": d / "map.npz", "fmu": d / "strip.fmu",
            "fmu-state": d / "strip.fmustate", "tables": d / "tables.bin"}


def write_state_file(path: Path) -> None:
    """A serialized state of the strip after 20 periods of all-open valves."""
    from co_sim import Plant

    with Plant("strip") as plant:
        plant.reset()
        for _ in range(20):
            plant.step(np.ones(plant.layout.n_nozzles))
        snap = plant.save_state()
        path.write_bytes(plant.serialize_state(snap))
        plant.free_state(snap)


def write_tables_file(path: Path, **values) -> None:
    """A tables file of the surface's learning FMU (its tables_out, FMI 2.0 kind): cells with a few learned values
    (``values``: {table: (flat index, value)} written over them)."""
    import ctypes

    from airjet_ctrl.cell_tables import STATE_MAGIC, SURFACE_CELLS, _surface_dynamic

    kind = _surface_dynamic(SURFACE_CELLS)
    d = kind()
    d.magic, d.version, d.kind_magic, d.bytes = STATE_MAGIC, 1, 0x414C524E, ctypes.sizeof(kind)
    rng = np.random.default_rng(3)
    for c in d.cells:
        c.Q[:] = rng.uniform(-3, 10, 96).tolist()
        c.Qmax[:] = rng.uniform(-3, 10, 96).tolist()
        c.F[:] = rng.uniform(0, 1, 96).tolist()
        c.greedy[:] = rng.integers(-1, 3, 32).tolist()
        c.visited[:] = rng.integers(0, 2, 96).tolist()
    for table, (at, value) in values.items():
        getattr(d.cells[at // 96], table)[at % 96] = value
    path.write_bytes(bytes(d))


def fnv1a(data: bytes) -> int:
    """The FMU's FNV-1a checksum (64 bits) of serialized states."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def state_with(src: Path, dst: Path, name: str, value: float) -> None:
    """``src`` (a serialized state of the strip) with the Real ``name`` of its payload set to ``value`` and the
    checksum made anew: only the FMU's checks of the values can refuse it."""
    import struct

    from fmpy import read_model_description

    at = 108  # the header: name, version, FMI version, model identifier, GUID, payload bytes
    for v in sorted(read_model_description(str(find_fmu("strip"))).modelVariables, key=lambda v: v.valueReference):
        if v.name == name:
            break
        at += 8 if v.type == "Real" else 4
    raw = bytearray(src.read_bytes())
    struct.pack_into("<d", raw, at, value)
    struct.pack_into("<Q", raw, len(raw) - 8, fnv1a(bytes(raw[:-8])))
    dst.write_bytes(bytes(raw))


def _forge_record(draw, src: Path, dst: Path) -> None:
    """``src`` with one record field (or one table) replaced by a hostile one, re-checksummed (a forged file)."""
    meta, data = read_policy(src)
    if draw(st.booleans()):
        key = draw(st.sampled_from(sorted(meta)))
        value = draw(st.sampled_from(HOSTILE))
        if isinstance(meta[key], dict) and meta[key] and draw(st.booleans()):  # a field inside a table
            sub = draw(st.sampled_from(sorted(meta[key])))
            meta[key] = {**meta[key], sub: value}
        else:
            meta[key] = value
    else:
        key = draw(st.sampled_from(sorted(data)))
        shape = draw(st.sampled_from([(), (0,), (1,), (3, 2), (10, 1681, 2), (10, 1682, 3)]))
        data[key] = np.zeros(shape, draw(st.sampled_from(["f8", "i8", "bool", "f4", "u1"])))
    write_policy(dst, meta, data)  # the checksum is made anew: only the record's own checks can refuse it


_serial = itertools.count()


@st.composite
def hostile_files(draw, valid: dict[str, Path], folder: Path, kinds: list[str] | None = None):
    """(kind, path): a copy of a valid file of a kind (in a new folder under ``folder``), kept or damaged."""
    kind = draw(st.sampled_from(sorted(kinds or valid)))
    src = valid[kind]
    home = folder / f"h{next(_serial)}"
    home.mkdir(parents=True)
    dst = home / src.name
    if kind == "run":
        shutil.copytree(src, dst)
        target = dst / draw(st.sampled_from(["summary.json", "trajectory.csv"]))
    else:
        shutil.copy2(src, dst)
        target = dst
    how = draw(st.sampled_from(["valid", "truncate", "flip", "field", "range"] if kind in ("policy", "checkpoint")
                               else ["valid", "truncate", "flip", "text", "range"]))
    raw = target.read_bytes()
    if how == "truncate":
        target.write_bytes(raw[:draw(st.integers(0, max(0, len(raw) - 1)))])
    elif how == "flip":
        b = bytearray(raw)
        for at in draw(st.lists(st.integers(0, len(b) - 1), min_size=1, max_size=8)):
            b[at] = draw(st.integers(0, 255))
        target.write_bytes(bytes(b))
    elif how == "field":
        _forge_record(draw, src, dst)
    elif how == "range":
        out_of_range(kind, src, dst, draw(st.sampled_from(range(len(OUT_OF_RANGE[kind])))))
    elif how == "text" and target.suffix in (".json", ".toml", ".csv"):
        text = raw.decode()
        words = [w for w in set(text.replace(",", " ").replace(":", " ").split()) if w]
        if words:
            old = draw(st.sampled_from(sorted(words)))
            target.write_text(text.replace(old, draw(st.sampled_from(HOSTILE_WORDS)), 1))
    return kind, dst


#: for each kind, edits of a valid file that keep it well-formed (its checksum made anew) but put a finite value
#: out of its range: each must be refused (tests/studies/test_readers.py), and the fuzzer draws them
OUT_OF_RANGE = {
    "policy": ["Q = 1e30", "Q = -1e308"],
    "checkpoint": ["Q = 1e30"],
    "sweep": ["episodes = 10**12", "seed = -1", "fmu.K = 1e30"],
    "run": ["a position of 1e300 mm", "a speed of 1e300 mm/s"],
    "layout": ["a nozzle at x = 1e300 mm", "an area 1e300 mm wide"],
    "thrust-map": ["a force of 1e300 N"],
    "fmu": ["a period of 1e300 s", "a period of -0.01 s"],
    "fmu-state": ["K = 1e30", "m = 1e30", "failure_probability = 2"],
    "tables": ["F = 2 (a frequency)", "a greedy action 7", "a visited flag 3"],
}


def out_of_range(kind: str, src: Path, dst: Path, which: int) -> None:
    """``src`` with the ``which``-th edit of :data:`OUT_OF_RANGE`\\ ``[kind]``, written to ``dst``."""
    import csv
    import json

    edit = OUT_OF_RANGE[kind][which]
    if kind in ("policy", "checkpoint"):
        meta, data = read_policy(src)
        data["Q"] = np.array(data["Q"], dtype=float)
        data["Q"].flat[1] = float(edit.split(" = ")[1])
        write_policy(dst, meta, data)
    elif kind == "sweep":
        name, value = edit.split(" = ")
        text = SWEEP.replace("episodes = 2", "episodes = 1000000000000") if name == "episodes" else \
            SWEEP.replace("seed = [1, 2]", "seed = [1, -1]") if name == "seed" else SWEEP + "fmu.K = 1e30\n"
        dst.write_text(text)
    elif kind == "run":
        rows = list(csv.reader(open(src / "trajectory.csv", newline="")))
        col = rows[0].index("y_mm" if "position" in edit else "vy_mm_s")
        rows[3][col] = "1e300"
        with open(dst / "trajectory.csv", "w", newline="") as f:
            csv.writer(f).writerows(rows)
    elif kind == "layout":
        data = json.loads(src.read_text())
        if "nozzle" in edit:
            data["nozzles"][0]["x"] = 1e300
        else:
            data["area"]["x_max"] = 1e300
        dst.write_text(json.dumps(data))
    elif kind == "thrust-map":
        with np.load(src) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["force"] = np.full_like(arrays["force"], 1e300)
        np.savez(dst, **arrays)
    elif kind == "fmu":
        period = "1e300" if "1e300" in edit else "-0.01"
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                data = zin.read(info.filename)
                if info.filename == "modelDescription.xml":
                    data = data.replace(b'stepSize="0.01"', f'stepSize="{period}"'.encode())
                zout.writestr(info, data)
    elif kind == "fmu-state":
        name, value = edit.split(" = ")
        state_with(src, dst, name, float(value))
    elif kind == "tables":
        value = {"F": ("F", 2.0), "a greedy action 7": ("greedy", 7), "a visited flag 3": ("visited", 3)}
        table, v = value["F" if edit.startswith("F") else edit]
        write_tables_file(dst, **{table: (5, v)})

