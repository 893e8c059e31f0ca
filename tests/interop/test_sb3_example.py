"""examples/sb3_ppo.py, the Stable-Baselines3 example: valid Python always; importable (its names resolve, nothing
runs or downloads) where the [sb3] extra is installed.  Its numbers are measured by hand (docs/MASTER.md).
examples/record_video.py: run where RecordVideo's writer (moviepy) is installed."""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sb3_ppo.py"


def test_the_example_is_valid_python_and_runs_nothing_on_import():
    tree = ast.parse(EXAMPLE.read_text(encoding="utf-8"), filename=str(EXAMPLE))
    top = [type(n).__name__ for n in tree.body]
    assert set(top) <= {"Expr", "ImportFrom", "Import", "Assign", "AnnAssign", "FunctionDef", "If"}, top
    guard = tree.body[-1]
    assert isinstance(guard, ast.If) and "__main__" in ast.unparse(guard.test)


def test_the_example_imports_where_stable_baselines3_is_installed(monkeypatch):
    pytest.importorskip("stable_baselines3", reason="the [sb3] extra (pip install -e '.[sb3]')")
    spec = importlib.util.spec_from_file_location("sb3_ppo", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert callable(module.main) and module.EVAL_SEED == 10_000


def test_the_record_video_example_writes_an_mp4_where_moviepy_is_installed(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo's writer (pip install moviepy, or the [sb3] extra)")
    script = EXAMPLE.parent / "record_video.py"
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "video"), "40"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    videos = sorted((tmp_path / "video").glob("stabilization-dvf-episode-0.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
