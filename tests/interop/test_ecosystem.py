"""Sweeps (local pool and a real Dask cluster), and the Gymnasium and PettingZoo environments."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest
from conftest import ROOT, local_cluster

SWEEP = """
[sweep]
task = "conveying-local"
controller = ["q", "soan"]
episodes = 6
seed = [1, 2]
"""


def _table(path):
    return [row for row in csv.DictReader(open(path))]


def test_dask_local_cluster_sweep_equals_the_local_pool(tmp_path):
    """The same rows from two processes (seeds batched), one process with every run alone, and Dask."""
    pytest.importorskip("dask.distributed")
    from co_sim.studies.sweep import sweep

    cfg = tmp_path / "sweep.toml"
    cfg.write_text(SWEEP)
    local = sweep(cfg, tmp_path / "local", jobs=2)
    sweep(cfg, tmp_path / "one", jobs=1, batch=1)  # one process, every run alone: no batch at all
    with local_cluster(tmp_path / "dask-space", n_workers=2, threads_per_worker=1) as cl:
        on_dask = sweep(cfg, tmp_path / "dask", scheduler=cl.scheduler_address)
    assert len(local) == 4 and all(r["status"] == "ok" for r in local)
    assert _table(tmp_path / "local" / "results.csv") == _table(tmp_path / "dask" / "results.csv")
    assert _table(tmp_path / "local" / "results.csv") == _table(tmp_path / "one" / "results.csv")
    assert on_dask == local
    assert (tmp_path / "local" / "sweep_controller.png").exists() and (tmp_path / "local" / "sweep_seed.png").exists()


def _run_settings_failing_for_seed_2(settings):  # picked up by the forked workers (see the test below)
    from co_sim.core.errors import InputError

    if any(s["seed"] == 2 for s in settings):
        raise InputError("seed 2 fails on purpose")
    return [{"success_pct": 0.0, "mean_return": 0.0, "steps": 1} for _ in settings]


def test_a_failing_run_is_retried_once_and_reported(tmp_path, monkeypatch):
    """A run that raises in its worker is tried once more, then its row says "failed twice" (it is not dropped).

    Seeds 1 and 2 go in one batch; when it fails, each runs alone once more, so seed 1 is not lost with seed 2.
    """
    import co_sim.studies.sweep
    from co_sim.studies.sweep import sweep

    monkeypatch.setattr(co_sim.studies.sweep, "run_settings", _run_settings_failing_for_seed_2)
    _run_settings_failing_for_seed_2.__module__ = __name__
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[sweep]\ntask = "conveying-local"\ncontroller = "q"\nepisodes = 2\nseed = [1, 2]\n')
    rows = sweep(cfg, tmp_path / "out", jobs=1)
    assert [r["status"] for r in rows][0] == "ok"
    assert rows[1]["status"].startswith("failed twice: InputError: seed 2 fails") and rows[1]["attempts"] == 2
    assert len(_table(tmp_path / "out" / "results.csv")) == 2  # the failed run is in the table, not dropped


@pytest.mark.parametrize("text,message", [
    ('[sweep]\ntask = "conveying-local"\ncontroller = "q"\nlambda = 3\n', "unknown key 'lambda' (= 3)"),
    ('[sweep]\ntask = "juggling"\ncontroller = "q"\n', "task = 'juggling'"),
    ('[sweep]\ntask = "conveying"\ncontroller = "soan"\n', "controller 'soan' for conveying"),
    ("[sweep\n", "not valid TOML"),
])
def test_bad_sweep_files_are_refused(tmp_path, text, message):
    from co_sim.studies.sweep import SweepConfigError, load_sweep

    cfg = tmp_path / "s.toml"
    cfg.write_text(text)
    with pytest.raises(SweepConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_sweep(cfg)


def test_gymnasium_env_passes_the_checker():
    from gymnasium.utils.env_checker import check_env

    from co_sim.interop.envs import AirJetEnv

    env = AirJetEnv("conveying")
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3, options={"start": {"vx0": -20}})
    assert obs.shape == (6,) and obs[3] == pytest.approx(-20)
    obs2, r, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(r, float) and not truncated
    env.close()


def test_pettingzoo_env_passes_the_parallel_api_test():
    from pettingzoo.test import parallel_api_test

    from co_sim.interop.envs import AirJetLocalParallelEnv

    env = AirJetLocalParallelEnv()
    parallel_api_test(env, num_cycles=100)
    obs, infos = env.reset(seed=0)
    assert len(obs) == 96 and all(0 <= o < 32 for o in obs.values())
    env.close()


def test_training_through_pettingzoo_equals_the_native_loop():
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "pettingzoo_training.py"), "8"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "same tables: True" in r.stdout


# long enough that a batch runs for seconds on the C learner path (40 episodes did on the Python path)
LONG_SWEEP = """
[sweep]
task = "conveying-local"
controller = ["q", "soan"]
episodes = 400
seed = [1, 2, 3]
"""


def _metrics(rows):
    return [{k: v for k, v in r.items() if k != "attempts"} for r in rows]


def test_a_local_worker_killed_mid_sweep_loses_no_run(tmp_path):
    """A local pool worker killed by SIGKILL at a random moment of a sweep: the sweep finishes, every run has its row,
    the table equals the undisturbed one, and the rows of the lost batch record their retry (attempts 2)."""
    import contextlib
    import os
    import random
    import signal
    import time

    import psutil

    cfg = tmp_path / "sweep.toml"
    cfg.write_text(LONG_SWEEP)
    cmd = [sys.executable, "-m", "co_sim.cli", "sweep", str(cfg), "--jobs", "2", "--out"]
    subprocess.run([*cmd, str(tmp_path / "calm")], check=True, capture_output=True, cwd=ROOT)
    proc = subprocess.Popen([*cmd, str(tmp_path / "hit")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and time.monotonic() < deadline and proc.poll() is None:
        workers = [c for c in psutil.Process(proc.pid).children(recursive=True) if "python" in c.name()]
        if len(workers) >= 2:
            time.sleep(random.Random().uniform(0.2, 1.0))  # a random moment while the batches run
            killed = workers[0].pid
            with contextlib.suppress(ProcessLookupError):
                os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    out, err = proc.communicate(timeout=300)
    assert killed is not None and proc.returncode == 0, err.decode()[-2000:]
    calm, hit = _table(tmp_path / "calm" / "results.csv"), _table(tmp_path / "hit" / "results.csv")
    assert len(hit) == 6 and all(r["status"] == "ok" for r in hit)
    assert _metrics(hit) == _metrics(calm)
    assert any(r["attempts"] == "2" for r in hit), hit


def test_a_dask_worker_killed_mid_sweep_loses_no_run(tmp_path):
    """A Dask LocalCluster worker process killed at a random moment of a batch it runs: the sweep finishes, the table
    equals the undisturbed one, and the rerun rows record it (attempts above 1)."""
    import os
    import random
    import signal
    import threading
    import time

    pytest.importorskip("dask.distributed")
    from co_sim.studies.sweep import sweep

    cfg = tmp_path / "sweep.toml"
    cfg.write_text(LONG_SWEEP)
    calm = sweep(cfg, tmp_path / "calm", jobs=2)
    with local_cluster(tmp_path / "dask-space", n_workers=2, threads_per_worker=1) as cl:
        pid_of = {n.worker_address: n.process.pid for n in cl.workers.values()}
        killed = []

        def busy():  # the workers running a batch now (the scheduler's view; read-only from this thread)
            return [a for a, ws in list(cl.scheduler.workers.items()) if ws.processing]

        def kill_a_busy_worker():
            deadline = time.monotonic() + 60
            while not busy() and time.monotonic() < deadline:
                time.sleep(0.01)
            time.sleep(random.Random().uniform(0.1, 0.5))  # a random moment early in its batch (each takes > 1 s)
            now = busy()
            if now:
                os.kill(pid_of[now[0]], signal.SIGKILL)
                killed.append(now[0])

        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        hit = sweep(cfg, tmp_path / "hit", scheduler=cl.scheduler_address)
        killer.join()
        assert killed, "no worker was busy when the killer looked: make the batches longer"
    assert len(hit) == 6 and all(r["status"] == "ok" for r in hit)
    assert _metrics(hit) == _metrics(calm)
    assert any(r["attempts"] > 1 for r in hit), hit
