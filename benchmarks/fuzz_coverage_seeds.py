"""How robust is the FMI 2.0 fuzz test's coverage check to hypothesis's seed?

Usage::

    python benchmarks/fuzz_coverage_seeds.py [EXAMPLES] [SEEDS]

runs the state machine of ``tests/fmu/test_fmu_fuzz.py`` with EXAMPLES examples (default 300, the
test's default) for each seed 0 .. SEEDS - 1 (default 10) and prints, per seed, the seconds it
took and the coverage requirements it missed (an empty list: all met).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from hypothesis import HealthCheck, seed, settings
from hypothesis.stateful import run_state_machine_as_test

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import test_fmu_fuzz as fuzz  # noqa: E402


def missed(cov) -> list[str]:
    out = [name for name in fuzz.MUST_CALL if cov.calls[name] == 0]
    for name in fuzz.MUST_ACCEPT_AND_REFUSE:
        if cov.outcomes[name, "accepted"] == 0:
            out.append(f"{name} never accepted")
        if cov.outcomes[name, "refused"] + cov.outcomes[name, "refused in state"] == 0:
            out.append(f"{name} never refused")
    return out + [f"state {s} never visited" for s in fuzz.MUST_VISIT - set(cov.states)]


def main() -> None:
    examples = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    seeds = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    for s in range(seeds):
        fuzz.COVERAGE = fuzz.Coverage()
        t0 = time.perf_counter()
        run_state_machine_as_test(seed(s)(fuzz.FMIFuzz), settings=settings(
            max_examples=examples, stateful_step_count=40, deadline=None, database=None,
            suppress_health_check=list(HealthCheck), derandomize=True))
        print(f"examples {examples} seed {s}: {time.perf_counter() - t0:.1f} s, missed {missed(fuzz.COVERAGE)}",
              flush=True)


if __name__ == "__main__":
    main()
