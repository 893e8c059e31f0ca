"""Progress bars of the long commands: tqdm, with a rate and an ETA, on a terminal only.

Every long command (compare, reproduce, readings, sweep, table1, train, animate) reports its
progress through :func:`progress_bar`.  The bar goes to stderr, and only when stderr is a
terminal and the command was not given ``--quiet``: logs, pipes and CI get no bar.
"""

from __future__ import annotations

import sys

__all__ = ["progress_bar", "shows_progress"]


def shows_progress(enabled: bool = True) -> bool:
    """Whether a bar is drawn: asked for (no ``--quiet``) and stderr a terminal."""
    try:
        return bool(enabled) and sys.stderr.isatty()
    except (AttributeError, ValueError):  # stderr replaced or closed
        return False


def progress_bar(total: int, desc: str, unit: str, *, enabled: bool = True, initial: int = 0):
    """A tqdm bar of ``total`` items (a silent one when :func:`shows_progress` says no); a context manager."""
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit=unit, disable=not shows_progress(enabled),
                dynamic_ncols=True, file=sys.stderr)
