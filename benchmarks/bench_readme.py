"""Time and peak memory of the README's commands, as a user runs them (whole process).

Runs the set-up job (``contin analyze aki_wheelset``) and every ``contin`` line of the README's
"A short tour" block in order, in one temporary folder, each as its own process, and reports
wall time and peak resident memory (``os.wait4``'s ``ru_maxrss`` of that process). The baseline,
run in the same command, is ``contin --version`` (interpreter start-up and contin's import):
each command's time is also given as a ratio to it, because these machines are noisy.

    python benchmarks/bench_readme.py [--skip-long] [--cache DIR]

``--skip-long`` leaves out the commands the README marks as taking minutes (the bogie's cycle
branch and its plot). The compile cache is ``--cache`` (default: a fresh folder, so the first
command of a kind compiles, as on a fresh machine; give the same folder twice for warm runs).
Prints a table and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
README = os.path.join(HERE, "..", "README.md")
#: commands that take minutes (left out by --skip-long)
LONG = ("contin po beq.h5", "contin plot bpo.h5")


def tour_commands(path: str = README) -> list[str]:
    """The ``contin`` lines of the README's tour blocks (continuations joined, comments cut)."""
    text = open(path, encoding="utf-8").read()
    m = re.search(r"## A short tour\n(.*?)\n## ", text, re.S)
    blocks = re.findall(r"```bash\n(.*?)```", m.group(1), re.S) if m else []
    if not blocks:
        raise SystemExit("README.md has no '## A short tour' section with bash blocks")
    lines, cur = [], ""
    for raw in "".join(blocks).splitlines():
        cur += raw.rstrip()
        if cur.endswith("\\"):
            cur = cur[:-1] + " "
            continue
        cmd = cur.split("  #")[0].split(" #")[0].strip()
        cur = ""
        if cmd.startswith("contin "):
            lines.append(cmd)
    return lines


def run(cmd: str, cwd: str, env: dict) -> tuple[float, float, int]:
    """(wall s, peak RSS MiB, exit code) of one command in its own process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(shlex.split(cmd), cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    return wall, usage.ru_maxrss / 1024.0, os.waitstatus_to_exitcode(status)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--skip-long", action="store_true")
    ap.add_argument("--cache", default=None)
    args = ap.parse_args()
    if shutil.which("contin") is None:
        raise SystemExit("the contin console script is not on PATH (pip install .)")
    work = tempfile.mkdtemp(prefix="contin-readme-")
    cache = args.cache or os.path.join(work, "cache")
    env = dict(os.environ, CONTIN_CACHE_DIR=cache, MPLBACKEND="Agg")
    cmds = ["contin analyze aki_wheelset"] + tour_commands()
    if args.skip_long:
        cmds = [c for c in cmds if not c.startswith(LONG)]
    base = min(run("contin --version", work, env)[0] for _ in range(3))
    rows = []
    for c in cmds:
        wall, rss, code = run(c, work, env)
        rows.append({"command": c, "wall_s": round(wall, 2), "ratio": round(wall / base, 1),
                     "peak_mib": round(rss), "exit": code})
        print(f"{wall:8.2f} s {wall / base:7.1f}x {rss:8.0f} MiB  exit {code}  {c}",
              file=sys.stderr, flush=True)
    print(f"\n{'wall (s)':>9} {'/base':>7} {'peak (MiB)':>10} {'exit':>4}  command")
    for r in rows:
        print(f"{r['wall_s']:9.2f} {r['ratio']:7.1f} {r['peak_mib']:10d} {r['exit']:4d}  "
              f"{r['command'][:90]}")
    print(f"baseline `contin --version`: {base:.2f} s; cache {cache}")
    print(json.dumps({"benchmark": "readme", "baseline_s": round(base, 3), "cache": cache,
                      "rows": rows}))


if __name__ == "__main__":
    main()
