"""What a calibration problem's evaluations cost: their counts and wall times, and programs compiled ahead of use.

:class:`Counters` times every problem-level evaluation, so results can state a fit's cost in
forward-simulation equivalents.  :class:`AheadOfTime` compiles a program on another core
before its first call: XLA compiles one program on one core, and a fit's first Jacobian and
its first forward (a chord or extension trial, later) would otherwise compile one after the
other, together about a third of a cold fit's wall time on a 30 s record.
"""

from __future__ import annotations

import atexit
import logging
import os
import statistics
import threading
from dataclasses import dataclass, field

LOG = logging.getLogger("fpvjax.calibrate")


@dataclass
class Counters:
    """Problem-level evaluations (each covers every run) and their wall times [s]; the first of each kind includes compilation."""

    forward: list = field(default_factory=list)
    jacobian: list = field(default_factory=list)
    gradient: list = field(default_factory=list)
    measurement: int = 0

    def cost(self, kind: str) -> float | None:
        """Measured cost of one ``kind`` evaluation in forward evaluations (median of the calls after the first)."""
        if kind == "forward":
            return 1.0
        a, f = getattr(self, kind)[1:], self.forward[1:]
        if not a or not f:
            return None
        return statistics.median(a) / statistics.median(f)


_RUNNING: list = []  # compilations under way, finished before the interpreter exits


@atexit.register
def _finish_compilations():
    for thread in _RUNNING:
        thread.join()


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class AheadOfTime:
    """One jitted program, compiled on another core ahead of its first call.

    The program is lowered and compiled, not run, and the compiled program is the one later
    calls use.  :meth:`start` does nothing on a single core, or once the program is compiled or
    being compiled; :meth:`ready` waits for a compilation under way (one compilation, not two
    racing ones) and is called before every use.
    """

    def __init__(self, name: str):
        self.name = name
        self._thread: threading.Thread | None = None
        self._ready = False

    def start(self, calls) -> bool:
        """Compile ``fn.lower(*args)`` for every ``(fn, args)`` of ``calls`` (a callable returning them) in the background;
        whether a compilation was started."""
        if self._ready or self._thread is not None or usable_cores() < 2:
            return False
        todo = calls()

        def compile_all():
            for fn, args in todo:
                try:
                    fn.lower(*args).compile()
                except Exception as err:  # noqa: BLE001 - the call that needs it compiles it again and reports the error
                    LOG.debug("background compilation of the %s failed (%s: %s); it compiles when first used", self.name,
                              type(err).__name__, err)
                    return

        self._thread = threading.Thread(target=compile_all, name=f"fpvjax-compile-{self.name}", daemon=True)
        self._thread.start()
        _RUNNING[:] = [t for t in _RUNNING if t.is_alive()] + [self._thread]
        return True

    def ready(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self._ready = True
