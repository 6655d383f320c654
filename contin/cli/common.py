"""Shared pieces of the ``contin`` command (typer): the app, the error mapping (exit status 0
success, 2 bad input, 1 numerical failure, 130/143 interrupted; one line on stderr), the options
every command spells the same way, and their parsing."""

from __future__ import annotations

import functools
import json
import math
import sys
from typing import List, Optional

import numpy as np
import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode="markdown",
                  help="Numerical continuation and bifurcation analysis on JAX.")

def _version_callback(value: bool):
    if value:
        from .._version import __version__

        print(f"contin {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version_callback,
                                       is_eager=True, help="print contin's version and exit")):
    """Numerical continuation and bifurcation analysis on JAX: equilibria (LP, H with l1, BP),
    limit cycles (LPC, PD, NS, BPC, GR), two-parameter curves, simulation of non-smooth systems.
    Every command takes --help with worked examples; docs/cli.md has the option table."""


#: ``-q/--quiet`` and ``-v/--verbose``, on every subcommand (docs/cli.md, the option table)
QUIET_OPTION = typer.Option(False, "--quiet", "-q", help="no progress and no notes on stderr "
                            "(errors still go there)")
VERBOSE_OPTION = typer.Option(False, "--verbose", "-v", help="more on stderr: a line per "
                              "continuation step (step, parameter, Newton iterations, arclength "
                              "step), per value or chunk done, per file read")


#: options spelled and explained the same way in every command that has them
JSON_OPTION = typer.Option(False, "--json", help="print one JSON object on stdout")
#: the PROBLEM argument of the workflows, which default to the seed wheelset
WORKFLOW_PROBLEM = typer.Argument("aki_wheelset", help="problem (default: the seed wheelset)")
SET_OPTION = typer.Option(None, "--set", help="NAME=VALUE parameter override (repeatable)")
DS_OPTION = typer.Option(None, "--ds", help="initial arclength step")
DS_MAX_OPTION = typer.Option(None, "--ds-max", help="largest arclength step")
DS_MIN_OPTION = typer.Option(None, "--ds-min", help="smallest arclength step")
MAX_STEPS_OPTION = typer.Option(None, "--max-steps", min=1, help="most steps")

#: ``--event NAME=EXPR`` (contin.expressions: parsed against a whitelist, never run as code)
EVENT_OPTION = typer.Option(None, "--event", help="NAME=EXPR: locate where EXPR changes sign "
                            "(labels NAME1, NAME2, ...); EXPR of numbers, parameters, states, "
                            "for cycles T and amplitude_STATE, + - * / **, abs, sqrt, min, max "
                            "(repeatable)")

#: ``--columns`` of the commands that print a branch's table (contin.tables)
COLUMNS_OPTION = typer.Option(None, "--columns", help="comma-separated columns of the table of "
                              "special points, e.g. label,v,period,frequency,amplitude:y,"
                              "multipliers (a wrong name lists the ones there are)")


def examples(*commands: str) -> str:
    """The epilog of a subcommand's ``--help``: worked examples, one command each."""
    return "**Examples**\n\n" + "\n\n".join(f"    {c}" for c in commands)


def _err(msg: str) -> None:
    print(f"contin: {msg}", file=sys.stderr)


def _enable_cache() -> None:
    """JAX's persistent compilation cache and the exported traced programs, so a repeated run
    starts fast (contin.export_cache.enable_cache)."""
    from ..export_cache import enable_cache

    try:
        enable_cache()
    except Exception as e:  # the cache is an optimisation, never a reason to fail
        _err(f"warning: persistent compilation cache disabled ({e})")


def _fail(message: str, code: int, status: str, as_json: bool) -> None:
    """Report a failure: the message on stderr, and with ``--json`` one object on stdout."""
    _err(message)
    if as_json:
        print(json.dumps({"status": status, "message": message, "exit_code": code}))


def exit_code_for(status: str) -> int:
    """The exit status of a finished run (``docs/cli.md``, exit statuses)."""
    from ..status import FAILED

    if status == "interrupted":
        from ..interrupt import exit_code

        return exit_code()
    return 1 if status in FAILED else 0


def _guard(fn):
    """Map contin's errors to exit statuses and one-line messages (and, with ``--json``, one
    JSON object on stdout); SIGINT/SIGTERM ask the command to stop at its next step."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from ..errors import ContinError, InputError
        from ..interrupt import exit_code, handling_signals, stop_requested

        as_json = bool(kwargs.get("as_json"))
        try:
            with handling_signals():
                out = fn(*args, **kwargs)
                if stop_requested():  # the command kept its work and said where
                    raise typer.Exit(exit_code())
                return out
        except ContinError as e:
            status = "input_error" if isinstance(e, InputError) else getattr(e, "status",
                                                                            "newton_failed")
            _fail(str(e), e.exit_code, status, as_json)
            raise typer.Exit(e.exit_code)
        except KeyboardInterrupt:
            code = exit_code()
            _fail("interrupted; nothing was lost that had been written", code, "interrupted",
                  as_json)
            raise typer.Exit(code)

    return wrapper


def _parse_events(texts: Optional[List[str]], problem, cycle: bool) -> dict:
    """``--event NAME=EXPR`` options as ``{NAME: Event}`` (names unique)."""
    from ..curves.detect import BUILTIN_TYPES
    from ..errors import InputError
    from ..expressions import parse_event

    out = {}
    for text in texts or []:
        ev = parse_event(text, params=problem.param_names, states=problem.state_names,
                         cycle=cycle, builtin_types=BUILTIN_TYPES)
        if ev.name in out:
            raise InputError(f"--event {text!r}: the name {ev.name!r} is given twice")
        out[ev.name] = ev
    return out


def _parse_sets(sets: Optional[List[str]]) -> dict:
    from ..errors import InputError

    out = {}
    for item in sets or []:
        if "=" not in item:
            raise InputError(f"--set {item!r}: expected NAME=VALUE, e.g. --set kx=1e7")
        name, value = item.split("=", 1)
        name = name.strip()
        try:
            v = float(value)
        except ValueError:
            raise InputError(f"--set {item!r}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise InputError(f"--set {item!r}: parameters must be finite numbers")
        out[name] = v
    return out


def _parse_floats(text: Optional[str], what: str):
    from ..errors import InputError

    if text is None:
        return None
    try:
        vals = [float(s) for s in text.replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{what} {text!r}: expected numbers separated by commas") from None
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"{what} {text!r}: values must be finite")
    return vals


def _progress(what: str, quiet: bool, param: str, p0: float, stop: float, units=None,
              verbose: bool = False, max_steps=None):
    """Progress of a continuation on stderr (contin.progress): a bar on a terminal, a line every
    ~10 s in a log, a line per step with ``--verbose``; ``progress.on_point`` is the hook."""
    from ..progress import Progress

    return Progress(what, param=param, start=p0, stop=stop, units=units, quiet=quiet,
                    verbose=verbose, max_steps=max_steps)


def _deprecated(old: str, new: str) -> None:
    """A flag spelling kept for one release (CHANGELOG.md): say what to write instead."""
    _err(f"warning: {old} is deprecated and goes in contin 0.3; write {new}")


def _parse_window(text, param: str, option: str = "--window"):
    """``NAME=LO:HI`` (the range grammar; NAME the continued parameter) -> (LO, HI); the old
    ``LO,HI`` still works, deprecated."""
    from ..errors import InputError

    if text is None:
        return None
    if "=" in text:
        name, rng = text.split("=", 1)
        if name.strip() != param:
            raise InputError(f"{option} {text!r}: the window is on the continued parameter "
                             f"{param!r}; write {option} {param}=LO:HI")
        parts = rng.split(":")
    else:
        parts = text.split(",")
        if len(parts) == 2:
            _deprecated(f"{option} LO,HI", f"{option} {param}=LO:HI")
    try:
        lo, hi = (float(v) for v in parts)
    except ValueError:
        raise InputError(f"{option} {text!r}: expected {param}=LO:HI, e.g. "
                         f"{option} {param}=30:200") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError(f"{option} {text!r}: expected {param}=LO:HI with finite LO < HI")
    return lo, hi


def _parse_direction(text, option: str = "--direction"):
    """``up``/``down`` (the one spelling) -> +1/-1; ``+1``/``-1`` still work, deprecated."""
    from ..errors import InputError

    if text is None:
        return None
    t = str(text).strip().lower()
    if t in ("up", "down"):
        return 1 if t == "up" else -1
    if t in ("+1", "1", "-1"):
        word = "up" if t != "-1" else "down"
        _deprecated(f"{option} {text}", f"{option} {word}")
        return 1 if word == "up" else -1
    raise InputError(f"{option} {text!r}: expected up or down")


def _settings(ds, ds_max, ds_min, max_steps, direction):
    from ..continuation import Settings

    kw = {k: v for k, v in dict(ds=ds, ds_max=ds_max, ds_min=ds_min, max_steps=max_steps,
                                direction=direction).items() if v is not None}
    return Settings(**kw)


def _load_start(spec: str, problem=None, trust: bool = False):
    """The special point ``FILE:LABEL``, with its problem resolved by the trust model: a built-in
    name from ``problems/``, a user's problem only from ``--problem`` (SHA-256 checked)."""
    from ..branch import load, parse_file_label

    file, label = parse_file_label(spec)
    sp = load(file, problem=problem, trust_changed_problem=trust).point(label)
    sp.resolved_problem()
    return sp


#: the options every FILE:LABEL command takes (docs/reliability.md: the trust model)
_PROBLEM_OPTION = typer.Option(None, "--problem", help="the problem file (or module:attr) a "
                               "branch of a user's problem was computed with; contin never "
                               "loads code named in a file")
_TRUST_OPTION = typer.Option(False, "--trust-changed-problem", help="accept --problem although "
                             "its source's SHA-256 differs from the one the file recorded")


def _check_out(out, extensions=(".h5",), option="-o"):
    from ..io import check_output

    return check_output(out, extensions, option=option) if out else None


def _console():
    from rich.console import Console

    c = Console()
    return c if c.is_terminal else Console(width=120)


def _summary(branch, file, columns=None, quiet=False):
    """The table of special points (contin.tables: parameters and data with units), the end
    points' reasons and where the branch was written."""
    from rich.table import Table

    from ..tables import fmt, notes, table

    console = _console()
    headers, rows = table(branch, columns)
    varying = " and ".join(branch.varying) if len(branch.varying) > 1 else branch.param
    t = Table(title=f"{branch.problem_name}: {branch.kind} in {varying} "
                    f"({len(branch)} points, {branch.status})")
    numeric = [any(isinstance(r[j], (int, float)) and not isinstance(r[j], bool) for r in rows)
               for j in range(len(headers))]
    for h, num in zip(headers, numeric):
        t.add_column(h, justify="right" if num else "left")
    for r in rows:
        t.add_row(*[fmt(v) for v in r])
    console.print(t)
    console.print(f"status {branch.status}: {branch.message}", soft_wrap=True)
    if not quiet:
        for line in notes(branch):
            if branch.message not in line:
                console.print(line, soft_wrap=True)
        if file:
            console.print(f"branch written to {file}")


def _finish(branch, as_json, columns=None, quiet=False):
    """Print a finished run (table or JSON), say what was kept, and exit by its status."""
    from ..status import FAILED

    file = branch.file
    if as_json:
        obj = branch.to_dict(file)
        obj["exit_code"] = exit_code_for(branch.status)
        print(json.dumps(obj))
    else:
        _summary(branch, file, columns, quiet)
    if branch.status == "interrupted":
        _err(f"interrupted: the {len(branch)} points computed are in {file}; run the same "
             "command with --resume to go on" if file else
             f"interrupted after {len(branch)} points (nothing written: no -o)")
        raise typer.Exit(exit_code_for("interrupted"))
    if branch.status in FAILED:
        _err(f"the branch ended early ({branch.status}): {branch.message}" + (
            f" (the {len(branch)} points computed are in {file}; --resume goes on from the "
            "last one)" if file else ""))
        raise typer.Exit(1)



def _state_vector(prob, x):
    """``--x0`` as a state vector: n numbers, or NAME=VALUE entries over the problem's x0."""
    from ..errors import InputError

    if x is None or not isinstance(x, dict):
        return x
    vec = np.array(prob.x0, dtype=float)
    for name, value in x.items():
        if name not in prob.state_names:
            raise InputError(f"--x0: unknown state {name!r}; the states of {prob.name} are "
                             f"{', '.join(prob.state_names)}")
        if not math.isfinite(value):
            raise InputError(f"--x0 {name}={value}: values must be finite")
        vec[prob.state_names.index(name)] = value
    return vec


def _parse_over(text: str, option: str = "--over"):
    """``NAME=LO:HI`` (the range grammar without a count: the curves choose their own steps)."""
    from ..errors import InputError

    name, eq, rng = text.partition("=")
    parts = rng.split(":")
    form = f"{option} {text!r}: expected NAME=LO:HI, e.g. kx=1e6:1e9"
    if not eq or not name.strip() or len(parts) not in (2, 3):
        raise InputError(form)
    if len(parts) == 3:
        raise InputError(f"{option} {text!r}: no :N here (contin chooses the steps); "
                         "write NAME=LO:HI")
    try:
        lo, hi = (float(v) for v in parts)
    except ValueError:
        raise InputError(form) from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo == hi:
        raise InputError(f"{option} {text!r}: LO and HI must be finite and different")
    return name.strip(), min(lo, hi), max(lo, hi)


def _file_kind(path: str) -> str:
    """The ``kind`` of a contin HDF5 file, after the checks of :func:`contin.io.open_h5`."""
    from ..io import _attr, open_h5

    with open_h5(path) as f:
        return str(_attr(f, "kind"))


#: options shared by the simulation commands (simulate, sweep, scan)
_X0_OPTION = typer.Option(None, "--x0", help="initial state: n comma-separated numbers, or "
                          "NAME=VALUE,... over the problem's x0")
_DT_OPTION = typer.Option(None, "--dt", help="RK4 step (time units of the problem)")


def _parse_x0(text: Optional[str]):
    """``--x0``: n comma-separated numbers, or NAME=VALUE,... over the problem's x0 (finite
    numbers; the count and the names are checked against the problem)."""
    from ..errors import InputError

    if text is None:
        return None
    if not text.strip():
        raise InputError("--x0 '': give n comma-separated numbers or NAME=VALUE,...")
    if "=" not in text:
        return _parse_floats(text, "--x0")
    start = {}
    for item in text.split(","):
        k, eq, v = item.partition("=")
        if not eq or not k.strip():
            raise InputError(f"--x0 {text!r}: give n numbers or NAME=VALUE pairs (not both); "
                             f"{item!r} is not NAME=VALUE")
        try:
            val = float(v)
        except ValueError:
            raise InputError(f"--x0 {item!r}: {v!r} is not a number") from None
        if not math.isfinite(val):
            raise InputError(f"--x0 {item!r}: the initial state must be finite")
        start[k.strip()] = val
    return start


def _parse_range(text: str, what: str):
    """``NAME=LO:HI:COUNT`` -> (name, values); LO, HI finite, COUNT a whole number >= 1."""
    from ..errors import InputError

    name, eq, rng = text.partition("=")
    parts = rng.split(":")
    form = f"{what} {text!r}: expected NAME=LO:HI:COUNT, e.g. v=70:170:101"
    if not eq or not name.strip() or len(parts) != 3:
        raise InputError(form)
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(form) from None
    try:
        count = int(parts[2])
    except ValueError:
        raise InputError(f"{what} {text!r}: COUNT must be a whole number, got "
                         f"{parts[2]!r}") from None
    if count < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{what} {text!r}: COUNT must be >= 1 and LO, HI finite")
    if count > 1 and hi <= lo:
        raise InputError(f"{what} {text!r}: the range is reversed or empty (LO >= HI); sweep "
                         "down with --both or give LO < HI")
    return name.strip(), np.linspace(lo, hi, count)

