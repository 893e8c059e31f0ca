"""Every file reader checks its file whole before use, and says why it refuses one (co_sim.studies.files).

Tiers: hand-made hostile files of each kind (each refused for the reason its test names, where
the reader before this round crashed, trusted a size or accepted a non-finite value); ``airjet
check`` on them; and a fuzzer over the readers themselves: files of every kind, valid, truncated,
with bytes flipped, a field replaced by a hostile value or a table by one of another size, read
under an address-space bound (``ulimit -v``): a reader accepts the file or refuses it with its
one error kind; nothing else escapes, and a file its ``why_refused`` accepts loads.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import address_space
from hostile_files import hostile_files, make_valid_files, write_policy_file
from hypothesis import HealthCheck, given, settings

from airjet_ctrl.dynamic_vf import ThrustMap
from airjet_ctrl.errors import AirJetError, FileFormatError
from airjet_ctrl.layout import Layout
from airjet_ctrl.policies import load_policy
from airjet_ctrl.policies import why_refused as policy_why
from airjet_ctrl.policy_files import PolicyFileError, read_policy, write_policy
from co_sim.core.errors import FMUFileError
from co_sim.core.plant import Plant, find_fmu, fmu_layout
from co_sim.studies.animate import load_runs
from co_sim.studies.files import KINDS, guess_kind, why_refused
from co_sim.studies.training import TrainConfig, read_checkpoint

ROOT = Path(__file__).resolve().parents[2]
#: the address space the readers run in when fuzzed: a size read from a file and trusted meets it
MEMORY_BOUND = 4 * 2**30


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> dict[str, Path]:
    """one valid file of every kind."""
    files = make_valid_files(tmp_path_factory.mktemp("valid"))
    assert set(files) == set(KINDS)
    return files


def test_every_valid_file_is_accepted_and_its_kind_told_from_it(valid):
    """a valid file of each kind: accepted by its `why_refused`, its kind told from its name and tables."""
    for kind, path in valid.items():
        assert guess_kind(path) == kind
        assert why_refused(path) is None, (kind, why_refused(path))


# ---- hand-made hostile files, one per class the readers got wrong before --------------------------------------------


def _forge_header(path: Path, member: str, shape: tuple) -> None:
    """rewrite ``member``'s .npy header to claim ``shape``, keeping its data bytes (a forged size)."""
    with zipfile.ZipFile(path) as z:
        members = {m: z.read(m) for m in z.namelist()}
    raw = members[member]
    f = io.BytesIO(raw)
    version = np.lib.format.read_magic(f)
    _, fortran, dtype = np.lib.format.read_array_header_1_0(f) if version == (1, 0) else \
        np.lib.format.read_array_header_2_0(f)
    data = raw[f.tell():]
    out = io.BytesIO()
    np.lib.format.write_array_header_1_0(out, {"descr": np.lib.format.dtype_to_descr(dtype),
                                               "fortran_order": fortran, "shape": shape})
    members[member] = out.getvalue() + data
    with zipfile.ZipFile(path, "w") as z:
        for name, blob in members.items():
            z.writestr(name, blob)


def test_a_table_whose_header_claims_a_trillion_agents_is_refused_from_its_header(tmp_path):
    """a policy whose Q table's header claims 10^12 agents (its bytes hold 10): refused from the header, nothing
    allocated."""
    path = tmp_path / "forged.npz"
    write_policy_file(path)
    _forge_header(path, "Q.npy", (10**12, 1681, 3))
    reason = policy_why(path)
    assert "header claims shape (1000000000000, 1681, 3)" in reason and "truncated or forged" in reason


def test_a_member_that_is_not_a_table_and_an_archive_too_big_are_refused(tmp_path):
    """a policy archive with a member that is not an .npy table, or claiming 3 GiB: refused naming the member or the
    bytes."""
    path = tmp_path / "extra.npz"
    write_policy_file(path)
    with zipfile.ZipFile(path, "a") as z:
        z.writestr("notes.txt", "hello")
    assert "member 'notes.txt' is not an .npy table" in policy_why(path)
    big = tmp_path / "claims.npz"
    write_policy_file(big)
    _claim_size(big, 3 * 2**30)
    assert "the tables claim" in policy_why(big) and "at most 1073741824" in policy_why(big)


def _claim_size(path: Path, size: int) -> None:
    """patch the zip's central directory so its first member claims ``size`` bytes extracted (a zip bomb's claim)."""
    raw = bytearray(path.read_bytes())
    at = raw.index(b"PK\x01\x02")
    raw[at + 24:at + 28] = struct.pack("<I", size)
    path.write_bytes(bytes(raw))


def test_an_fmu_claiming_gigabytes_extracted_is_refused_before_extraction(tmp_path, monkeypatch):
    """an FMU whose archive claims 3 GiB extracted (a zip bomb): `FMUFileError` before extraction, nothing extracted."""
    import tempfile

    path = tmp_path / "bomb.fmu"
    path.write_bytes(find_fmu("strip").read_bytes())
    _claim_size(path, 3 * 2**30)
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    with pytest.raises(FMUFileError, match="claim 3221"):
        Plant(path)
    assert not any(folder.iterdir())  # nothing was extracted


def _edit_record(src: Path, dst: Path, **fields) -> None:
    meta, data = read_policy(src)
    write_policy(dst, {**meta, **fields}, data)


@pytest.mark.parametrize("field, value, message", [
    pytest.param("command_delay", "x", "command_delay = 'x'", id="a checkpoint's command_delay a string"),
    pytest.param("command_delay", 7, "command_delay = 7", id="a checkpoint's command_delay 7 periods"),
    pytest.param("train_config", [1, 2], "train_config", id="a checkpoint's settings a list"),
    pytest.param("history", {"return": ["a", "b"], "steps": [1, 2], "success": [0, 1]}, "history",
                 id="a checkpoint's history of strings"),
    pytest.param("history", {}, "history: expected return, steps, success", id="a checkpoint's history empty"),
    pytest.param("history", {"return": [1e308 * 10, 1], "steps": [1, 2], "success": [0, 1]}, "history",
                 id="a checkpoint's history of inf"),
    pytest.param("fmu_parameters", [1], "fmu_parameters", id="a checkpoint's FMU parameters a list"),
    pytest.param("checkpoint_episode", 3.5, "checkpoint_episode = 3.5", id="a checkpoint's episode 3.5"),
])
def test_a_checkpoint_with_a_field_of_another_type_is_refused_naming_it(valid, tmp_path, field, value, message):
    path = tmp_path / "checkpoint.npz"
    _edit_record(valid["checkpoint"], path, **{field: value})
    with pytest.raises(PolicyFileError, match=message.replace("(", r"\(").replace("[", r"\[")):
        read_checkpoint(path)


def test_a_checkpoint_of_a_policy_of_another_task_or_layout_is_refused(valid, tmp_path):
    """a checkpoint of another task, or for the strip's 38 nozzles checked against the surface: refused naming both."""
    path = tmp_path / "checkpoint.npz"
    _edit_record(valid["checkpoint"], path, task="conveying")
    assert "not for 'stabilization'" in read_checkpoint_reason(path, TrainConfig.paper("stabilization", trials=4))
    assert "for 38 nozzles, not for the surface layout's 96" in why_refused(valid["checkpoint"], fmu="surface")


def read_checkpoint_reason(path, cfg) -> str:
    with pytest.raises(PolicyFileError) as info:
        read_checkpoint(path, cfg)
    return str(info.value)


def test_a_policy_for_another_layout_is_refused_by_the_one_reader(valid):
    """a policy for the strip loaded for the surface, or for another task: refused by `load_policy` naming both."""
    reason = policy_why(valid["policy"], fmu_layout("surface"), task="stabilization")
    assert "a policy for 38 nozzles, not for the surface layout's 96" in reason
    assert "a policy for task 'stabilization', not for 'conveying'" in policy_why(valid["policy"], task="conveying")


@pytest.mark.parametrize("edit, message", [
    pytest.param(lambda s: {**s, "reading": ["weak"]}, "reading.fmu_parameters", id="a run's reading a list"),
    pytest.param(lambda s: {**s, "task": ["stabilization"]}, "unknown task", id="a run's task a list"),
    pytest.param(lambda s: {**s, "controller": 3}, "controller '3'", id="a run's controller a number"),
    pytest.param(lambda s: {**s, "reading": {"fmu_parameters": {"m": "heavy"}}}, "parameter m = 'heavy'",
                 id="a run's FMU parameter a string"),
])
def test_a_run_folder_whose_summary_has_a_field_of_another_type_is_refused(valid, tmp_path, edit, message):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(valid["run"], run)
    summary = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(json.dumps(edit(summary)))
    assert message in why_refused(run)


def test_a_layout_with_a_non_finite_position_or_an_empty_area_is_refused(valid, tmp_path):
    """a layout with a nozzle at x = nan, or an area of zero width: refused naming the nozzle or the area."""
    data = json.loads(valid["layout"].read_text())
    bad = tmp_path / "nan.json"
    data["nozzles"][3]["x"] = float("nan")
    bad.write_text(json.dumps(data))
    assert "nozzle 4: x and y must be finite" in Layout.why_refused(bad)
    data = json.loads(valid["layout"].read_text())
    data["area"]["x_max"] = data["area"]["x_min"]
    bad.write_text(json.dumps(data))
    assert "expected finite x_min < x_max" in Layout.why_refused(bad)


def test_a_text_file_larger_than_its_kind_holds_is_refused_before_it_is_read(tmp_path):
    """a sweep file of 16 MiB + 1 byte: refused from its size before it is read."""
    from airjet_ctrl.readers import MAX_TEXT_BYTES

    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(MAX_TEXT_BYTES + 1)  # sparse: costs no disk
    assert f"holds at most {MAX_TEXT_BYTES}" in why_refused(big)


@pytest.mark.parametrize("arrays, message", [
    pytest.param({"along": np.arange(3.0), "lateral": np.arange(3.0)}, "no table force",
                 id="a thrust map without force"),
    pytest.param({"along": np.arange(3.0), "lateral": np.arange(2.0), "force": np.ones((2, 3, 3, 2))},
                 "expected along (A,)", id="a thrust map of mismatched shapes"),
    pytest.param({"along": np.array([0.0, 2, 1]), "lateral": np.arange(2.0), "force": np.ones((2, 3, 2, 2))},
                 "ascending", id="a thrust map with offsets not ascending"),
    pytest.param({"along": np.arange(3.0), "lateral": np.arange(2.0), "force": np.full((2, 3, 2, 2), np.inf)},
                 "nan or inf", id="a thrust map of inf"),
])
def test_a_thrust_map_that_is_not_one_is_refused_naming_what_is_wrong(tmp_path, arrays, message):
    path = tmp_path / "map.npz"
    np.savez(path, **arrays)
    assert message in ThrustMap.why_refused(path)


# ---- airjet check -------------------------------------------------------------------------------------------------


def _airjet(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "co_sim.cli", *argv], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)


def test_airjet_check_says_each_files_verdict_and_exits_2_with_one_line_if_any_is_refused(valid, tmp_path):
    """`airjet check` on files of every kind, one truncated: each verdict on stdout (the API's reason word for word),
    one line on stderr, exit 2."""
    truncated = tmp_path / "policy.npz"
    truncated.write_bytes(valid["policy"].read_bytes()[:500])
    ok = _airjet("check", *map(str, valid.values()))
    assert ok.returncode == 0 and ok.stdout.count(": accepted") == len(valid), ok
    bad = _airjet("check", str(valid["policy"]), str(truncated))
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "airjet check: error: 1 of 2 file(s) refused (the reasons are above, on stdout)"], bad
    lines = bad.stdout.strip().splitlines()
    assert lines[0].endswith("policy: accepted")
    # the same reason the API gives, word for word
    assert lines[1] == f"{truncated}: policy: refused: {policy_why(truncated)}"
    mismatch = _airjet("check", str(valid["policy"]), "--fmu", "surface")
    assert mismatch.returncode == 2 and "not for the surface layout's 96" in mismatch.stdout


# ---- the readers fuzzed ---------------------------------------------------------------------------------------------

@pytest.mark.filterwarnings("ignore")
def test_the_readers_fuzzed_accept_or_refuse_with_their_error_and_nothing_else(valid, tmp_path, fuzz_examples):
    """the readers fuzzed (files of every kind from tests/hostile_files.py, under ulimit -v 4 GiB): accepted and
    loadable, or refused in one line; nothing else escapes."""
    examples = fuzz_examples(200)  # --hypothesis-profile nightly: 20,000
    counts = {"accepted": 0, "refused": 0}

    @settings(max_examples=examples, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(case=hostile_files(valid, tmp_path))
    def run(case):
        kind, path = case
        reason = why_refused(path, kind)  # anything but an AirJetError escaping is a failure of the example
        assert reason is None or (isinstance(reason, str) and reason and "\n" not in reason), reason
        if reason is None:  # accepted: the reader that uses it loads it too
            counts["accepted"] += 1
            {"policy": lambda: load_policy(path, fmu_layout("strip")), "checkpoint": lambda: read_checkpoint(path),
             "run": lambda: load_runs(path), "layout": lambda: Layout.from_json(path),
             "thrust-map": lambda: ThrustMap.load(path)}.get(kind, lambda: None)()
        else:
            counts["refused"] += 1
        shutil.rmtree(path.parent)

    with address_space(MEMORY_BOUND):
        run()
    print(f"\nreaders fuzzed: {examples} examples: {counts}")
    assert counts["accepted"] > 0 and counts["refused"] > 0


def test_a_refused_file_raises_the_readers_one_error_kind(valid, tmp_path):
    """random bytes given as a policy, a checkpoint, a thrust map or an FMU: each reader's own error kind, nothing
    else."""
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04garbage")
    for reader in (lambda: load_policy(bad), lambda: read_checkpoint(bad), lambda: ThrustMap.load(bad)):
        with pytest.raises(FileFormatError):
            reader()
    with pytest.raises(AirJetError):
        Plant(bad)


# ---- the classes a hostile review found (2026-12-21): each case crashed, hung, tracebacked or was accepted -------


def _forged(valid, tmp_path, name, meta=None, tables=None) -> Path:
    """The valid policy (or, for name starting "local", a SOaN policy of the surface) with record fields and tables
    replaced, the checksum made anew."""
    meta0, data0 = read_policy(valid["policy"])
    write_policy(tmp_path / name, {**meta0, **(meta or {})}, {**data0, **(tables or {})})
    return tmp_path / name


@pytest.mark.parametrize("meta, tables, message", [
    pytest.param({"tiling": {"names": ["y", "dy"], "low": [0, -1], "high": [19, 1], "sizes": [2**62 + 1, 4]}},
                 {"Q": np.zeros((10, 4, 3))}, "make 18446744073709551620 states",
                 id="a tiling whose state count wraps around in int64 to 4"),
    pytest.param({"tiling": {"names": ["y", "dy"], "low": [0, -1], "high": [19, 1], "sizes": [41.5, 41]}}, None,
                 "sizes = [41.5, 41]: expected a list of whole numbers", id="a tiling of 41.5 cells"),
    pytest.param({"tiling": {"names": ["y", "dy"], "low": [10**400, -1], "high": [19, 1], "sizes": [41, 41]}},
                 None, "a number too large for a float", id="a tiling bound of 400 digits"),
    pytest.param({"task": ["stabilization"]}, None, "task = ['stabilization']: expected a name",
                 id="a record's task a list"),
    pytest.param({"reading": {"fmu_parameters": {"K": 10**400}}}, None, "reading.fmu_parameters",
                 id="a record's FMU parameter of 400 digits"),
    pytest.param({"command_delay": float("inf")}, None, "command_delay = inf", id="a record's command_delay inf"),
    pytest.param({"train_config": [1]}, None, "train_config = [1]: expected a table", id="a record's settings a list"),
    pytest.param(None, {"Q": np.zeros((10, 1681, 3), complex)}, "holds complex128 values",
                 id="complex Q (numpy's ComplexWarning on stderr before)"),
    pytest.param(None, {"Q": np.zeros((10, 1681, 3), "U3")}, "holds <U3 values", id="Q of strings"),
])
def test_a_forged_policy_of_each_class_the_review_found_is_refused(valid, tmp_path, meta, tables, message):
    path = _forged(valid, tmp_path, "forged.npz", meta, tables)
    assert message in policy_why(path, fmu_layout("strip"))


def test_local_policies_with_actions_or_rule_values_out_of_range_are_refused(tmp_path):
    """a SOaN policy whose last greedy actions are 99, whose rule holds inf, or a distributed-Q policy of actions 99
    (an out-of-bounds read in the C step before): refused naming the table."""
    from airjet_ctrl.learners import DistributedQ
    from airjet_ctrl.local import N_LOCAL_OBS, OptionsController
    from co_sim.studies.training import make_local_controller

    layout = fmu_layout("surface")
    make_local_controller("soan", layout).save(tmp_path / "soan.npz")
    OptionsController(DistributedQ(layout.n_nozzles, N_LOCAL_OBS, 3), layout).save(tmp_path / "distributed-q.npz")
    for algo in ("soan", "distributed-q"):
        assert policy_why(tmp_path / f"{algo}.npz", layout) is None
    meta, data = read_policy(tmp_path / "soan.npz")
    write_policy(tmp_path / "lg.npz", meta, {**data, "last_greedy": np.full_like(data["last_greedy"], 99)})
    params = data["soan_params"].astype(float)
    params[4] = np.inf
    write_policy(tmp_path / "rule.npz", meta, {**data, "soan_params": params})
    meta, data = read_policy(tmp_path / "distributed-q.npz")
    write_policy(tmp_path / "pol.npz", meta, {**data, "policy": np.full_like(data["policy"], 99)})
    assert "last_greedy: expected actions, whole numbers in [-1, 3)" in policy_why(tmp_path / "lg.npz", layout)
    assert "table soan_params holds 1 non-finite value" in policy_why(tmp_path / "rule.npz", layout)
    assert "policy: expected actions, whole numbers in [-1, 3)" in policy_why(tmp_path / "pol.npz", layout)


@pytest.mark.parametrize("text, message", [
    pytest.param("[" * 100000 + "]" * 100000, "RecursionError", id="a layout nested 100,000 deep"),
    pytest.param('{"area": {"x_min": 1' + "0" * 400 + ', "x_max": 1, "y_min": 0, "y_max": 1}}',
                 "'area' must hold numbers", id="a layout bound of 400 digits (OverflowError before)"),
    pytest.param('{"area": {"x_min": ' + "9" * 5000 + "}}", "ValueError", id="a layout integer of 5000 digits"),
])
def test_a_layout_nested_too_deep_or_with_numbers_no_float_holds_is_refused(tmp_path, text, message):
    path = tmp_path / "layout.json"
    path.write_text(text)
    assert message in Layout.why_refused(path)


def test_a_layout_axis_of_another_type_and_a_sweep_nested_too_deep_are_refused(valid, tmp_path):
    """a nozzle's axis a list (a TypeError before); a sweep file nested 50,000 deep (a 3000-line RecursionError)."""
    data = json.loads(valid["layout"].read_text())
    data["nozzles"][0]["axis"] = []
    (tmp_path / "axis.json").write_text(json.dumps(data))
    assert "nozzle 1: axis must be 'x' or 'y'" in Layout.why_refused(tmp_path / "axis.json")
    (tmp_path / "deep.toml").write_text("a = " + "[" * 50000 + "]" * 50000)
    assert "RecursionError" in why_refused(tmp_path / "deep.toml")
    (tmp_path / "big.toml").write_text(f'[sweep]\ntask = "stabilization"\ncontroller = "q"\nalpha = {"9" * 5000}\n')
    assert "not a sweep file AirJet reads" in why_refused(tmp_path / "big.toml")


def test_a_fifo_or_a_device_given_as_a_file_is_refused_without_reading_it(valid, tmp_path):
    """a FIFO named .npz (which blocked airjet check forever) and /dev/zero behind a .npz name or as --fmu (which
    filled memory): refused as not a regular file, at once."""
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.npz"
    zero.symlink_to("/dev/zero")
    for path in (fifo, zero):
        assert "not a regular file" in why_refused(path)
    assert "not a regular file" in why_refused(valid["policy"], fmu="/dev/zero")


def test_a_run_folder_with_rows_of_other_lengths_or_a_huge_field_is_refused(valid, tmp_path):
    """trajectory.csv with a short row (its run label None: an AttributeError in animate before) or a field over
    csv's 131,072-character limit (a csv.Error traceback before)."""
    for name, edit in (("short", lambda lines: lines[:2] + ["1,2,3"] + lines[3:]),
                       ("huge", lambda lines: lines[:2] + [lines[2] + "x" * 200000] + lines[3:])):
        run = tmp_path / name
        shutil.copytree(valid["run"], run)
        lines = (run / "trajectory.csv").read_text().splitlines()
        (run / "trajectory.csv").write_text("\n".join(edit(lines)) + "\n")
        reason = why_refused(run)
        assert ("line 3: not the" in reason) if name == "short" else ("field larger than field limit" in reason)


def _rezip(src: Path, dst: Path, edit_md=None, drop=(), extra=()) -> Path:
    with zipfile.ZipFile(src) as z:
        members = {m: z.read(m) for m in z.namelist() if m not in drop}
    if edit_md is not None:
        members["modelDescription.xml"] = edit_md(members["modelDescription.xml"].decode()).encode()
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as z:
        for name, blob in [*members.items(), *extra]:
            z.writestr(name, blob)
    return dst


@pytest.mark.parametrize("edit, message", [
    pytest.param(lambda s: s.replace('<ScalarVariable name="K" ', '<ScalarVariable name="valve[1]" '),
                 "variable 'valve[1]' is declared twice", id="an FMU declaring valve[1] twice"),
    pytest.param(lambda s: s.replace('modelIdentifier="AirJetStrip"', 'modelIdentifier="Other"', 1),
                 "cannot be loaded", id="an FMU whose binary is not its modelIdentifier's (fmpy's Exception before)"),
    pytest.param(lambda s: s.replace('valueReference="32"', 'valueReference="99999999999"', 1),
                 "expected 0 .. 2^32 - 1", id="a value reference past 32 bits (an OverflowError before)"),
    pytest.param(lambda s: s.replace('stepSize="0.01"', 'stepSize="inf"'), "no DefaultExperiment stepSize in ]0, 1] s",
                 id="an FMU of period inf (accepted before)"),
    pytest.param(lambda s: s.replace('<ScalarVariable name="valve[38]"', '<ScalarVariable name="valve[99]"'),
                 "valve variables, but its layout (strip) has 38", id="valves that are not the layout's"),
])
def test_an_fmu_whose_model_description_does_not_fit_airjet_is_refused_and_its_extraction_removed(
        tmp_path, monkeypatch, edit, message):
    import tempfile

    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    path = _rezip(find_fmu("strip"), tmp_path / "odd.fmu", edit_md=edit)
    assert message in why_refused(path)
    assert not list(folder.iterdir())


def test_an_fmu_with_an_encrypted_member_is_refused_as_damaged(tmp_path):
    """a member flagged encrypted (zipfile's RuntimeError before) or of an unknown compression method
    (NotImplementedError before): FMUFileError, nothing left extracted."""
    path = _rezip(find_fmu("strip"), tmp_path / "enc.fmu", extra=[("documentation/x.txt", b"secret")])
    raw = bytearray(path.read_bytes())
    name = b"documentation/x.txt"
    for sig, flag_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):  # the local and the central header of the member
        at = next(i for i in range(len(raw)) if raw.startswith(sig, i)
                  and raw[i + (30 if sig == b"PK\x03\x04" else 46):].startswith(name))
        raw[at + flag_at] |= 1  # the "encrypted" bit
    path.write_bytes(bytes(raw))
    assert "a damaged FMU archive (RuntimeError" in why_refused(path)


def test_a_run_whose_times_do_not_increase_and_a_layout_named_by_a_table_are_refused(valid, tmp_path):
    """trajectory.csv with t_s = nan or going back (accepted before), a layout whose name is a table (read as its
    repr before): refused naming the field."""
    import csv

    for name, t in (("tnan", "nan"), ("tback", "0")):
        run = tmp_path / name
        shutil.copytree(valid["run"], run)
        with open(run / "trajectory.csv", newline="") as f:
            rows = list(csv.reader(f))
        rows[3][rows[0].index("t_s")] = t
        with open(run / "trajectory.csv", "w", newline="") as f:
            csv.writer(f).writerows(rows)
        assert "t_s must be finite and increase" in why_refused(run), name
    data = json.loads(valid["layout"].read_text())
    (tmp_path / "named.json").write_text(json.dumps({**data, "name": {"x": 1}}))
    assert "'name' must be a string" in Layout.why_refused(tmp_path / "named.json")


def test_a_stop_inside_fmpys_load_leaves_the_working_directory_as_it_was(tmp_path, monkeypatch):
    """fmpy works in the FMU's binaries folder while it loads the library; a stop (or any error) then left the
    process there, in a folder the plant then removed (the next os.getcwd() failed: seen in CI after the fuzzer)."""
    import co_sim.core.plant as plant

    def stopped_inside(*args, **kwargs):
        os.chdir(tmp_path)
        raise KeyboardInterrupt

    monkeypatch.setattr(plant, "FMU2Slave", stopped_inside)
    cwd = os.getcwd()
    with pytest.raises(KeyboardInterrupt):
        Plant("strip")
    assert os.getcwd() == cwd


def test_every_kind_has_out_of_range_edits_and_each_is_refused(valid, tmp_path):
    """For every kind of file, each edit of tests/hostile_files.py's OUT_OF_RANGE (well-formed, checksummed anew, a
    finite value out of its range: Q = 1e30, episodes = 10**12, a nozzle at 1e300 mm, K = 1e30 in a serialized
    state, a frequency of 2 in a learning FMU's tables): refused by its why_refused, naming why."""
    from hostile_files import OUT_OF_RANGE, out_of_range

    assert set(OUT_OF_RANGE) == set(KINDS)
    accepted = []
    for kind, edits in OUT_OF_RANGE.items():
        for which, edit in enumerate(edits):
            home = tmp_path / f"{kind}-{which}"
            home.mkdir()
            dst = home / valid[kind].name
            if kind == "run":
                shutil.copytree(valid[kind], dst)
            out_of_range(kind, valid[kind], dst, which)
            why = why_refused(dst, kind)
            if why is None:
                accepted.append(f"{kind}: {edit}")
    assert accepted == [], "\n".join(accepted)


def test_a_serialized_state_and_a_tables_file_are_checked_by_airjet_check(valid, tmp_path):
    """`airjet check` on a state file (told by .fmustate) and a learning FMU's tables file (.bin): accepted whole;
    truncated, of another FMU, or with a checksum that does not match: refused in one line each, exit 2."""
    from co_sim.core.plant import read_state_file

    assert read_state_file(valid["fmu-state"]) == valid["fmu-state"].read_bytes()
    cut = tmp_path / "cut.fmustate"
    cut.write_bytes(valid["fmu-state"].read_bytes()[:-9])
    flipped = tmp_path / "flip.fmustate"
    raw = bytearray(valid["fmu-state"].read_bytes())
    raw[150] ^= 0xFF
    flipped.write_bytes(bytes(raw))
    short = tmp_path / "short.bin"
    short.write_bytes(valid["tables"].read_bytes()[:-1])
    assert "checksum mismatch" in why_refused(flipped)
    assert "of another layout or build" in why_refused(valid["fmu-state"], fmu="surface") or \
        "another layout or build" in why_refused(valid["fmu-state"], fmu="surface")
    assert "bytes; a tables file of the learning FMU (96 cells) of this build is" in why_refused(short)
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "check", str(valid["fmu-state"]), str(valid["tables"]),
                        str(cut), str(short)], capture_output=True, text=True, cwd=ROOT)
    lines = r.stdout.splitlines()
    assert r.returncode == 2 and lines[0].endswith("fmu-state: accepted") and lines[1].endswith("tables: accepted")
    assert "refused" in lines[2] and "refused" in lines[3], r.stdout
