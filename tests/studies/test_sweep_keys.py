"""Every learner hyper-parameter and open choice as a sweep key; results as CSV and Parquet with equal content."""

from __future__ import annotations

import math

import pytest

import co_sim.studies.sweep
import co_sim.studies.table1
import co_sim.studies.training
from co_sim.studies.sweep import load_sweep, read_results, run_settings, sweep

SOAN_AND_HYSTERETIC = """
[sweep]
task = "conveying-local"
episodes = 4
seed = 1

[[run]]
controller = "soan"
alpha_f = 0.01
[[run]]
controller = "soan"
alpha_f = 0.2
soan_bootstrap = "optimistic"
[[run]]
controller = "hysteretic"
beta = 0.005
[[run]]
controller = "hysteretic"
beta = 0.1
"""


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def test_a_sweep_over_alpha_f_and_beta_writes_csv_and_parquet_with_equal_content(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    cfg = tmp_path / "s.toml"
    cfg.write_text(SOAN_AND_HYSTERETIC)
    rows = sweep(cfg, tmp_path / "o", jobs=2, formats=("csv", "parquet"), progress=False)
    assert [r["status"] for r in rows] == ["ok"] * 4
    table = pq.read_table(tmp_path / "o" / "results.parquet")
    from_csv = read_results(tmp_path / "o" / "results.csv")
    assert table.column_names == list(from_csv[0])
    types = {f.name: str(f.type) for f in table.schema}
    assert types["alpha_f"] == types["beta"] == types["success_pct"] == "double"
    assert types["seed"] == types["steps"] == types["attempts"] == "int64" and types["soan_bootstrap"] == "string"
    from_parquet = table.to_pylist()
    assert len(from_parquet) == len(from_csv) == 4
    for a, b in zip(from_parquet, from_csv):
        assert all(_same(a[k], b[k]) for k in a), (a, b)
    assert [r["alpha_f"] for r in from_parquet] == [0.01, 0.2, None, None]
    assert [r["beta"] for r in from_parquet] == [None, None, 0.005, 0.1]
    # the values reached the runs: the reading's record of the SOaN runs holds them
    import json

    choices = [json.loads(r["reading_values"])["choices"] for r in from_csv[:2]]
    assert [c["soan_alpha_f"] for c in choices] == [0.01, 0.2]
    assert [c["soan_bootstrap"] for c in choices] == ["swung", "optimistic"]


def test_the_keys_reach_the_learners(tmp_path, monkeypatch):
    """beta, alpha_f, the SOaN variant, lambda, the trace threshold and the bias are the learners' own."""
    made = []
    real = co_sim.studies.training.make_local_controller

    def spy(*args, **kw):
        ctl = real(*args, **kw)
        made.append(ctl.learners)
        return ctl

    monkeypatch.setattr(co_sim.studies.training, "make_local_controller", spy)
    cfg = tmp_path / "s.toml"
    cfg.write_text(SOAN_AND_HYSTERETIC.replace("episodes = 4", "episodes = 1"))
    runs, _ = load_sweep(cfg)
    for r in runs:
        run_settings([r])
    soan1, soan2, hyst1, hyst2 = made
    assert (soan1.alpha_f, soan2.alpha_f) == (0.01, 0.2)
    assert (soan1.bootstrap_e, soan2.bootstrap_e) == (True, False)
    assert (hyst1.beta, hyst2.beta) == (0.005, 0.1)

    seen = []
    real_make = co_sim.studies.training.make_learning_controller

    def spy_broadcast(cfg, sim, n_runs=1):
        ctl = real_make(cfg, sim, n_runs)
        seen.append((cfg, ctl.learners.config))
        return ctl

    monkeypatch.setattr(co_sim.studies.training, "make_learning_controller", spy_broadcast)
    cfg.write_text('[sweep]\ntask = "conveying"\ncontroller = "qlambda"\nepisodes = 1\nlam = 0.3\n'
                   'trace_threshold = 0.01\nbias = 0.5\n')
    run_settings(load_sweep(cfg)[0])
    (train_cfg, learner_cfg), = seen
    assert (learner_cfg.lam, learner_cfg.trace_threshold, train_cfg.bias) == (0.3, 0.01, 0.5)


def test_open_choices_are_keys(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\ntask = "stabilization"\ncontroller = "pvf"\nchoice.kick_mm_s = [0, 40]\n')
    runs, swept = load_sweep(cfg)
    assert swept == ["choice.kick_mm_s"] and \
        [co_sim.studies.sweep.run_choices(r)["kick_mm_s"] for r in runs] == [0.0, 40.0]
    rows = sweep(cfg, tmp_path / "o", jobs=1, progress=False)
    assert [r["choice.kick_mm_s"] for r in rows] == [0, 40]
    # the kick is applied: without one the static field's run differs from the pushed one
    assert rows[0]["mean_return"] != rows[1]["mean_return"]


def test_parquet_without_pyarrow_is_one_line(tmp_path, monkeypatch, capsys):
    """`airjet sweep --format parquet` without pyarrow: one line naming the extra to install, exit 2, no --out."""
    import builtins

    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kw):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\ntask = "stabilization"\ncontroller = "pvf"\n')
    from co_sim.cli import main

    assert main(["sweep", str(cfg), "--format", "parquet", "--out", str(tmp_path / "o")]) == 2
    assert "--format parquet needs pyarrow: pip install 'airjet[parquet]'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_grid_tables_make_one_grid_per_controller_over_the_shared_seeds():
    from conftest import ROOT

    runs, swept = load_sweep(ROOT / "examples" / "sweep_hyper.toml")
    soan = [r for r in runs if r["controller"] == "soan"]
    hysteretic = [r for r in runs if r["controller"] == "hysteretic"]
    assert len(soan) == 3 * 3 * 2 and len(hysteretic) == 3 * 3 and len(runs) == 27
    assert {(r["seed"], r["alpha_f"], r["soan_bootstrap"]) for r in soan} == {
        (s, a, b) for s in (1, 2, 3) for a in (0.01, 0.05, 0.2) for b in ("swung", "optimistic")}
    assert all("beta" not in r for r in soan) and all("alpha_f" not in r for r in hysteretic)
    assert set(swept) == {"seed", "alpha_f", "soan_bootstrap", "beta"}
