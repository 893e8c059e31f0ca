"""Stop signals as an exception, raised only where it can reach the command (the standard library alone).

SIGINT and SIGTERM stop a command by :class:`Interrupted`, raised by a signal handler.  Python
runs a handler between two bytecodes of the main thread, wherever it is, and an exception raised
inside a weakref callback (the import system's module locks, collected during imports), a
finalizer (``__del__``) or a ctypes callback (the FMUs' logger) is not raised but printed
("Exception ignored in ...") and lost, and the stop with it.  A handler therefore asks
:func:`swallowed_here` first and, if so, has the signal sent again 20 ms later
(:func:`send_again`), when the interrupted callback is over.

This module imports nothing of AirJet, so that ``airjet`` can take the stop signals before it
imports numpy, fmpy or the wings (:mod:`co_sim.cli`).
"""

from __future__ import annotations

import os
import signal
import threading

__all__ = ["Interrupted", "swallowed_here", "send_again"]

#: (function name, where it is defined): the callbacks whose exceptions Python prints and drops
_CALLBACKS = (("cb", "importlib"), ("__del__", ""), ("_dispatch", "co_sim"))


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; ``detail`` says what was kept and how to go on.

    A subclass, not KeyboardInterrupt itself: CPython marks a bare KeyboardInterrupt that ends a string ``exec``
    (as a dataclass's generated ``__init__`` being made at import) as unhandled, even when it is caught, and
    ``python -m`` then exits by SIGINT whatever the exit code (``run_eval_code_obj`` compares the exact type).
    """

    def __init__(self, signum: int = signal.SIGINT, detail: str = ""):
        self.signum, self.detail = int(signum), detail
        super().__init__(self.message)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def message(self) -> str:
        name = signal.Signals(self.signum).name
        return f"stopped by {name}" + (f"; {self.detail}" if self.detail else "")

    def __str__(self) -> str:
        return self.message


def swallowed_here(frame) -> bool:
    """Whether an exception raised where ``frame`` (a signal handler's) runs would be printed and dropped: inside a
    weakref callback of the import system, a finalizer, or the FMUs' logger callback."""
    while frame is not None:
        code = frame.f_code
        if any(code.co_name == name and where in code.co_filename for name, where in _CALLBACKS):
            return True
        frame = frame.f_back
    return False


def send_again(signum: int, delay: float = 0.02) -> None:
    """Send ``signum`` to this process again after ``delay`` seconds (from a daemon thread)."""
    timer = threading.Timer(delay, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()
