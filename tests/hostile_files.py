"""Files of every kind AirJet reads, valid, and damaged in the ways a file is: the fuzzers' shared stock.

:func:`make_valid_files` writes one valid file of each kind of :data:`co_sim.studies.files.KINDS`;
:func:`hostile_files` draws one of them, copied and then kept, truncated, with bytes flipped, with a
word of its text replaced by a hostile value, or (policies and checkpoints) with one field of its
record or one table replaced by a hostile one and the checksum made anew, so that only the record's
own checks can refuse it.  Used by tests/test_readers.py (the readers) and tests/test_cli_fuzz.py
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
    return {"policy": d / "policy.npz", "checkpoint": d / "checkpoint.npz", "sweep": d / "sweep.toml",
            "run": d / "run", "layout": d / "layout.json", "thrust-map": d / "map.npz", "fmu": d / "strip.fmu"}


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
    how = draw(st.sampled_from(["valid", "truncate", "flip", "field"] if kind in ("policy", "checkpoint") else
                               ["valid", "truncate", "flip", "text"]))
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
    elif how == "text" and target.suffix in (".json", ".toml", ".csv"):
        text = raw.decode()
        words = [w for w in set(text.replace(",", " ").replace(":", " ").split()) if w]
        if words:
            old = draw(st.sampled_from(sorted(words)))
            target.write_text(text.replace(old, draw(st.sampled_from(HOSTILE_WORDS)), 1))
    return kind, dst
