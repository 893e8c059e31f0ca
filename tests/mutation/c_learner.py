"""Mutants of the learners' C step, the learning cell and the lockstep (``fmu_build/src/learn_cell.c``,
``learning_cell.c``, ``learn_batch.c``, ``lockstep.c``) against their tests.

Each mutant is one small edit (a sign, a comparison, an index, a constant); it is compiled
into a library of its own in a temporary folder and the :data:`TESTS` run against it
(``AIRJET_LEARN_LIBRARY``).  A mutant is killed when the tests fail.  The working tree is
never written.

Usage::

    python tests/mutation/c_learner.py            # every mutant; exit 1 if one survives
    python tests/mutation/c_learner.py 10 18      # mutants 10 and 18 only (their numbers in the output)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "fmu_build" / "src"
sys.path.insert(0, str(ROOT / "fmu_build"))
from build import CFLAGS, STEP_SOURCES, fmi2_include  # noqa: E402

#: the tests that must kill them
TESTS = ("ctrl/test_native_learners.py", "core/test_native_lockstep.py", "interop/test_learning_cells.py")
#: (file, text, replacement): each must occur exactly once
MUTANTS = [
    ("learn_cell.c", "step = (rule->kind == AJ_HYSTERETIC && !(delta >= 0) ? rule->beta : rule->alpha) * delta;",
     "step = (rule->kind == AJ_HYSTERETIC && !(delta >= 0) ? rule->alpha : rule->beta) * delta;"),
    ("learn_cell.c", "const double delta = tr->r + boot_q - q0;", "const double delta = tr->r - boot_q - q0;"),
    ("learn_cell.c", "const int32_t hit = !seen || t >= qmax - rule->tol;",
     "const int32_t hit = !seen || t >= qmax + rule->tol;"),
    ("learn_cell.c", "if (!tr->terminal) ahead = cell->F[tr->s_next * nA + kept_greedy(rule, cell, tr->s_next)];",
     "if (!tr->terminal) ahead = cell->F[tr->s * nA + kept_greedy(rule, cell, tr->s_next)];"),
    ("learn_cell.c", "    for (j = 0; j < nA; j++) masked[j] = tied[j] ? u_ties[j] : -1.0;\n    fresh",
     "    for (j = 0; j < nA; j++) masked[j] = tied[j] ? u_ties[j] : 2.0;\n    fresh"),
    ("learn_cell.c", "    action = u[nA] < epsilon ? random_action : greedy;",
     "    action = u[nA + 1] < epsilon ? random_action : greedy;"),
    ("learn_cell.c", "if (tr->terminal || next_explored || e < rule->trace_threshold) e = 0.0;",
     "if (tr->terminal || (next_explored && 0) || e < rule->trace_threshold) e = 0.0;"),
    ("learn_cell.c", "    if (raise_ && t > best) cell->policy[tr->s] = tr->a;",
     "    if (raise_ && t >= best) cell->policy[tr->s] = tr->a;"),
    ("learn_cell.c", "            visited = cell->visited[c];", "            visited = 1;"),
    ("learn_cell.c", "    d->g_bar = d->g_bar * rule->gamma;", "    d->g_bar = rule->gamma;"),
    ("learn_batch.c", "        if (d >= 0 && det[d]) o += (int64_t)1 << b;",
     "        if (d > 0 && det[d]) o += (int64_t)1 << b;"),
    ("learn_cell.c", "    if (on_change) ends = ends && now != d->o;", "    if (on_change) ends = ends && 1;"),
    ("learn_batch.c", "        x[c->n_pos + j] = c->has_prev[r] ? p - c->prev[r * (size_t)c->n_pos + j] : 0.0;",
     "        x[c->n_pos + j] = p - c->prev[r * (size_t)c->n_pos + j];"),
    ("learn_batch.c", "    if (!any) return; /* as the Python method: nothing moves, not even the traces */", ""),
    ("learn_cell.c", "h = aj_mix64(h ^ aj_mix64(words[j]));", "h = aj_mix64(h + aj_mix64(words[j]));"),
    ("learning_cell.c", "aj_mix64(cell->episode++));", "aj_mix64(cell->episode));"),
    ("learning_cell.c", "    cell->draw.period += 1;", "    cell->draw.period += 2;"),
    ("learning_cell.c", "terminal = end && (flags & AJ_CELL_TERMINAL) != 0;", "terminal = 0;"),
    ("lockstep.c", "? -3.0 : 0.0;", "? -2.0 : 0.0;"),
    ("lockstep.c", "L->truncated[r] = !L->terminated[r] && kk + 1 == L->n_max;",
     "L->truncated[r] = !L->terminated[r] && kk + 2 == L->n_max;"),
    ("lockstep.c", "L->acting[r] = L->active[r] && (!L->delayed || L->k[r] >= 1);",
     "L->acting[r] = L->active[r] && (!L->delayed || L->k[r] >= 0);"),
]


def build(folder: Path, mutant) -> Path:
    for name in STEP_SOURCES + sorted(p.name for p in SRC.glob("*.h")):
        text = (SRC / name).read_text()
        if mutant and name == mutant[0]:
            assert text.count(mutant[1]) == 1, f"{name}: the mutant's text must occur once: {mutant[1]!r}"
            text = text.replace(mutant[1], mutant[2])
        (folder / name).write_text(text)
    out = folder / "libairjet_step.so"
    cmd = ["gcc", *CFLAGS, "-fPIC", "-shared", f"-I{fmi2_include()}", f"-I{folder}",
           *(str(folder / n) for n in STEP_SOURCES), "-o", str(out), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"a mutant does not compile: {mutant}\n{done.stderr[-1500:]}")
    return out


def main() -> int:
    only = {int(a) for a in sys.argv[1:]}
    survivors = 0
    for i, mutant in enumerate([None, *MUTANTS]):
        if only and i and i not in only:
            continue
        with tempfile.TemporaryDirectory(prefix="airjet-mutant-") as tmp:
            lib = build(Path(tmp), mutant)
            env = {**os.environ, "AIRJET_LEARN_LIBRARY": str(lib)}
            run = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:randomly",
                                  *(str(ROOT / "tests" / t) for t in TESTS)], env=env, capture_output=True,
                                 text=True, cwd=ROOT)
        failed = run.returncode != 0
        if mutant is None:
            if failed:
                print(run.stdout[-2000:])
                sys.exit("the unmutated C step fails its tests")
            print("unmutated: the tests pass")
            continue
        survivors += not failed
        print(f"mutant {i:2d} {'killed  ' if failed else 'SURVIVED'} {mutant[0]}: {mutant[1].strip()[:70]}")
    tried = len(only) if only else len(MUTANTS)
    print(f"{tried - survivors} of {tried} mutants killed")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
