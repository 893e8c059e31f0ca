"""Documents generated from the code or the tests are up to date."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_bad_input_md_is_the_one_the_tests_generate():
    """docs/BAD_INPUT.md lists exactly the bad-input cases the tests check (regenerate: make bad-input-doc)."""
    r = subprocess.run([sys.executable, str(ROOT / "tests" / "bad_input_doc.py"), "--check"], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr + r.stdout[-2000:]


# --- the README is a front door: short, every link resolves, every command runs -------------------------

README = ROOT / "README.md"
#: the docs pages the README sends a newcomer to (they must exist; their Python blocks run); the other docs/*.md
#: are generated or measured pages with their own tests
PAGES = [README] + [ROOT / "docs" / name for name in ("INSTALL.md", "FMUS.md", "CONTROL.md", "MASTER.md", "CLI.md",
                                                       "ARCHITECTURE.md", "RELIABILITY.md", "PERFORMANCE.md")]
#: every page whose relative links are checked
LINKED = [*PAGES, *sorted(set((ROOT / "docs").glob("*.md")) - set(PAGES))]
MAX_README_LINES = 100
#: seconds a README command may take: README examples stay tiny (the long runs belong in docs/CLI.md)
COMMAND_SECONDS = 60

_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(([^)\s]+)\)")


def _blocks(path: Path, language: str) -> list[str]:
    """The fenced code blocks of a Markdown page in ``language``."""
    return [body for lang, body in _FENCE.findall(path.read_text(encoding="utf-8")) if lang == language]


def _prose(text: str) -> str:
    """A page without its fenced blocks and inline code (links there are examples, not links)."""
    return re.sub(r"`[^`\n]*`", "", _FENCE.sub("", text))


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[`*]|\\", "", heading.strip()).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for line in _FENCE.sub("", path.read_text(encoding="utf-8")).splitlines():
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            slug = _slug(m.group(1))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def test_readme_is_short_and_says_first_what_airjet_is():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, (f"README.md has {len(lines)} lines (at most {MAX_README_LINES}): move "
                                            "detail into a docs/ page and link it")
    prose = [line for line in lines if line.strip() and not line.startswith("#")]
    assert prose[0].startswith("AirJet is"), f"README.md should open with what AirJet is, not {prose[0]!r}"
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", README.read_text(encoding="utf-8"))
    assert len(images) == 1, f"README.md shows one picture, not {images}"


@pytest.mark.parametrize("page", LINKED, ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    assert page.is_file(), f"{page.relative_to(ROOT)} is gone: the README sends readers there"
    broken = []
    for target in _LINK.findall(_prose(page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        path = (page.parent / file).resolve() if file else page
        if not path.exists():
            broken.append(f"{target}: no file {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
        elif anchor and path.suffix == ".md" and anchor not in _anchors(path):
            broken.append(f"{target}: no heading #{anchor} in {path.relative_to(ROOT)} "
                          f"(it has {', '.join(sorted(_anchors(path)))})")
    assert broken == [], f"broken links in {page.relative_to(ROOT)}:\n" + "\n".join(broken)


def test_the_two_commands_are_the_makefiles():
    """`make compare` and `make test` are not run here (they are the main job and this suite): the Makefile
    must hold them as the README says: set-up first, then the report into out/compare, or pytest on every core."""
    first = _blocks(README, "sh")[0].splitlines()
    assert [line.split("#")[0].strip() for line in first] == ["make compare", "make test"], first
    assert "out/compare/REPORT.md" in first[0]
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    rules = {}
    for m in re.finditer(r"^([\w.$()/-]+):(?!=)([^\n]*)\n((?:\t[^\n]*\n?)*)", makefile, re.M):
        rules[m.group(1)] = (m.group(2).split(), m.group(3))
    for target in ("compare", "test", "setup"):
        assert target in rules, f"the Makefile has no target {target!r}, which the README names"
    assert "setup" in rules["compare"][0] and "setup" in rules["test"][0], "both commands must do all set-up"
    assert "system-deps" in rules["test"][0], "the README says make test installs the cross compilers"
    assert re.search(r"airjet compare\b.*--out out/compare\b", rules["compare"][1]), rules["compare"][1]
    assert re.search(r"-m pytest\b.*-n auto", rules["test"][1]), rules["test"][1]
    assert re.search(r"-m ruff check\b", rules["test"][1]), "the README says make test lints first"
    assert "'.[test]'" in makefile and "build.py --out build" in makefile, "set-up: .[test] and the FMUs in build/"
    python = re.search(r"Python >= (\d+\.\d+)", README.read_text(encoding="utf-8"))
    requires = re.search(r'requires-python = ">=(\d+\.\d+)"', (ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert python and requires and python.group(1) == requires.group(1), \
        "the README's Python version is pyproject.toml's requires-python"


def _run_python(code: str, where: str) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, f"the Python block of {where} fails (exit {r.returncode}):\n{code}\n{r.stderr[-3000:]}"
    return r.stdout


def test_the_readme_master_script_runs_and_prints_what_it_says():
    blocks = _blocks(README, "python")
    assert len(blocks) == 1, f"README.md has {len(blocks)} Python blocks: one master script"
    code = blocks[0]
    imports = re.findall(r"^\s*(?:from\s+(\S+)\s+import|import\s+(\S+))", code, re.M)
    project = [a or b for a, b in imports if (a or b).split(".")[0] in ("co_sim", "airjet_ctrl")]
    assert project and all(name == "co_sim" for name in project), \
        f"the README's script imports the project only through its face, `from co_sim import ...`: {project}"
    out = _run_python(code, "README.md")
    promised = re.search(r"^# prints: (.*)$", code, re.M)
    if promised:
        assert out.strip() == promised.group(1).strip(), \
            f"the README says the script prints {promised.group(1)!r}; it printed {out.strip()!r}"


@pytest.mark.parametrize("page", [p for p in PAGES if p != README], ids=lambda p: p.name)
def test_the_python_blocks_of_the_docs_pages_run(page):
    for code in _blocks(page, "python"):
        _run_python(code, page.name)


def _airjet_lines(path: Path) -> list[list[str]]:
    """Every `airjet ...` command line of a page's shell blocks, as argv without the program, comments dropped."""
    out = []
    for block in _blocks(path, "sh"):
        for line in block.splitlines():
            argv = shlex.split(line, comments=True)
            if argv and (argv[0] == "airjet" or argv[0].endswith("/airjet")):
                out.append(argv[1:])
    return out


def test_every_airjet_command_of_the_readme_runs(tmp_path):
    commands = _airjet_lines(README)
    assert commands, "the README shows no airjet command"
    script = Path(sys.executable).with_name("airjet")
    program = [str(script)] if script.is_file() else [sys.executable, "-m", "co_sim.cli"]
    for args in commands:  # in order: a later command may read an earlier one's --out
        shown = "airjet " + " ".join(args)
        outs = [args[i + 1] for i, a in enumerate(args[:-1]) if a == "--out"]
        assert all(o.startswith("out/") for o in outs), f"{shown}: README examples write under out/"
        # every path under out/ goes into the test's folder instead of the checkout's
        argv = [str(tmp_path / a) if a.startswith("out/") else a for a in args]
        t0 = time.perf_counter()
        r = subprocess.run(program + argv, capture_output=True, text=True, cwd=ROOT, timeout=300)
        took = time.perf_counter() - t0
        assert r.returncode == 0, f"the README's `{shown}` fails (exit {r.returncode}):\n{r.stderr[-3000:]}"
        assert took < COMMAND_SECONDS, f"the README's `{shown}` took {took:.0f} s: keep README examples tiny"
        for o in outs:
            assert (tmp_path / o).exists(), f"the README's `{shown}` wrote no {o}"
