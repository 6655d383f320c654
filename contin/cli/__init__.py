"""The ``contin`` command (typer). Exit status: 0 success, 2 bad input, 1 numerical failure, 130/143
interrupted; the message on stderr says what failed and what to try. ``--json`` prints exactly one
JSON object on stdout; progress and logs go to stderr.

One module per group of subcommands: :mod:`.branches` (eq, po, curves), :mod:`.workflows`
(analyze, hopf-type), :mod:`.design` (sensitivity), :mod:`.simulation` (simulate, sweep, scan), :mod:`.files` (plot, info,
problems); :mod:`.common` holds the app, the error mapping and the option parsing they share.
"""

from __future__ import annotations

import sys

import typer

from . import branches, design, files, simulation, workflows  # noqa: F401  (register the subcommands)
from .common import _fail, app, exit_code_for  # noqa: F401

def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"contin: warning: {message}", file=sys.stderr)


def main(argv=None):
    """The console script: click's usage errors become one line (exit 2), with ``--json`` one
    JSON object on stdout too."""
    import warnings

    try:  # typer >= 0.2x vendors click as typer._click
        from typer._click import exceptions as click
    except ImportError:  # pragma: no cover
        from click import exceptions as click

    warnings.showwarning = _show_warning
    args = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in args
    try:
        rv = typer.main.get_command(app).main(args=args, prog_name="contin",
                                               standalone_mode=False)
    except click.NoArgsIsHelpError as e:
        click.echo(e.ctx.get_help() if e.ctx else str(e))
        sys.exit(0)
    except click.UsageError as e:
        msg = e.format_message().replace("\n", " ")
        cmd = e.ctx.command_path if e.ctx else "contin"
        _fail(f"{msg} (see '{cmd} --help')", 2, "input_error", as_json)
        sys.exit(2)
    except click.ClickException as e:
        _fail(e.format_message(), e.exit_code, "input_error", as_json)
        sys.exit(e.exit_code)
    except (getattr(click, "Abort", KeyboardInterrupt), KeyboardInterrupt):
        _fail("interrupted", 130, "interrupted", as_json)
        sys.exit(130)
    sys.exit(rv if isinstance(rv, int) else 0)


def console():
    """The installed ``contin`` command: :func:`main`, then the exit without the interpreter's
    teardown once the output is out. Tearing down JAX (its compiled programs, thread pools and
    modules) takes 0.2-0.3 s after the result is printed, a sixth of a warm ``contin eq``.
    Skipped (a normal exit) while other threads or a dask cluster still run."""
    import os
    import threading

    try:
        main()
        code = 0
    except SystemExit as e:
        code = e.code
    if not isinstance(code, int):
        if code is not None:
            print(code, file=sys.stderr)
        code = 0 if code is None else 1
    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and t.is_alive() and not t.daemon]
    if others or "distributed" in sys.modules:
        sys.exit(code)
    import logging

    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can be said
            pass
    os._exit(code)


if __name__ == "__main__":
    console()
