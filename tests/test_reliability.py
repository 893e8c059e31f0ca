"""Reliability: instances in threads, memory (valgrind), sanitizers, and call-sequence fuzzing of the FMI 2.0 API."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import BUILD, ROOT, compile_harness, fmu_path

from co_sim import Plant


def _run(params: dict, n: int = 150) -> np.ndarray:
    with Plant("surface", params) as p:
        p.reset()
        rng = np.random.default_rng(params["seed"])
        rows = []
        for _ in range(n):
            p.step(rng.integers(-1, 2, 96))
            rows.append(p.outputs.copy())
    return np.array(rows)


def test_instances_in_threads_share_nothing():
    """Four instances with their own parameters, stepped concurrently, give their single-run results."""
    params = [{"seed": k, "x0": 5e-3 + 1e-3 * k, "y0": 7e-3, "m": 6.6e-6 * (1 + 0.1 * k)} for k in range(4)]
    alone = [_run(p) for p in params]
    together = [None] * 4

    def work(k):
        together[k] = _run(params[k])

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, together):
        assert np.array_equal(a, b)
    assert not np.array_equal(alone[0], alone[1])


VALGRIND = shutil.which("valgrind")


@pytest.mark.skipif(VALGRIND is None, reason="valgrind is not installed")
def test_valgrind_memcheck_1000_steps_and_200_instantiate_free_cycles(tmp_path):
    from fmpy import read_model_description

    exe = compile_harness("memcheck_harness.c", tmp_path / "memcheck_harness", debug=True)
    md = read_model_description(str(fmu_path("surface")))
    lib = BUILD / "fmu" / "surface" / "binaries" / "linux64" / "AirJetSurface.so"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    r = subprocess.run([VALGRIND, "--error-exitcode=99", "--leak-check=full",
                        "--errors-for-leak-kinds=definite,indirect",
                        str(exe), str(lib), md.guid, str(vr["valve[1]"]), str(vr["x"]), "1000", "200"],
                       capture_output=True, text=True, timeout=600)
    print("\n" + "\n".join(line for line in r.stderr.splitlines() if "ERROR SUMMARY" in line or "definitely" in line
                           or "in use at exit" in line))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in r.stderr
    assert "All heap blocks were freed" in r.stderr or "definitely lost: 0 bytes" in r.stderr


ASAN = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True).stdout.strip()


@pytest.mark.skipif(not os.path.isabs(ASAN), reason="gcc's AddressSanitizer runtime is missing")
def test_fmu_tests_pass_under_address_and_undefined_behaviour_sanitizers(tmp_path):
    """Build the FMUs (FMI 2.0 and 3.0) with -fsanitize=address,undefined and run the FMU test modules and both
    fuzzers against them."""
    subprocess.run([sys.executable, str(ROOT / "fmu_build" / "build.py"), "--out", str(tmp_path), "--sanitize"],
                   check=True, capture_output=True)
    ubsan = subprocess.run(["gcc", "-print-file-name=libubsan.so"], capture_output=True, text=True).stdout.strip()
    env = {**os.environ, "AIRJET_FMU_DIR": str(tmp_path), "LD_PRELOAD": f"{ASAN} {ubsan}",
           "ASAN_OPTIONS": "detect_leaks=0", "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1",
           "AIRJET_FUZZ3_EXAMPLES": "60"}  # FMI 3.0 fuzz: 60 examples here (150 in the plain run)
    tests = [str(ROOT / "tests" / "fmu" / f) for f in ("test_bad_input.py", "test_failures_and_state.py",
                                                      "test_physics.py", "test_fmu_fuzz.py", "test_handles.py",
                                                      "test_portable_states.py", "test_fmu3_fuzz.py")]
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        f"--basetemp={tmp_path / 'basetemp'}", *tests], env=env,
                       capture_output=True, text=True, timeout=900, cwd=ROOT)
    print("\n" + r.stdout.strip().splitlines()[-1])
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr


def test_training_killed_at_a_checkpoint_boundary_resumes_to_the_same_tables(tmp_path):
    """SIGKILL an `airjet train` process right after it wrote a given checkpoint (the child's own signal: its atomic
    checkpoint file), not after a sleep; --resume ends with the uninterrupted tables."""
    import csv
    import json
    import signal
    import time

    from airjet_ctrl.tabular import TabularController

    trials, every, target = 60, 5, 10
    airjet = str(Path(sys.executable).parent / "airjet")
    args = ["train", "--task", "stabilization", "--trials", str(trials), "--checkpoint-every", str(every),
            "--seed", "4", "--no-progress"]
    subprocess.run([airjet, *args, "--out", str(tmp_path / "whole")], check=True, capture_output=True)
    whole_summary = json.loads((tmp_path / "whole" / "summary.json").read_text())
    with open(tmp_path / "whole" / "history.csv") as f:
        whole_steps = [int(row["steps"]) for row in csv.DictReader(f)]
    assert len(whole_steps) == trials and sum(whole_steps) == whole_summary["train_steps"]
    cut = tmp_path / "cut"
    proc = subprocess.Popen([airjet, *args, "--out", str(cut)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = cut / "checkpoint.npz"
    deadline = time.time() + 120
    # the child says where it is by its checkpoint (written atomically: a read sees a whole file): the kill comes
    # as soon as it has written episode `target`'s, 50 episodes before the training's end
    while time.time() < deadline and proc.poll() is None:
        if ckpt.exists() and TabularController.load(ckpt).meta["checkpoint_episode"] >= target:
            break
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # the process was still running when it was killed, and training had not ended
    assert proc.returncode == -signal.SIGKILL, f"the training process ended by itself (exit {proc.returncode})"
    for final in ("policy.npz", "history.csv", "summary.json"):
        assert not (cut / final).exists(), f"{final} was written before the kill"
    killed_at = TabularController.load(ckpt).meta["checkpoint_episode"]
    assert target <= killed_at < trials and killed_at % every == 0, killed_at
    r = subprocess.run([airjet, *args, "--out", str(cut), "--resume"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # the resumed run trained exactly the episodes after the checkpoint: its own step count is theirs
    resumed_summary = json.loads((cut / "summary.json").read_text())
    assert resumed_summary["train_steps"] == sum(whole_steps[killed_at:]) < whole_summary["train_steps"]
    assert TabularController.load(ckpt).meta["checkpoint_episode"] == trials
    whole = TabularController.load(tmp_path / "whole" / "policy.npz").learners.Q
    resumed = TabularController.load(cut / "policy.npz").learners.Q
    print(f"\nkilled after the checkpoint of episode {killed_at} (waited for {target}); "
          f"resumed to {trials} ({resumed_summary['train_steps']} of {whole_summary['train_steps']} steps)")
    assert np.array_equal(whole, resumed)
    assert (cut / "history.csv").read_text() == (tmp_path / "whole" / "history.csv").read_text()
