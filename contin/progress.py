"""Progress of a long run on stderr: a rich bar on a terminal, plain lines everywhere else.

On a terminal the user sees a live bar; in a log file, CI or under ``nohup`` a bar is noise, so
when stderr is not a terminal one plain line is written every ``every`` seconds (10 s by default,
``CONTIN_PROGRESS_EVERY`` overrides it) with the step, the parameter value and an ETA — a run of
minutes never goes silent.  ``verbose`` adds a line per step.  ``quiet`` shows nothing.  A step that takes longer than
``every`` (the first one compiles the model: minutes for a large one) is not silent either: a
watchdog thread repeats the last status with "still working" every ``every`` seconds.

The ETA assumes the rest goes at the average rate so far, measured by the fraction done: for a
continuation the distance of the parameter from its start over the distance to ``stop`` (or the
steps over ``max_steps`` when that is further along), for counted work (sweep values, scan
cells, simulated time) the count.  A branch that turns back at a fold makes the first estimate
optimistic; the line says "ETA ~" for that reason.
"""

from __future__ import annotations

import os
import sys
import threading
import time

from .units import unit


def _every() -> float:
    try:
        return max(0.0, float(os.environ.get("CONTIN_PROGRESS_EVERY", "10")))
    except ValueError:
        return 10.0


def _duration(s: float) -> str:
    s = max(0.0, s)
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"


class Progress:
    """Reports a run's progress on stderr; use as a context manager.

    ``what``: the run's name in each line ("po", "hopf-curve", "sweep"); ``param``/``start``/
    ``stop``: a continuation's parameter and its range (``units`` label the value);
    ``total``: for counted work, the count; ``max_steps``: a continuation's step limit."""

    def __init__(self, what: str, *, param: str | None = None, start: float | None = None,
                 stop: float | None = None, total: float | None = None,
                 max_steps: int | None = None, initial: float = 0.0, units=None,
                 quiet: bool = False,
                 verbose: bool = False, every: float | None = None, stream=None):
        self.what, self.param, self.units = what, param, units or {}
        self.start, self.stop, self.total, self.max_steps = start, stop, total, max_steps
        self.quiet, self.verbose = quiet, verbose
        self.every = _every() if every is None else every
        self.stream = stream or sys.stderr
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = self._task = None
        self._t0 = self._last = time.perf_counter()
        self._best = 0.0
        # work done before this run (a resumed scan): the ETA counts only this run's rate
        self._f0 = min(1.0, initial / total) if total else 0.0
        self._status = "starting (the first step compiles the model)"
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._watch = None

    # -- context --------------------------------------------------------------------------
    def __enter__(self):
        self._t0 = self._last = time.perf_counter()
        if not self.quiet and self.terminal and not self.verbose:
            from rich.console import Console
            from rich.progress import (BarColumn, Progress as Bar, TextColumn,
                                       TimeElapsedColumn, TimeRemainingColumn)

            self._bar = Bar(TextColumn("[bold]{task.description}"), BarColumn(),
                            TextColumn("{task.fields[status]}"), TimeElapsedColumn(),
                            TimeRemainingColumn(), console=Console(file=self.stream),
                            transient=True)
            self._bar.__enter__()
            self._task = self._bar.add_task(self._title(), total=1.0, status="")
        elif not self.quiet and self.every > 0:
            self._done.clear()
            self._watch = threading.Thread(target=self._watchdog, daemon=True)
            self._watch.start()
        return self

    def _watchdog(self) -> None:
        """Plain mode: when no line was written for ``every`` seconds, say the run is alive."""
        while not self._done.wait(self.every):
            with self._lock:
                now = time.perf_counter()
                if now - self._last >= self.every:
                    self._last = now
                    print(f"contin {self.what}: {self._status}; still working after "
                          f"{_duration(now - self._t0)}", file=self.stream, flush=True)

    def __exit__(self, *exc):
        self._done.set()
        if self._watch is not None:
            self._watch.join(timeout=1.0)
            self._watch = None
        if self._bar is not None:
            self._bar.__exit__(*exc)
            self._bar = None
        return False

    def _title(self) -> str:
        if self.param is not None and self.stop is not None:
            return f"{self.what}: {self.param} to {self.stop:.6g}"
        return self.what

    # -- reports --------------------------------------------------------------------------
    def _fraction(self, step: int | None, value: float | None, done: float | None) -> float:
        f = 0.0
        if done is not None and self.total:
            f = done / self.total
        if value is not None and self.start is not None and self.stop is not None \
                and self.stop != self.start:
            f = max(f, abs(value - self.start) / abs(self.stop - self.start))
        if step is not None and self.max_steps:
            f = max(f, step / self.max_steps)
        self._best = max(self._best, min(f, 1.0))
        return self._best

    def update(self, *, step: int | None = None, value: float | None = None,
               done: float | None = None, note: str = "", detail: str = "") -> None:
        """One report: ``step`` (continuation steps), ``value`` (the parameter), ``done``
        (counted work, out of ``total``); ``note`` is shown at once (e.g. "H1 located"),
        ``detail`` with the next line that is due (e.g. "chunk 3/40")."""
        if self.quiet:
            return
        now = time.perf_counter()
        frac = self._fraction(step, value, done)
        parts = []
        if step is not None:
            parts.append(f"step {step}")
        if done is not None and self.total:
            parts.append(f"{done:g}/{self.total:g}")
        if value is not None and self.param is not None:
            u = unit(self.units, self.param)
            parts.append(f"{self.param}={value:.6g}" + (f" {u}" if u else ""))
        if detail:
            parts.append(detail)
        if note:
            parts.append(note)
        status = ", ".join(parts)
        if self._bar is not None:
            self._bar.update(self._task, completed=frac, status=status)
            return
        with self._lock:
            self._status = f"{status} ({100 * frac:.0f}%)"
            if not (self.verbose or note or now - self._last >= self.every):
                return
            self._last = now
            elapsed = now - self._t0
            rate = (frac - self._f0) / elapsed if elapsed > 0 else 0.0
            eta = f", ETA ~{_duration((1 - frac) / rate)}" if rate > 0 and frac < 1 else ""
            print(f"contin {self.what}: {status}; {100 * frac:.0f}% after "
                  f"{_duration(elapsed)}" + eta, file=self.stream, flush=True)

    def on_point(self, i: int, pt) -> None:
        """The continuation engine's ``on_point(i, point)`` hook: the parameter is ``u[-1]``
        (for two-parameter curves, in its own units: contin.curves.two_parameter passes it so)."""
        note = ""
        if self.verbose:
            note = (f"Newton iterations {getattr(pt, 'newton_iterations', '?')}, "
                    f"step {getattr(pt, 'ds', float('nan')):.3g}")
        self.update(step=i + 1, value=float(pt.u[-1]), note=note)
