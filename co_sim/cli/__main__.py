"""``python -m co_sim.cli``: the ``airjet`` command."""

from . import program

program()
