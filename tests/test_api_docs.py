"""The API reference (docs/api/, ``make docs``) builds with warnings as errors and holds its pages."""

from __future__ import annotations

import html
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytest.importorskip("sphinx", reason="sphinx is not installed (pip install -e '.[docs]')")
pytest.importorskip("numpydoc", reason="numpydoc is not installed (pip install -e '.[docs]')")


def _text(path: Path) -> str:
    """A built page's text: tags dropped, entities decoded."""
    return html.unescape(re.sub(r"<[^>]+>", "", path.read_text(encoding="utf-8")))


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("api-docs")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        "-d", str(out / ".doctrees"), str(ROOT / "docs" / "api"), str(out / "html")],
                       capture_output=True, text=True, cwd=ROOT, timeout=300, check=False)
    assert r.returncode == 0, f"sphinx-build -W failed:\n{r.stdout}\n{r.stderr}"
    assert time.perf_counter() - t0 < 120, "the docs build should stay well under a minute"
    return out / "html"


def test_module_pages(built):
    for package in ("airjet_ctrl", "co_sim"):
        modules = sorted(".".join(p.relative_to(ROOT / package).with_suffix("").parts)
                         for p in (ROOT / package).rglob("*.py") if not p.stem.startswith("_"))
        for module in modules:
            assert (built / "_autosummary" / f"{package}.{module}.html").is_file(), f"no page for {package}.{module}"
    plant = (built / "_autosummary" / "co_sim.core.plant.html").read_text(encoding="utf-8")
    assert 'id="co_sim.core.plant.Plant"' in plant
    assert 'id="co_sim.core.plant.Plant.step"' in plant
    # numpydoc turned the sections into field lists
    assert "Parameters" in _text(built / "_autosummary" / "co_sim.core.plant.html")
    ctrl = (built / "_autosummary" / "airjet_ctrl.controller.html").read_text(encoding="utf-8")
    assert 'id="airjet_ctrl.controller.Controller"' in ctrl
    # a re-exported name is documented once, at home, and linked from the re-exporting module
    errors = (built / "_autosummary" / "co_sim.core.errors.html").read_text(encoding="utf-8")
    assert 'id="co_sim.core.errors.FMIError"' in errors and 'id="co_sim.core.errors.AirJetError"' not in errors
    assert "airjet_ctrl.errors.html#airjet_ctrl.errors.AirJetError" in errors


def test_fmu_variable_table(built):
    sys.path.insert(0, str(ROOT / "fmu_build"))
    try:
        import json

        from airjet_gen.variables import variables
    finally:
        sys.path.remove(str(ROOT / "fmu_build"))
    text = _text(built / "fmu_variables.html")
    assert "AirJetStrip.fmu" in text and "AirJetSurface.fmu" in text
    for name in ("strip", "surface"):
        layout = json.loads((ROOT / "fmu_build" / "layouts" / f"{name}.json").read_text())
        for v in variables(layout):
            assert v.name in text, f"{name}: {v.name} missing"
    # the valve[1] row: its value reference, name, type, causality, variability, start, min, max, description
    row = re.search(r"<tr[^>]*>(?:(?!</tr>).)*valve\[1\](?:(?!</tr>).)*</tr>",
                    (built / "fmu_variables.html").read_text(encoding="utf-8"), re.DOTALL)
    assert row is not None
    cells = [html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
             for c in re.findall(r"<td[^>]*>(.*?)</td>", row[0], re.DOTALL)]
    assert cells[1:9] == ["valve[1]", "Integer", "input", "discrete", "0", "", "-1", "1"], cells
    assert cells[9].startswith("Valve a of nozzle 1 at (x, y) = (")


def test_cli_help(built):
    text = _text(built / "cli.html")
    for command in ("simulate", "train", "demo", "compare", "sweep", "fmu-info", "table1", "modelica-check"):
        assert f"airjet {command}" in text, command
    assert "usage: airjet simulate" in text
    for option in ("--task", "--controller", "--vx0", "--y0", "--duration", "--perturb", "--policy", "--seed",
                   "--out", "--force"):
        assert option in text, option
