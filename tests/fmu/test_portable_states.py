"""Portable serialized FMU states: a versioned format of explicit little-endian fields.

A state serialized by one build continues on another whose struct layout differs (the same
model compiled with ``-DAIRJET_LAYOUT_PROBE``, a padding field in front of the model data: the
earlier format, a copy of the struct, fails there); the cross-machine round trips (x86_64 and
aarch64 under qemu) are in ``tests/fmu/test_release.py``.  A state of another format version, of
another layout or build (GUID / token), or a damaged one is refused with a message saying which.
"""

from __future__ import annotations

import struct
import subprocess
import zipfile

import numpy as np
import pytest
from conftest import compile_harness, fmu_path
from fmpy import read_model_description

from co_sim import REAL_OUTPUTS, Plant
from co_sim.core.errors import FMIError


def _harness(tmp_path):
    return compile_harness("state_harness.c", tmp_path / "state_harness")


def test_a_state_continues_on_a_build_with_another_struct_layout(tmp_path):
    """A state serialized by the surface FMU, restored by the same model built with another struct layout: the same
    trajectory."""
    path = fmu_path("surface")
    md = read_model_description(str(path))
    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path / "fmu")
    src = tmp_path / "fmu" / "sources"
    probe = tmp_path / "probe.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-DAIRJET_LAYOUT_PROBE=3",
                    f"-I{src}", *map(str, sorted(src.glob("*.c"))), "-o", str(probe), "-lm"], check=True)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    groups = [["x0", "y0"], [f"valve[{i + 1}]" for i in range(96)], list(REAL_OUTPUTS),
              [f"sensor[{j + 1}]" for j in range(100)]]
    (tmp_path / "vr.txt").write_text("\n".join(f"{len(g)} " + " ".join(str(vr[n]) for n in g) for g in groups))
    exe, state = _harness(tmp_path), tmp_path / "state.bin"
    lib = tmp_path / "fmu" / "binaries" / "linux64" / "AirJetSurface.so"
    whole = subprocess.run([str(exe), str(lib), md.guid, str(tmp_path / "vr.txt"), "save", str(state), "100"],
                           capture_output=True, text=True, check=True).stdout.split()
    moved = subprocess.run([str(exe), str(probe), md.guid, str(tmp_path / "vr.txt"), "load", str(state), "100"],
                           capture_output=True, text=True)
    assert moved.returncode == 0, moved.stderr
    assert whole == moved.stdout.split()  # bit for bit
    assert abs(float(whole[0]) - 0.0075) > 1e-4


def _state(p: Plant) -> bytearray:
    p.reset()
    p.step(np.ones(p.layout.n_nozzles))
    return bytearray(p.serialize_state(p.save_state()))


def _fnv(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def _resealed(data: bytearray) -> bytearray:
    """The state with its checksum made right again (so only the change is wrong)."""
    data[-8:] = struct.pack("<Q", _fnv(bytes(data[:-8])))
    return data


def _version(v):
    def change(d):
        d[16:20] = struct.pack("<I", v)
        return _resealed(d)
    return change


def _format_2(d):
    d[:16] = b"AirJetState/2".ljust(16, b"\0")
    return d


def _guid(d):
    d[56:104] = b"{00000000-0000-0000-0000-000000000000}".ljust(48, b"\0")
    return _resealed(d)


def _flip(d):
    d[300] ^= 0x40
    return d


@pytest.mark.parametrize("case, change, message", [
    ("serialized state of format version 4", _version(4), r"format version 4; this FMU reads version 3"),
    ("serialized state of the struct-layout format (version 2)", _format_2, r"format version 2 \(the struct-layout"),
    ("serialized state of another layout or build (GUID)", _guid,
     r"a state of AirJetSurface with GUID \{00000000-0000.*\(another layout or build\)"),
    ("serialized state with one flipped bit", _flip, r"checksum mismatch, the state is corrupted"),
])
def test_a_state_of_another_version_layout_or_damaged_is_refused_saying_which(case, change, message):
    with Plant("surface") as p:
        data = change(_state(p))
        with pytest.raises(FMIError) as info:
            p.deserialize_state(bytes(data))
        assert info.value.status == 3
        assert any(__import__("re").search(message, line) for line in info.value.log), info.value.log
        p.reset()
        p.step(np.zeros(p.layout.n_nozzles))  # the instance goes on


def test_the_format_is_its_documented_fields():
    """Header fields at their documented offsets, little-endian (the format's description in instance.c)."""
    with Plant("surface") as p:
        data = _state(p)
        guid = p.model_description.guid
    assert data[:16].rstrip(b"\0") == b"AirJetState"
    assert struct.unpack("<II", data[16:24]) == (3, 2)
    assert data[24:56].rstrip(b"\0") == b"AirJetSurface" and data[56:104].rstrip(b"\0") == guid.encode()
    payload = struct.unpack("<I", data[104:108])[0]
    assert len(data) == 108 + payload + 8 and struct.unpack("<Q", data[-8:])[0] == _fnv(bytes(data[:-8]))
