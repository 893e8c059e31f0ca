"""The house's shape, drawn from the code: co_sim's wings and their import rules, and task facts on Task.

The import graph is read with :mod:`ast` from every module of ``co_sim`` (imports inside functions
included), so a move that breaks a rule fails here, not in a review.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "co_sim"
#: each wing and the wings it may import (the face, co_sim/__init__.py, may import every wing)
MAY_IMPORT = {"core": set(), "runs": set(), "studies": {"core", "runs"}, "interop": {"core", "runs"},
              "cli": {"core", "runs", "studies", "interop"}}
TASK_NAMES = {"stabilization", "conveying", "conveying-local"}


def _modules() -> dict[str, Path]:
    """{dotted module name: path} of every module of co_sim."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path) -> list[tuple[str, list[str]]]:
    """(imported module, imported names) of every import of a module, relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            out.append((module, [a.name for a in node.names]))
    return out


def _wing(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "co_sim" else None


def _graph() -> dict[str, set[str]]:
    """{module: the co_sim modules it imports}."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        targets = set()
        for module, names in _imports(name, path):
            if not module.startswith("co_sim"):
                continue
            for n in names or [""]:  # "from co_sim.core import plant" imports the module co_sim.core.plant
                targets.add(f"{module}.{n}" if f"{module}.{n}" in modules else module)
        graph[name] = {t for t in targets if t != name}
    return graph


def test_every_module_lives_in_a_wing():
    loose = [m for m in _modules() if m != "co_sim" and _wing(m) not in MAY_IMPORT]
    assert loose == []


def test_a_wing_imports_only_the_wings_below_it():
    wrong = [(m, t) for m, targets in _graph().items() for t in targets
             if m != "co_sim" and _wing(t) not in (None, _wing(m)) and _wing(t) not in MAY_IMPORT[_wing(m)]]
    assert wrong == []


def test_no_private_name_crosses_a_wing():
    modules = _modules()
    crossing = []
    for name, path in modules.items():
        for module, names in _imports(name, path):
            if module.startswith("co_sim") and _wing(module) != _wing(name):
                crossing += [(name, module, n) for n in names if n.startswith("_") and n != "__version__"]
    assert crossing == []


def test_the_wings_stand_on_at_most_four_levels_without_a_circle():
    graph = _graph()
    wings = {w: {_wing(t) for m, ts in graph.items() if _wing(m) == w for t in ts} - {w, None} for w in MAY_IMPORT}
    level: dict[str, int] = {}

    def depth(w: str, seen: tuple = ()) -> int:
        assert w not in seen, f"a circle among the wings: {' -> '.join(seen + (w,))}"
        if w not in level:
            level[w] = 1 + max((depth(v, seen + (w,)) for v in wings[w]), default=0)
        return level[w]

    assert max(depth(w) for w in wings) <= 4, level
    # and no circle among the modules either (the face, co_sim/__init__.py, left out)
    _assert_no_circle({m: {t for t in ts if t in graph and t != "co_sim"} for m, ts in graph.items()})


def _assert_no_circle(graph: dict[str, set[str]]) -> None:
    """Fail naming the circle if the import graph ``graph`` ({module: modules it imports}) has one."""
    state: dict[str, int] = {}

    def visit(m: str, path: tuple) -> None:
        if state.get(m) == 2:
            return
        assert state.get(m) != 1, f"an import circle: {' -> '.join(path + (m,))}"
        state[m] = 1
        for t in graph.get(m, ()):
            visit(t, path + (m,))
        state[m] = 2

    for m in graph:
        visit(m, ())


def _package_graph(folder: Path, package: str) -> dict[str, set[str]]:
    """{module: the modules of ``package`` it imports} (imports inside functions included; the face left out)."""
    modules = {}
    for path in sorted(folder.rglob("*.py")):
        parts = path.relative_to(folder).with_suffix("").parts
        modules[".".join((package, *parts[:-1]) if parts[-1] == "__init__" else (package, *parts))] = path
    graph = {}
    for name, path in modules.items():
        targets = set()
        for module, names in _imports(name, path):
            for n in names or [""]:
                targets.add(f"{module}.{n}" if f"{module}.{n}" in modules else module)
        graph[name] = {t for t in targets if t in modules and t not in (name, package)}
    return graph


@pytest.mark.parametrize("folder, package", [(ROOT / "airjet_ctrl", "airjet_ctrl"),
                                             (ROOT / "airjet_gen", "airjet_gen")])
def test_no_import_circle_in_the_toolbox_or_the_generator(folder, package):
    """airjet_ctrl and airjet_gen without a circle among their modules, imports inside functions included (the
    controllers, native, policy_files and tabular were one before: native now dispatches on the kernel a
    controller class names, and imports no controller)."""
    _assert_no_circle(_package_graph(folder, package))


#: the packages and the ones each may import: the toolbox stands alone (it drives hardware), the generator on it,
#: the master on both
PACKAGES_MAY_IMPORT = {"airjet_ctrl": set(), "airjet_gen": {"airjet_ctrl"}, "co_sim": {"airjet_ctrl", "airjet_gen"}}


def test_the_packages_import_one_way_so_the_house_has_no_circle():
    """airjet_ctrl <- airjet_gen <- co_sim, imports inside functions included: with no circle inside each package
    (the tests above and co_sim's wings), none in the whole house."""
    found = {}
    for package in PACKAGES_MAY_IMPORT:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else [])
                for name in names:
                    top = name.split(".")[0]
                    if top in PACKAGES_MAY_IMPORT and top != package:
                        found.setdefault(package, set()).add(top)
    assert {k: v - PACKAGES_MAY_IMPORT[k] for k, v in found.items() if v - PACKAGES_MAY_IMPORT[k]} == {}
    assert found == {k: v for k, v in PACKAGES_MAY_IMPORT.items() if v}, found


@pytest.mark.parametrize("wing", sorted(MAY_IMPORT))
def test_each_wing_says_what_it_holds_and_may_import(wing):
    doc = ast.get_docstring(ast.parse((PACKAGE / wing / "__init__.py").read_text(encoding="utf-8"))) or ""
    assert "May import" in doc or "may import" in doc or wing == "cli", doc


def test_the_core_imports_only_airjet_ctrl_fmpy_and_the_scientific_stack():
    """core: airjet_ctrl, fmpy, numpy, scipy; and matplotlib in its drawing alone (the picture of an instant that
    airjet animate and the environments' render share), inside the function that makes a drawing."""
    allowed = {"airjet_ctrl", "fmpy", "numpy", "scipy", "co_sim"}
    stdlib = __import__("sys").stdlib_module_names
    extra = sorted({(m, module) for m, path in _modules().items() if _wing(m) == "core"
                    for module, _ in _imports(m, path)
                    if module.split(".")[0] not in allowed | set(stdlib)})
    assert {m for m, module in extra if module.split(".")[0] == "matplotlib"} <= {"co_sim.core.drawing"}, extra
    assert [e for e in extra if e[1].split(".")[0] != "matplotlib"] == []
    top = ast.parse((PACKAGE / "core" / "drawing.py").read_text(encoding="utf-8")).body
    assert not any(isinstance(n, (ast.Import, ast.ImportFrom)) and "matplotlib" in ast.dump(n) for n in top)


def _task_name_comparisons(path: Path) -> list[int]:
    """Lines that compare something with a task's name literal (== / != / in a literal of names)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            for operand in [node.left, *node.comparators]:
                literals = [operand] if isinstance(operand, ast.Constant) else (
                    list(operand.elts) if isinstance(operand, (ast.Tuple, ast.List, ast.Set)) else [])
                if any(isinstance(c, ast.Constant) and c.value in TASK_NAMES for c in literals):
                    lines.append(node.lineno)
        elif isinstance(node, ast.IfExp) and isinstance(node.test, ast.Constant) and node.test.value in TASK_NAMES:
            lines.append(node.lineno)
    return lines


def test_no_module_compares_a_task_name():
    """What a task is lives on Task (its figure, tiling choice, controllers, start values ...)."""
    found = {str(p.relative_to(ROOT)): lines for p in sorted(PACKAGE.rglob("*.py"))
             if (lines := _task_name_comparisons(p))}
    assert found == {}


def test_the_comparison_finder_finds_one():
    """The finder above is not vacuous."""
    probe = ROOT / "build" / "probe_task_compare.py"
    probe.parent.mkdir(exist_ok=True)
    probe.write_text('def f(task):\n    return task.name == "stabilization"\n')
    try:
        assert _task_name_comparisons(probe) == [2]
    finally:
        probe.unlink()


def test_examples_import_only_the_face():
    """A master script needs the face only: examples import ``from co_sim import ...``."""
    found = []
    for path in sorted((ROOT / "examples").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("co_sim.") \
                    or isinstance(node, ast.Import) and any(a.name.startswith("co_sim.") for a in node.names):
                found.append((path.name, node.lineno))
    assert found == []


def test_no_function_runs_over_80_lines_without_a_reason_above_it():
    """A Python function of airjet_ctrl, co_sim or airjet_gen longer than 80 lines says why in a ``# long: ...``
    comment on the line above its ``def``."""
    long = []
    for path in sorted(p for d in ("airjet_ctrl", "co_sim", "airjet_gen") for p in (ROOT / d).rglob("*.py")):
        lines = path.read_text(encoding="utf-8").splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 80:
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                if not lines[first - 2].strip().startswith("# long:"):
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert long == []


def _c_functions(text: str):
    """(name, first line, length in lines) of every function defined in a C file (comments blanked, lines kept)."""
    code = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
    lines = [re.sub(r"//.*", "", line) for line in code.splitlines()]
    depth, start = 0, None
    for i, line in enumerate(lines):
        same_line = re.search(r"\)\s*\{\s*$", line) and not line.lstrip().startswith(("if", "for", "while", "switch"))
        own_line = line.strip() == "{" and i and lines[i - 1].rstrip().endswith(")")
        opens = depth == 0 and (same_line or own_line)
        if opens:
            start = i
            while start > 0 and "(" not in lines[start]:
                start -= 1
        depth += line.count("{") - line.count("}")
        if depth == 0 and start is not None and "}" in line:
            name = re.search(r"(\w+)\s*\(", lines[start])
            yield (name.group(1) if name else "?"), start + 1, i - start + 1
            start = None


def test_no_c_function_runs_over_80_lines_without_a_reason_above_it():
    """A C function of the FMUs, the exported controllers or the harnesses longer than 80 lines says why in a
    ``/* long: ... */`` comment ending just above its signature."""
    long = []
    for path in sorted(p for d in ("fmu_build/src", "airjet_gen/controller_src", "benchmarks")
                       for ext in ("*.c", "*.h") for p in (ROOT / d).glob(ext)):
        text = path.read_text(encoding="utf-8")
        raw = text.splitlines()
        for name, first, length in _c_functions(text):
            if length > 80 and "long:" not in " ".join(raw[max(0, first - 5):first - 1]):
                long.append(f"{path.relative_to(ROOT)}:{first} {name} ({length} lines)")
    assert long == []


def test_the_c_function_finder_finds_both_brace_styles():
    text = "static int a(int x) {\n" + "    x++;\n" * 90 + "}\n\nstatic int b(int x)\n{\n    return x;\n}\n"
    assert [(n, length) for n, _, length in _c_functions(text)] == [("a", 92), ("b", 4)]


def test_the_face_carries_its_names_and_stays_light():
    """Every name of ``co_sim.__all__`` resolves; ``import co_sim`` loads neither matplotlib nor Gymnasium."""
    import subprocess
    import sys

    code = ("import sys, co_sim\n"
            "heavy = [m for m in ('matplotlib', 'gymnasium', 'pettingzoo') if m in sys.modules]\n"
            "missing = [n for n in co_sim.__all__ if getattr(co_sim, n, None) is None]\n"
            "print(heavy, missing)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[] []", r.stdout


def test_no_module_of_co_sim_runs_over_700_lines():
    """A module a new maintainer reads whole: at most 700 lines (cells.py had 1,148, plant.py 948, study.py 799)."""
    long = {str(p.relative_to(ROOT)): n for p in sorted(PACKAGE.rglob("*.py"))
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 700}
    assert long == {}


#: the tests' folders: one a package or wing (ctrl: airjet_ctrl; fmu: the plant FMU, its build and its Modelica
#: twin; core, runs, studies, interop, cli: co_sim's wings)
TEST_FOLDERS = {"ctrl": ROOT / "airjet_ctrl", "fmu": ROOT / "fmu_build", **{w: PACKAGE / w for w in MAY_IMPORT}}
#: the cross-cutting tiers, at the top of tests/: the house's shape, one home a fact, the documents, nothing left
#: behind, signals, a full disk, reliability (threads, valgrind, sanitizers), the installed wheel
CROSS_CUTTING = {"test_architecture.py", "test_one_home.py", "test_docs.py", "test_api_docs.py", "test_left_open.py",
                 "test_signals.py", "test_full_disk.py", "test_reliability.py", "test_wheel.py"}


def test_the_tests_mirror_the_packages():
    """Every test file is in the folder of the package or wing it tests, or is a named cross-cutting tier."""
    tests = ROOT / "tests"
    folders = {p.name for p in tests.iterdir() if p.is_dir() and any(p.glob("test_*.py"))}
    assert folders == set(TEST_FOLDERS), folders ^ set(TEST_FOLDERS)
    assert all(path.is_dir() for path in TEST_FOLDERS.values())
    assert {p.name for p in tests.glob("test_*.py")} == CROSS_CUTTING
    assert not list(tests.glob("*/*/test_*.py")), "one level of folders"
