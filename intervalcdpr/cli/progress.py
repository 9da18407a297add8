"""The progress display of the command line (library code reports progress through callbacks)."""
from __future__ import annotations

import sys
import time


class ProgressBar:
    """A one-line progress display on stderr, shown only for runs longer than ``delay`` seconds."""

    def __init__(self, label: str, quiet: bool = False, delay: float = 1.0):
        self.label, self.quiet, self.delay = label, quiet, delay
        self.t0 = time.perf_counter()
        self.shown = False
        self.last = 0.0

    def __call__(self, p) -> None:
        if self.quiet or not sys.stderr:
            return
        now = time.perf_counter()
        if now - self.t0 < self.delay or now - self.last < 0.2:
            return
        self.last = now
        frac = getattr(p, "volume_decided", 0.0)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = (f"\r{self.label} [{bar}] {100 * frac:5.1f}% decided  {p.boxes} boxes  "
               f"{p.rate:,.0f} boxes/s  {now - self.t0:6.1f} s")
        sys.stderr.write(msg)
        sys.stderr.flush()
        self.shown = True

    def done(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
