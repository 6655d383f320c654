"""How a run ended: one enum shared by every curve, the brute-force jobs' runs and the CLI.

A :class:`Status` is a ``str`` (``enum.StrEnum``), so ``branch.status == "completed"`` and JSON
keep working; files store its value. Exit codes (``docs/cli.md``, exit statuses): 0 for the
endings that are results, 1 for numerical failures, 130/143 (the signal) for an interrupt.
"""

from __future__ import annotations

import enum


class Status(enum.StrEnum):
    """Why a curve (or a run) ended."""

    COMPLETED = "completed"          # reached the stop value (or a natural end: BT, GH, limit)
    MAX_STEPS = "max_steps"          # ran out of steps (resumable)
    LEFT_WINDOW = "left_window"      # left the parameter window asked for
    BOUND = "bound"                  # reached the edge of a parameter's or the model's domain
    DIVERGED = "diverged"            # the state, the period or the monodromy grew without bound
    NEWTON_FAILED = "newton_failed"  # the corrector failed at the minimum step (resumable)
    INTERRUPTED = "interrupted"      # a signal or Ctrl-C (resumable)

    @property
    def failed(self) -> bool:
        """A numerical failure (exit status 1)."""
        return self in (Status.NEWTON_FAILED, Status.DIVERGED)

    @property
    def resumable(self) -> bool:
        """The branch can be continued from its last point (``--resume``): every ending but
        the three that reached what was asked for or the edge of the domain."""
        return self not in (Status.COMPLETED, Status.BOUND, Status.LEFT_WINDOW)


#: every status, as the strings files and JSON carry
STATUSES = tuple(s.value for s in Status)
#: how an optimiser (contin.design) ends: converged and max_evaluations exit 0, infeasible 1
OPTIMISER_STATUSES = ("converged", "infeasible", "max_evaluations")
#: the numerical failures (an infeasible design among them)
FAILED = (Status.NEWTON_FAILED.value, Status.DIVERGED.value, "infeasible")


def status_of(text: str) -> Status:
    """The :class:`Status` of a stored string (files of every format version use these words)."""
    try:
        return Status(str(text))
    except ValueError:
        from .errors import InputError

        raise InputError(f"unknown status {text!r}; one of {', '.join(STATUSES)}") from None
