"""Shared pieces of the ``contin`` command (typer): the app, error mapping, option parsing. Exit status: 0 success, 2 bad input, 1 numerical failure; the
message on stderr says what failed and what to try. ``--json`` prints exactly one JSON object on
stdout; progress and logs go to stderr.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
from typing import List, Optional

import numpy as np
import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode="markdown",
                  help="Numerical continuation and bifurcation analysis on JAX.")

#: ``-q/--quiet`` and ``-v/--verbose``, on every subcommand (docs/cli.md, the option table)
QUIET_OPTION = typer.Option(False, "--quiet", "-q", help="no progress and no notes on stderr "
                            "(errors still go there)")
VERBOSE_OPTION = typer.Option(False, "--verbose", "-v", help="a line per step on stderr "
                              "(step, parameter, Newton iterations, step size) and each special "
                              "point as it is located")


def examples(*commands: str) -> str:
    """The epilog of a subcommand's ``--help``: worked examples, one command each."""
    return "**Examples**\n\n" + "\n\n".join(f"    {c}" for c in commands)


def _err(msg: str) -> None:
    print(f"contin: {msg}", file=sys.stderr)


def _enable_cache() -> None:
    """JAX's persistent compilation cache, so a repeated run starts fast."""
    import jax

    d = os.environ.get("CONTIN_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "contin", "jax")
    try:
        os.makedirs(d, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", d)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    except Exception as e:  # the cache is an optimisation, never a reason to fail
        _err(f"warning: persistent compilation cache disabled ({e})")


def _fail(message: str, code: int, status: str, as_json: bool) -> None:
    """Report a failure: the message on stderr, and with ``--json`` one object on stdout."""
    _err(message)
    if as_json:
        print(json.dumps({"status": status, "message": message, "exit_code": code}))


def exit_code_for(status: str) -> int:
    """The exit status of a finished run (design.md contract 5)."""
    from ..continuation import FAILED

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


def _progress(quiet: bool, param: str, p0: float, stop: float):
    """A rich progress bar on stderr, driven by the parameter's distance from the start."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    prog = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                    TextColumn("{task.fields[status]}"), TimeElapsedColumn(),
                    console=console, transient=True, disable=quiet or not console.is_terminal)
    span = abs(stop - p0) or 1.0
    task = prog.add_task(f"continuing in {param}", total=span, status="")

    def on_point(i, pt):
        p = float(pt.u[-1])
        prog.update(task, completed=min(abs(p - p0), span),
                    status=f"{param}={p:.6g}  points={i + 1}")

    return prog, on_point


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


#: the options every FILE:LABEL command takes (design.md: trust model)
_PROBLEM_OPTION = typer.Option(None, "--problem", help="the problem file (or module:attr) a "
                               "branch of a user's problem was computed with; contin never "
                               "loads code named in a file")
_TRUST_OPTION = typer.Option(False, "--trust-changed-problem", help="accept --problem although "
                             "its source's SHA-256 differs from the one the file recorded")


def _check_out(out, extensions=(".h5",), option="-o"):
    from ..io import check_output

    return check_output(out, extensions, option=option) if out else None


def _hopf_rows(branch):
    rows = []
    for sp in branch.special("H"):
        d = sp.data
        rows.append({"label": sp.label, branch.param: sp.params[branch.param],
                     "omega": d.get("omega"), "frequency_hz": d.get("frequency_hz"),
                     "l1": d.get("l1"), "re_c1": None if d.get("c1") is None else d["c1"][0],
                     "type": d.get("hopf_type"), "converged": sp.converged})
    return rows


def _console():
    from rich.console import Console

    c = Console()
    return c if c.is_terminal else Console(width=120)


def _summary(branch, file):
    from rich.table import Table

    console = _console()
    t = Table(title=f"{branch.problem_name}: {branch.kind} in {branch.param} "
                    f"({len(branch)} points, {branch.status})")
    for col in ("label", branch.param, "x", "data"):
        t.add_column(col)
    t.caption = f"status {branch.status}: {branch.message}"
    for sp in branch.special_points:
        data = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in sp.data.items() if k != "c1")
        x = "[" + ", ".join(f"{v:.4g}" for v in sp.x) + "]"
        t.add_row(sp.label, f"{sp.params[branch.param]:.10g}", x, data)
    console.print(t)
    if file:
        console.print(f"branch written to {file}")


def _finish(branch, as_json):
    """Print a finished run (table or JSON), say what was kept, and exit by its status."""
    from ..continuation import FAILED

    file = branch.file
    if as_json:
        obj = branch.to_dict(file)
        obj["exit_code"] = exit_code_for(branch.status)
        print(json.dumps(obj))
    else:
        _summary(branch, file)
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


def _parse_over(text: str):
    from ..errors import InputError

    try:
        name, rng = text.split("=", 1)
        lo, hi = (float(v) for v in rng.split(":"))
    except ValueError:
        raise InputError(f"--over {text!r}: expected NAME=LO:HI, e.g. kx=1e6:1e9") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo == hi:
        raise InputError(f"--over {text!r}: LO and HI must be finite and different")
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

