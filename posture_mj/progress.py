"""A dependency-free progress bar for long runs (shown on a terminal only)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Progress of ``total`` units of work, drawn on ``stream`` (stderr) when it is a terminal.

    ``enabled=None`` shows the bar only on a terminal; ``False`` keeps it quiet.
    """

    def __init__(
        self, total: float, label: str, enabled: bool | None = None, stream: TextIO | None = None
    ) -> None:
        self.stream = stream or sys.stderr
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.total = max(float(total), 1e-300)
        self.label = label
        self.done = 0.0
        self._start = time.perf_counter()
        self._last = -1.0

    def update(self, amount: float) -> None:
        self.done += amount
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.2 and self.done < self.total:
            return
        self._last = now
        frac = min(self.done / self.total, 1.0)
        elapsed = now - self._start
        eta = elapsed * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}%  {elapsed:6.1f} s, "
                          f"eta {eta:6.1f} s ")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
