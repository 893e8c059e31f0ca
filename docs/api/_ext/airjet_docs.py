"""Sphinx directives that generate the AirJet reference's tables from the sources at build time.

``.. airjet-fmu-variables:: LAYOUT``
    The FMI 2.0 FMU's variables for ``fmu_build/layouts/LAYOUT.json``, from the variable table
    ``airjet_gen/variables.py`` (standard library only: nothing is built).
``.. airjet-cli-help::``
    ``airjet --help`` and every subcommand's ``--help``, from ``co_sim.cli.build_parser()``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

ROOT = Path(__file__).resolve().parents[3]
FMU_BUILD = ROOT / "fmu_build"

#: columns of the variable table: (title, relative width)
COLUMNS = [("vr", 3), ("name", 10), ("type", 6), ("causality", 7), ("variability", 8), ("start", 8),
           ("unit", 5), ("min", 5), ("max", 6), ("description", 42)]


def _airjet_gen_variables():
    if str(FMU_BUILD) not in sys.path:
        sys.path.insert(0, str(FMU_BUILD))
    from airjet_gen import variables

    return variables


def variable_rows(layout_name: str) -> list[list[str]]:
    """The rows of the variable table of one layout, as text, in value-reference order.

    Parameters
    ----------
    layout_name : str
        The layout's file name without ``.json`` in ``fmu_build/layouts/``.

    Returns
    -------
    list of list of str
        One row per FMI 2.0 scalar variable, with the cells of :data:`COLUMNS`.
    """
    gen = _airjet_gen_variables()
    layout = json.loads((FMU_BUILD / "layouts" / f"{layout_name}.json").read_text())
    rows = []
    for vr, v in enumerate(gen.variables(layout)):
        start, lo, hi = ("" if value is None else gen.fmt(value, v.type) for value in (v.start, v.min, v.max))
        rows.append([str(vr), v.name, v.type, v.causality, v.variability, start, v.unit or "", lo, hi,
                     v.description + (" (> 0)" if v.positive else "")])
    return rows


def _table(rows: list[list[str]]) -> nodes.table:
    table = nodes.table(classes=["longtable"])
    group = nodes.tgroup(cols=len(COLUMNS))
    table += group
    for _, width in COLUMNS:
        group += nodes.colspec(colwidth=width)

    def row(cells, literal_name=True):
        r = nodes.row()
        for i, text in enumerate(cells):
            entry = nodes.entry()
            para = nodes.paragraph()
            para += nodes.literal(text, text) if (i == 1 and literal_name and text) else nodes.Text(text)
            entry += para
            r += entry
        return r

    head = nodes.thead()
    head += row([title for title, _ in COLUMNS], literal_name=False)
    body = nodes.tbody()
    for cells in rows:
        body += row(cells)
    group += head
    group += body
    return table


class FMUVariables(SphinxDirective):
    """``.. airjet-fmu-variables:: LAYOUT``: the FMU's variable table of one layout."""

    required_arguments = 1

    def run(self):
        name = self.arguments[0]
        layout_file = FMU_BUILD / "layouts" / f"{name}.json"
        if not layout_file.is_file():
            raise self.error(f"no layout {layout_file}")
        for dep in [layout_file, *sorted((FMU_BUILD / "airjet_gen").glob("*.py"))]:
            self.env.note_dependency(str(dep))
        return [_table(variable_rows(name))]


@contextmanager
def _fixed_width(columns: int = 100):
    """argparse wraps at the terminal's width: fix it (and no colour) so that the page is reproducible."""
    saved = {k: os.environ.get(k) for k in ("COLUMNS", "NO_COLOR", "PYTHON_COLORS")}
    os.environ.update(COLUMNS=str(columns), NO_COLOR="1", PYTHON_COLORS="0")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def cli_helps() -> list[tuple[str, str]]:
    """``airjet --help`` and each subcommand's ``--help``, in the parser's order.

    Returns
    -------
    list of tuple of (str, str)
        ``(command line, help text)`` pairs, ``("airjet", ...)`` first.
    """
    from co_sim.cli import build_parser

    with _fixed_width():
        parser = build_parser()
        out = [(parser.prog, parser.format_help())]
        seen = set()
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    if id(sub) not in seen:
                        seen.add(id(sub))
                        out.append((sub.prog, sub.format_help()))
    return out


class CLIHelp(SphinxDirective):
    """``.. airjet-cli-help::``: one section per command, its ``--help`` as a literal block."""

    def run(self):
        self.env.note_dependency(str(ROOT / "co_sim" / "cli.py"))
        lines = []
        for prog, text in cli_helps():
            title = f"``{prog}``"
            lines += [title, "-" * len(title), "", ".. code-block:: text", ""]
            lines += [("   " + line).rstrip() for line in text.rstrip("\n").splitlines()]
            lines += [""]
        node = nodes.section()
        node.document = self.state.document
        nested_parse_with_titles(self.state, StringList(lines, source="co_sim.cli.build_parser()"), node)
        return node.children


def setup(app):
    app.add_directive("airjet-fmu-variables", FMUVariables)
    app.add_directive("airjet-cli-help", CLIHelp)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
