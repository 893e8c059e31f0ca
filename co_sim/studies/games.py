"""``airjet games``: the cooperative-games bench (:mod:`airjet_ctrl.games`) for every learner, into tables and the docs.

Each cell (learner, game) plays ``runs`` independent runs; its number is the share of runs
whose final greedy joint policy is optimal.  Cells run in parallel processes; a run draws from
its own key only, so the tables do not depend on the number of processes.  Outputs in
``--out``: ``games.md``, ``games.csv`` (learner, game, runs, optimal runs, percentage) and
``summary.json`` (the protocol, the seed, every cell).  ``--doc FILE`` also writes the table
between the ``<!-- games:begin -->`` and ``<!-- games:end -->`` lines of FILE (the prose
around them stays).
"""

from __future__ import annotations

import csv
import time
from dataclasses import asdict
from pathlib import Path

from airjet_ctrl.errors import InputError
from airjet_ctrl.games import BENCH_LEARNERS, DETERMINISTIC, GAMES, PARTIALLY_STOCHASTIC, PROTOCOL, Protocol, play_game

__all__ = ["run_cell", "games_bench", "render_games", "DOC_BEGIN", "DOC_END", "MAX_RUNS"]

DOC_BEGIN, DOC_END = "<!-- games:begin -->", "<!-- games:end -->"
#: the most runs per cell (each run is two agents' tables; 10^5 runs are minutes per cell)
MAX_RUNS = 100_000


def run_cell(learner: str, game: str, runs: int, seed: int, protocol: dict) -> tuple[str, str, int]:
    """One cell's number of optimal runs (a worker's job)."""
    ok = play_game(BENCH_LEARNERS[learner], GAMES[game], runs, seed, Protocol(**protocol))
    return learner, game, int(ok.sum())


def _family(game: str) -> str:
    if game in DETERMINISTIC:
        return "deterministic"
    if game in PARTIALLY_STOCHASTIC:
        return "partially stochastic"
    return "fully stochastic"


def render_games(cells: dict, learners: list[str], games: list[str], runs: int, seed: int, protocol: Protocol) -> str:
    """The Markdown table: learners x games, the percentage of runs optimal."""
    p = protocol
    lines = [f"Runs per cell: {runs} (seed {seed}); {p.episodes} episodes per run, exploration "
             f"{p.eps_start:g} -> {p.eps_end:g} (geometric), alpha {p.alpha:g}, gamma {p.gamma:g}, hysteretic beta "
             f"{p.beta:g}, alpha_f {p.alpha_f:g}. Each cell: runs whose final greedy joint policy is optimal (%).", "",
             "| learner | " + " | ".join(games) + " |", "|---|" + "---|" * len(games),
             "| (game) | " + " | ".join(_family(g) for g in games) + " |"]
    for ln in learners:
        lines.append(f"| {ln} | " + " | ".join(f"{100.0 * cells[(ln, g)] / runs:.1f}" for g in games) + " |")
    return "\n".join(lines) + "\n"


def _write_doc(doc: Path, table: str) -> None:
    from co_sim.runs.lifecycle import unique_temp

    text = doc.read_text(encoding="utf-8")
    if text.count(DOC_BEGIN) != 1 or text.count(DOC_END) != 1 or text.index(DOC_BEGIN) > text.index(DOC_END):
        raise InputError(f"--doc {doc}: expected one {DOC_BEGIN} line before one {DOC_END} line")
    head, rest = text.split(DOC_BEGIN)
    _, tail = rest.split(DOC_END)
    tmp = unique_temp(doc)
    try:
        tmp.write_text(f"{head}{DOC_BEGIN}\n{table}{DOC_END}{tail}", encoding="utf-8")
        tmp.replace(doc)
    finally:
        tmp.unlink(missing_ok=True)


def check_doc(doc: Path | None) -> None:
    """Refuse, before anything runs, a ``--doc`` file that cannot take the table."""
    if doc is None:
        return
    try:
        text = Path(doc).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"--doc {doc}: cannot read it ({exc.strerror})") from None
    except UnicodeDecodeError:  # a binary file (found by tests/cli/test_cli_fuzz.py: an FMU given as --doc)
        raise InputError(f"--doc {doc}: not a UTF-8 text file (expected a Markdown page such as docs/GAMES.md)") \
            from None
    if text.count(DOC_BEGIN) != 1 or text.count(DOC_END) != 1 or text.index(DOC_BEGIN) > text.index(DOC_END):
        raise InputError(f"--doc {doc}: expected one {DOC_BEGIN} line before one {DOC_END} line")


def games_bench(out: Path, *, runs: int = 200, seed: int = 1, learners: list[str] | None = None,
                games: list[str] | None = None, protocol: Protocol = PROTOCOL, jobs: int | None = None,
                doc: Path | None = None, progress: bool = True) -> dict:
    """Run the bench and write its files into ``out`` (all together, at the end); returns the summary."""
    from co_sim.runs.lifecycle import Interrupted, OutputFolder, WorkerPool, graceful_stop, worker_count
    from co_sim.runs.outputs import write_json
    from co_sim.runs.progress import progress_bar

    learners = list(BENCH_LEARNERS) if learners is None else list(learners)
    games = list(GAMES) if games is None else list(games)
    for ln in learners:
        if ln not in BENCH_LEARNERS:
            raise InputError(f"--learners {ln!r}: expected names among {', '.join(BENCH_LEARNERS)}")
    for g in games:
        if g not in GAMES:
            raise InputError(f"--games {g!r}: expected names among {', '.join(GAMES)}")
    if not (isinstance(runs, int) and 1 <= runs <= MAX_RUNS):
        raise InputError(f"--runs {runs!r}: expected 1 to {MAX_RUNS} runs per cell")
    check_doc(doc)
    t0 = time.perf_counter()
    cells: dict = {}
    with graceful_stop(), OutputFolder(out, "games") as folder:
        work = [((ln, g), run_cell, (ln, g, runs, seed, asdict(protocol))) for ln in learners for g in games]
        try:
            with WorkerPool(worker_count(jobs, len(work))) as pool, \
                    progress_bar(len(work), "games bench cells", "cell", enabled=progress) as bar:
                for _, f in pool.run(iter(work)):
                    ln, g, n_ok = f.result()
                    cells[(ln, g)] = n_ok
                    bar.update(1)
        except Interrupted as exc:
            exc.detail = (f"{len(cells)} of {len(work)} cells had finished; nothing written (the table needs every "
                          f"cell), the earlier files in {out} are unchanged; run the same command again")
            raise
        table = render_games(cells, learners, games, runs, seed, protocol)
        stage = folder.stage
        (stage / "games.md").write_text("# Independent learners on cooperative games\n\n" + table)
        with open(stage / "games.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["learner", "game", "family", "runs", "optimal_runs", "optimal_pct"])
            for ln in learners:
                for g in games:
                    w.writerow([ln, g, _family(g), runs, cells[(ln, g)], f"{100.0 * cells[(ln, g)] / runs:.2f}"])
        summary = {"runs": runs, "seed": seed, "protocol": asdict(protocol), "wall_s": time.perf_counter() - t0,
                   "games": {g: GAMES[g].source for g in games},
                   "cells": {f"{ln} / {g}": {"optimal_runs": cells[(ln, g)], "optimal_pct": 100.0 * cells[(ln, g)]
                                             / runs} for ln in learners for g in games}}
        write_json(stage / "summary.json", summary)
        folder.commit()
    if doc is not None:
        _write_doc(Path(doc), table)
    return summary
