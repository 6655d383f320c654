"""Interrupts as requests: SIGINT (Ctrl-C) and SIGTERM ask a running job to stop at its next step,
keep what it computed, and exit 130 (SIGTERM: 143).  A second signal aborts at once.

The continuation engine, sweeps and scans poll :func:`stop_requested` between steps.  Outside
:func:`handling_signals` (the Python API) nothing is installed and Ctrl-C raises
``KeyboardInterrupt`` as usual, which the engine also turns into ``status = "interrupted"``.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

_received: list[int] = []
_last: list[int] = []   # the signal of the last handled block, for its exit status
_polled = [True]  # False: the running work does not poll, so the first signal aborts at once


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM has been received inside :func:`handling_signals`."""
    return bool(_received)


def received_signal() -> int | None:
    """The first signal received (``signal.SIGINT`` or ``signal.SIGTERM``) in the running (or
    the last) :func:`handling_signals` block, or None."""
    got = _received or _last
    return got[0] if got else None


def exit_code() -> int:
    """130 after SIGINT, 143 after SIGTERM (128 + the signal number)."""
    return 128 + int(received_signal() or signal.SIGINT)


def abort_at_once() -> None:
    """Say that the work now running does not poll :func:`stop_requested` (one long compiled
    call): the next signal raises ``KeyboardInterrupt`` as soon as Python regains control."""
    _polled[0] = False
    if _received:
        raise KeyboardInterrupt


def _handler(signum, frame):
    if _received or not _polled[0]:
        _received.append(signum)
        raise KeyboardInterrupt  # the second signal, or work that does not poll: stop now
    _received.append(signum)
    name = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
    print(f"contin: {name}: stopping at the next step and keeping what was computed "
          "(send it again to abort at once)", file=sys.stderr, flush=True)


@contextlib.contextmanager
def handling_signals():
    """Install the stop-at-the-next-step handlers for SIGINT and SIGTERM (main thread only)."""
    _received.clear()
    _last.clear()
    _polled[0] = True
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in old:
        signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        # later Python-API calls in this process must not see this block's request
        _last[:] = _received
        _received.clear()
