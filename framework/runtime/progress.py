"""A progress display for long runs: a rich bar on a terminal, periodic log lines otherwise (a
batch job's log gets a line every ``interval`` seconds instead of nothing until the end)."""
from __future__ import annotations

import sys
import time

LOG_INTERVAL_S = 30.0
ESTIMATE_FROM_S = 60.0  # a run estimated longer than this gets one line with its estimate after its first chunk


def wall_text(seconds: float) -> str:
    """'42 s', '3.2 min', '5.1 h', '12 days'."""
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.0f} s"


class Progress:
    """Strain, steps/s and time left of a run of ``total`` steps."""

    def __init__(self, total: int, strain_per_step: float, interval: float = LOG_INTERVAL_S, stream=None):
        self.total = total
        self.strain_per_step = strain_per_step
        self.t0 = self.last = time.perf_counter()
        self.done = 0
        self.interval = interval
        self.stream = stream if stream is not None else sys.stdout
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        if self.tty:
            from rich.progress import BarColumn, TextColumn, TimeRemainingColumn
            from rich.progress import Progress as Bar

            self.p = Bar(TextColumn("[bold]rheosim"), BarColumn(), TextColumn("{task.fields[info]}"),
                         TimeRemainingColumn(), transient=True)
            self.task = self.p.add_task("run", total=total, info="")
            self.p.start()

    def _info(self) -> tuple[str, float]:
        rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
        strain = f"strain {self.done * self.strain_per_step:.3g}  " if self.strain_per_step else ""
        return f"{strain}{rate:,.0f} steps/s", rate

    def update(self, n: int) -> None:
        self.done += n
        info, rate = self._info()
        if self.tty:
            self.p.update(self.task, advance=n, info=info)
            return
        now = time.perf_counter()
        if now - self.last >= self.interval:
            self.last = now
            left = (self.total - self.done) / rate if rate > 0 else float("inf")
            self.stream.write(f"rheosim: step {self.done} of {self.total} ({100 * self.done / self.total:.0f} %), "
                              f"{info}, about {left:.0f} s left\n")
            self.stream.flush()

    def estimate(self, seconds: float, rate: float) -> None:
        """One line with the run's estimated wall time (when above ESTIMATE_FROM_S), after its first chunk."""
        if seconds < ESTIMATE_FROM_S:
            return
        line = (f"rheosim: {self.total:,} steps: about {wall_text(seconds)} at the {rate:,.0f} steps/s of the "
                "first chunk")
        if self.tty:
            self.p.console.print(line)
        else:
            self.stream.write(line + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.p.stop()
