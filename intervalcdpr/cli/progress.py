"""The progress display of the command line (library code reports progress through callbacks)."""
from __future__ import annotations

import math
import shutil
import sys
import time


class ProgressBar:
    """A one-line progress display on stderr, shown only for runs longer than ``delay`` seconds.

    Called with any progress record that has ``boxes``, ``rate`` and ``volume_decided`` (the
    fraction of the domain's volume decided), and ``open_boxes`` or ``queue`` if it knows them.
    The bar shows the *undecided* volume on a log scale (from 1 down to 1e-12 of the domain),
    which keeps moving when the decided fraction rounds to 100 %, and the open boxes. A DGP run also calls :meth:`start_set` / :meth:`end_set` for each taut set:
    the line then names the set (k of n) and each set ends with a summary line. The line is
    erased at the end, so only the summaries and the results stay on screen.
    """

    DECADES = 12

    def __init__(self, label: str, quiet: bool = False, delay: float = 1.0):
        self.label, self.quiet, self.delay = label, quiet, delay
        self.t0 = self.t_set = time.perf_counter()
        self.shown = False
        self.last = 0.0
        self.where = ""

    def _write(self, text: str) -> None:
        if self.quiet or not sys.stderr:
            return
        sys.stderr.write(text)
        sys.stderr.flush()

    def _erase(self) -> None:
        if self.shown:
            self._write("\r" + " " * (shutil.get_terminal_size((100, 20)).columns - 1) + "\r")
            self.shown = False

    def start_set(self, k: int, n: int, taut) -> None:
        self.where = f" taut {','.join(str(i + 1) for i in taut)} ({k}/{n})"
        self.t_set = time.perf_counter()

    def end_set(self, report) -> None:
        self._erase()
        und = f", {report.undecided} undecided" if report.undecided else ""
        self._write(f"{self.label}{self.where}: {report.status}, {report.accepted} equilibria{und}, "
                    f"{report.boxes:,} boxes, {report.time:.2f} s\n")

    def __call__(self, p) -> None:
        if self.quiet or not sys.stderr:
            return
        now = time.perf_counter()
        if now - self.t_set < self.delay or now - self.last < 0.2:
            return
        self.last = now
        open_vol = max(0.0, 1.0 - float(getattr(p, "volume_decided", 0.0)))
        depth = self.DECADES if open_vol <= 10.0 ** -self.DECADES else -math.log10(max(open_vol, 1e-300))
        filled = int(20 * min(1.0, depth / self.DECADES))
        bar = "#" * filled + "-" * (20 - filled)
        left = "<1e-12" if open_vol <= 1e-12 else f"{open_vol:.1e}"
        queue = getattr(p, "open_boxes", None)
        if queue is None:
            queue = getattr(p, "queue", None)
        open_part = f"{queue:,} open, " if queue is not None else ""
        msg = (f"\r{self.label}{self.where} [{bar}] undecided {left}, {open_part}{p.boxes:,} boxes, "
               f"{p.rate:,.0f}/s, {now - self.t_set:.1f} s")
        width = shutil.get_terminal_size((100, 20)).columns - 1
        self._write(msg[:width + 1])
        self.shown = True

    def done(self) -> None:
        self._erase()
