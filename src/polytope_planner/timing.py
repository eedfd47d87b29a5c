"""Wall time of the named steps of a stage, in milliseconds.

Every stage reports its steps the same way: a ``timings_ms`` dict whose keys are the step
names (lower case, no unit suffix) plus ``"total"``.

>>> watch = Stopwatch()
>>> _ = watch.lap("locate")
>>> sorted(watch.timings())
['locate', 'total']
"""

import time
from typing import Dict

__all__ = ["Stopwatch"]


class Stopwatch:
    """Laps of named steps; a repeated name accumulates."""

    def __init__(self):
        self._start = self._last = time.perf_counter()
        self._laps: Dict[str, float] = {}

    def lap(self, name: str) -> float:
        """End the step ``name`` now; returns its duration (ms)."""
        now = time.perf_counter()
        ms = (now - self._last) * 1e3
        self._laps[name] = self._laps.get(name, 0.0) + ms
        self._last = now
        return ms

    def elapsed(self) -> float:
        """Milliseconds since the stopwatch started."""
        return (time.perf_counter() - self._start) * 1e3

    def timings(self) -> Dict[str, float]:
        """The laps so far and ``total`` (ms since the start)."""
        out = dict(self._laps)
        out["total"] = self.elapsed()
        return out
