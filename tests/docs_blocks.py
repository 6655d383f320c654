"""The machinery of tests/test_docs.py: read the command blocks and tags of the markdown pages,
run them, compare the numbers they show with a real run, and rewrite shown output (update mode).

The format is documented at the top of tests/test_docs.py.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import re
import selectors
import shlex
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = ["README.md"] + sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))

DEFAULT_RTOL = 1e-6      # shown output: relative tolerance ...
DEFAULT_ATOL = 1e-12     # ... and absolute (round-off values such as sigma_min=7e-17)
DEFAULT_TIMEOUT = 900.0  # seconds per command

# --------------------------------------------------------------------------------------------
# numbers

_NUM = r"[-+\u2212]?(?:\d+(?:\.\d+)?|\.\d+)(?:[eE][-+]?\d+)?"
NUM_RE = re.compile(r"(?<![\w.])" + _NUM)
ELLIPSIS = "\u2026"      # … : any text within a line (or any value in JSON)
ELISION_LINE = {"...", ELLIPSIS}
_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def to_float(text: str) -> float:
    """A number as written in a page or an output (with a Unicode minus)."""
    return float(text.replace("\u2212", "-"))


def numbers(text: str) -> list[float]:
    """The numbers in a line of text: not the digits of words such as H1, y_w1 or eq.h5."""
    return [to_float(m.group()) for m in NUM_RE.finditer(text)]


def close(expected: float, actual: float, rtol: float, atol: float) -> bool:
    """Whether two numbers agree: |a - e| <= atol + rtol max(|e|, |a|) (NaN equals NaN)."""
    if math.isnan(expected) or math.isnan(actual):
        return math.isnan(expected) and math.isnan(actual)
    if math.isinf(expected) or math.isinf(actual):
        return expected == actual
    return abs(actual - expected) <= atol + rtol * max(abs(expected), abs(actual))


def rounded_close(shown: str, actual: float) -> bool:
    """Whether `shown` is `actual` rounded to the digits shown (half a unit of the last one)."""
    s = shown.replace("\u2212", "-").lstrip("+-")
    mant, _, exp = s.lower().partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    unit = 10.0 ** (-decimals + (int(exp) if exp else 0))
    return abs(to_float(shown) - actual) <= 0.5 * unit * (1 + 1e-9) + 1e-12 * abs(actual)


# --------------------------------------------------------------------------------------------
# one line of shown output against one line of real output

@dataclass
class LinePattern:
    """A shown line as a regex whose numbers are groups: text must match, numbers are compared.

    `…` matches any text (its numbers are not compared); a line ending in `...` matches any
    line that starts like it; runs of spaces and of box-drawing rules match any length."""

    text: str
    regex: re.Pattern
    numbers: list[str]

    @classmethod
    def of(cls, line: str) -> "LinePattern":
        text = line.rstrip()
        body, prefix = text, False
        if body.endswith("...") and body.strip() not in ELISION_LINE:
            body, prefix = body[:-3], True
        out, nums = [r"^\s*"], []
        for m in _LINE_TOKEN.finditer(body):
            tok = m.group()
            if m.lastgroup == "num":
                out.append("(" + _NUM + ")")
                nums.append(tok)
            elif m.lastgroup == "space":
                edge = m.start() == 0 or m.end() == len(body)
                out.append(r"\s*" if edge else r"\s+")
            elif m.lastgroup == "ell":
                out.append(".*?")
            elif m.lastgroup == "rule":
                out.append(re.escape(tok[0]) + "+")
            else:
                out.append(re.escape(tok))
        out.append(r".*$" if prefix else r"\s*$")
        return cls(text, re.compile("".join(out)), nums)

    def match(self, actual: str):
        """The actual numbers (as text) where the line matches, else None."""
        m = self.regex.match(actual.rstrip())
        return None if m is None else list(m.groups())

    def agrees(self, actual: str, rtol: float, atol: float) -> bool:
        got = self.match(actual)
        return got is not None and not compare_numbers(self.numbers, got, rtol, atol, "")


_LINE_TOKEN = re.compile(r"(?P<num>(?<![\w.])" + _NUM + r")|(?P<space>\s+)|(?P<ell>" + ELLIPSIS
                         + r")|(?P<rule>([\u2500\u2501\u2550])\5*)|(?P<other>.)")


def compare_numbers(exp: list[str], act: list[str], rtol: float, atol: float, where: str):
    """Problems of two lists of numbers (text) of one line, compared pairwise."""
    problems = []
    if len(exp) != len(act):
        problems.append(f"{where}: {len(exp)} numbers shown, {len(act)} in the output")
    for k, (e, a) in enumerate(zip(exp, act)):
        if not close(to_float(e), to_float(a), rtol, atol):
            problems.append(f"{where}, number {k + 1}: shown {e}, real {a} "
                            f"(rtol={rtol:g}, atol={atol:g})")
    return problems


# --------------------------------------------------------------------------------------------
# shown text output against real output

def split_segments(lines: list[str]):
    """Shown lines cut at the elision lines (`...` alone): (segments, free_start, free_end);
    each segment a list of (index in `lines`, LinePattern)."""
    segs, cur = [], []
    free_start = bool(lines) and lines[0].strip() in ELISION_LINE
    free_end = bool(lines) and lines[-1].strip() in ELISION_LINE
    for i, line in enumerate(lines):
        if line.strip() in ELISION_LINE:
            if cur:
                segs.append(cur)
            cur = []
        else:
            cur.append((i, LinePattern.of(line)))
    if cur:
        segs.append(cur)
    return segs, free_start, free_end


def align(segs, free_start, free_end, actual: list[str]):
    """Place every segment on consecutive actual lines, in order: a list (one per segment) of
    (start, [actual numbers per line]), or None when the text does not match."""

    def place(k, cursor):
        if k == len(segs):
            return [] if (free_end or cursor == len(actual)) else None
        seg = segs[k]
        starts = [0] if (k == 0 and not free_start) else range(cursor, len(actual) - len(seg) + 1)
        if k == len(segs) - 1 and not free_end:
            starts = [s for s in starts if s == len(actual) - len(seg)]
        for s in starts:
            got = []
            for j, (_, pat) in enumerate(seg):
                if s + j >= len(actual):
                    break
                m = pat.match(actual[s + j])
                if m is None:
                    break
                got.append(m)
            else:
                rest = place(k + 1, s + len(seg))
                if rest is not None:
                    return [(s, got)] + rest
        return None

    if not segs:
        return [] if (free_start or free_end or not actual) else None
    return place(0, 0)


def compare_text(shown: list[str], actual: list[str], rtol: float, atol: float):
    """Problems of shown output lines against the real output lines (empty list: they agree)."""
    segs, fs, fe = split_segments(shown)
    placed = align(segs, fs, fe, actual)
    if placed is None:
        diff = "\n".join(difflib.unified_diff(shown, actual, "shown", "real", lineterm="", n=2))
        return ["the text of the output differs from the page (numbers aside):\n" + diff]
    problems = []
    for seg, (start, got) in zip(segs, placed):
        for (i, pat), act in zip(seg, got):
            problems += compare_numbers(pat.numbers, act, rtol, atol,
                                        f"shown line {i + 1} ({pat.text.strip()[:60]!r})")
    return problems


def updated_text(shown: list[str], actual: list[str], rtol: float, atol: float) -> list[str]:
    """The shown lines rewritten from the real output: where the text still matches (numbers
    aside), only the lines whose numbers differ are replaced, and elisions and cut lines are
    kept; where it does not, the whole real output (elisions dropped, to be trimmed by hand)."""
    segs, fs, fe = split_segments(shown)
    if not segs:
        return list(shown) if (fs or fe) else list(actual)
    if not fs and not fe and len(segs) == 1:
        placed = [(0, None)]
        seg = segs[0]
        if len(seg) != len(actual):          # shown in full: the whole new output
            return [_cut_like(p.text, a) if p.text.endswith("...") else a
                    for (_, p), a in zip(seg, actual)] + actual[len(seg):]
    else:
        placed = align(segs, fs, fe, actual)
    if placed is None:     # the text changed: the whole real output, to be trimmed by hand
        return list(actual)
    out = list(shown)
    for seg, (start, _) in zip(segs, placed):
        for j, (i, pat) in enumerate(seg):
            if start + j >= len(actual) or pat.agrees(actual[start + j], rtol, atol):
                continue
            real = actual[start + j]
            out[i] = _cut_like(pat.text, real) if pat.text.endswith("...") else real
    return out


def _cut_like(shown: str, real: str) -> str:
    """`real` cut, like the shown line, at a word boundary near where the shown one was cut."""
    keep = len(shown) - 3
    if len(real) <= keep:
        return real
    cut = real[:keep]
    if " " in cut.strip():
        cut = cut[:cut.rstrip().rfind(" ") + 1]
    return cut.rstrip() + " ..."


# --------------------------------------------------------------------------------------------
# JSON with elisions

ELL_KEY = "@@\u2026"     # an elided member of an object
ELL = "@@\u2026@@"        # an elided item of a list, or a value that is not compared


def parse_elided_json(text: str):
    """A shown JSON value where `...` or `…` stands for left-out members of an object, left-out
    items of a list, or a value not compared. Raises ValueError if it is not such JSON."""
    out, stack, i, n, k = [], [], 0, len(text), 0
    last = ""
    while i < n:
        c = text[i]
        if c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(text[i:j + 1])
            last = '"'
            i = j + 1
            continue
        if text.startswith("...", i) or c == ELLIPSIS:
            width = 3 if text.startswith("...", i) else 1
            if last == ":" or not stack:
                out.append(json.dumps(ELL))
            elif stack[-1] == "{":
                out.append(json.dumps(f"{ELL_KEY}{k}") + ": null")
                k += 1
            else:
                out.append(json.dumps(ELL))
            last = "x"
            i += width
            continue
        if c in "{[":
            stack.append(c)
        elif c in "}]":
            if not stack:
                raise ValueError("unbalanced brackets")
            stack.pop()
        if not c.isspace():
            last = c
        out.append(c)
        i += 1
    try:
        return json.loads("".join(out))
    except json.JSONDecodeError as e:
        raise ValueError(str(e)) from None


def _elided(d: dict) -> bool:
    return any(k.startswith(ELL_KEY) for k in d)


def _path(path: str, key) -> str:
    return f"{path}[{key}]" if isinstance(key, int) else (f"{path}.{key}" if path else key)


def compare_json(exp, act, rtol, atol, ignore=(), path=""):
    """Problems of a shown JSON value (with elisions) against the real one: objects by their
    keys (all of them unless elided), lists item by item (an elided list: the shown items in
    order, the first at the start and the last at the end unless elided there), numbers within
    the tolerances, strings as a shown line (`…` and their numbers within the tolerances)."""
    where = path or "(top)"
    if isinstance(exp, str) and exp == ELL:
        return []
    if isinstance(exp, dict):
        if not isinstance(act, dict):
            return [f"{where}: shown an object, real {_short(act)}"]
        problems = []
        keys = [k for k in exp if not k.startswith(ELL_KEY)]
        for key in keys:
            if key not in act:
                problems.append(f"{_path(path, key)}: shown, missing in the real output")
            elif key not in ignore:
                problems += compare_json(exp[key], act[key], rtol, atol, ignore,
                                         _path(path, key))
        if not _elided(exp):
            extra = [k for k in act if k not in exp]
            if extra:
                problems.append(f"{where}: real output has keys not shown: {extra} "
                                "(show them, or elide with ...)")
        return problems
    if isinstance(exp, list):
        if not isinstance(act, list):
            return [f"{where}: shown a list, real {_short(act)}"]
        if _place_list(exp, act, rtol, atol, ignore) is not None:
            return []
        if ELL not in exp and len(exp) != len(act):
            return [f"{where}: {len(exp)} items shown, {len(act)} in the real output"]
        problems, cursor = [], 0       # each shown item against the real one most like it
        for e in (e for e in exp if not (isinstance(e, str) and e == ELL)):
            if cursor >= len(act):
                problems.append(f"{where}: more items shown than the real output has")
                break
            tries = [(len(compare_json(e, act[j], rtol, atol, ignore)), j)
                     for j in range(cursor, len(act))]
            j = min(tries)[1] if ELL in exp else cursor
            problems += compare_json(e, act[j], rtol, atol, ignore, _path(path, j))
            cursor = j + 1
        return problems or [f"{where}: the shown items are not found in this order"]
    if isinstance(exp, bool) or exp is None:
        return [] if (exp is act or exp == act and type(exp) is type(act)) else \
            [f"{where}: shown {json.dumps(exp)}, real {_short(act)}"]
    if isinstance(exp, (int, float)):
        if isinstance(act, bool) or not isinstance(act, (int, float)):
            return [f"{where}: shown {exp!r}, real {_short(act)}"]
        return [] if close(float(exp), float(act), rtol, atol) else \
            [f"{where}: shown {exp!r}, real {act!r} (rtol={rtol:g}, atol={atol:g})"]
    if isinstance(exp, str):
        if not isinstance(act, str):
            return [f"{where}: shown {json.dumps(exp)}, real {_short(act)}"]
        pat = LinePattern.of(exp)
        got = pat.match(act)
        if got is None:
            return [f"{where}: shown {json.dumps(exp)}, real {json.dumps(act)}"]
        return compare_numbers(pat.numbers, got, rtol, atol, where)
    return [f"{where}: cannot compare {exp!r}"]


def _short(v) -> str:
    s = json.dumps(v)
    return s if len(s) < 80 else s[:77] + "..."


def _place_list(exp, act, rtol, atol, ignore):
    """Indices of `act` the shown items of `exp` stand for, or None."""
    segs, cur = [], []
    for e in exp:
        if isinstance(e, str) and e == ELL:
            segs.append(cur)
            cur = []
        else:
            cur.append(e)
    segs.append(cur)
    free_start = exp[:1] == [ELL]
    free_end = exp[-1:] == [ELL]
    pieces = [p for p in segs if p]
    if ELL not in exp:
        if len(exp) != len(act):
            return None
        ok = all(not compare_json(e, a, rtol, atol, ignore) for e, a in zip(exp, act))
        return list(range(len(act))) if ok else None

    def fits(piece, s):
        return s + len(piece) <= len(act) and all(
            not compare_json(e, act[s + j], rtol, atol, ignore) for j, e in enumerate(piece))

    def place(k, cursor):
        if k == len(pieces):
            return [] if (free_end or cursor == len(act)) else None
        piece = pieces[k]
        starts = [0] if (k == 0 and not free_start) else range(cursor, len(act) - len(piece) + 1)
        if k == len(pieces) - 1 and not free_end:
            starts = [s for s in starts if s == len(act) - len(piece)]
        for s in starts:
            if fits(piece, s):
                rest = place(k + 1, s + len(piece))
                if rest is not None:
                    return list(range(s, s + len(piece))) + rest
        return None

    return place(0, 0)


def merge_json(exp, act, rtol, atol, ignore=()):
    """The shown value with the real values put in, in the shape shown (elisions kept; objects
    shown in full get the real keys)."""
    if isinstance(exp, str) and exp == ELL:
        return exp
    if isinstance(exp, dict) and isinstance(act, dict):
        if _elided(exp):
            out = {}
            for k, v in exp.items():
                if k.startswith(ELL_KEY):
                    out[k] = v
                elif k in act:
                    out[k] = v if k in ignore else merge_json(v, act[k], rtol, atol, ignore)
            return out
        return {k: (exp[k] if k in ignore and k in exp else
                    merge_json(exp[k], v, rtol, atol, ignore) if k in exp else v)
                for k, v in act.items()}
    if isinstance(exp, list) and isinstance(act, list):
        if ELL not in exp:
            return [merge_json(exp[j], a, rtol, atol, ignore) if j < len(exp) else a
                    for j, a in enumerate(act)]
        idx = _place_list(exp, act, rtol, atol, ignore)
        if idx is None:   # map the shown items onto the real ones by position from each end
            shown = [j for j, e in enumerate(exp) if not (isinstance(e, str) and e == ELL)]
            first_ell = exp.index(ELL)
            idx = []
            for j in shown:
                idx.append(j if j < first_ell else len(act) - (len(exp) - j))
        out, it = [], iter(idx)
        for e in exp:
            if isinstance(e, str) and e == ELL:
                out.append(e)
            else:
                a = next(it)
                out.append(merge_json(e, act[a], rtol, atol, ignore) if 0 <= a < len(act) else e)
        return out
    if isinstance(exp, str) and isinstance(act, str):
        pat = LinePattern.of(exp)
        if ELLIPSIS in exp and pat.match(act) is not None:
            return exp
        return act
    if (isinstance(exp, (int, float)) and not isinstance(exp, bool) and
            isinstance(act, (int, float)) and not isinstance(act, bool)):
        return exp if close(float(exp), float(act), rtol, atol) else act
    return act


def _leaves(v):
    """The leaf values of a JSON value in document order (keys excluded; an elided member of
    an object counts as none, an elided item of a list as one)."""
    if isinstance(v, dict):
        for k, x in v.items():
            if not k.startswith(ELL_KEY):
                yield from _leaves(x)
    elif isinstance(v, list):
        for x in v:
            yield from _leaves(x)
    else:
        yield v


def _same_shape(a, b) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(_same_shape(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_shape(x, y) for x, y in zip(a, b))
    return not isinstance(a, (dict, list)) and not isinstance(b, (dict, list))


_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|\.\.\.|' + ELLIPSIS +
                         r"|-?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|true|false|null|[{}\[\]:,]")


def updated_json(text: str, exp, new) -> str:
    """The shown JSON text with the values of `new` (same shape as `exp`) put in place of the
    old ones, keeping the page's layout; re-laid out when the shape changed."""
    if not _same_shape(exp, new):
        return render_json(new)
    old_leaves, new_leaves = list(_leaves(exp)), list(_leaves(new))
    out, pos, k = [], 0, 0
    tokens = list(_JSON_TOKEN.finditer(text))
    for t, m in enumerate(tokens):
        tok = m.group()
        nxt = tokens[t + 1].group() if t + 1 < len(tokens) else ""
        prev = tokens[t - 1].group() if t else ""
        is_leaf = tok not in "{}[]:," and not (tok.startswith('"') and nxt == ":")
        if tok in ("...", ELLIPSIS):
            is_leaf = prev == ":" or _in_list(tokens, t)
        if not is_leaf:
            continue
        o, v = old_leaves[k], new_leaves[k]
        k += 1
        if o is v or (type(o) is type(v) and o == v):
            continue
        out.append(text[pos:m.start()])
        out.append(json.dumps(v))
        pos = m.end()
    out.append(text[pos:])
    return "".join(out)


def _in_list(tokens, t) -> bool:
    depth = 0
    for m in reversed(tokens[:t]):
        g = m.group()
        if g in "}]":
            depth += 1
        elif g in "{[":
            if depth == 0:
                return g == "["
            depth -= 1
    return False


def render_json(v, width: int = 100) -> str:
    """A JSON value laid out as the pages do: items packed into lines of `width`, a container
    that does not fit broken over lines, one space of indent per level."""
    return "\n".join(_render(v, 0, width))


def _compact(v) -> str:
    if isinstance(v, dict):
        items = ["..." if k.startswith(ELL_KEY) else f"{json.dumps(k)}: {_compact(x)}"
                 for k, x in v.items()]
        return "{" + ", ".join(items) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_compact(x) for x in v) + "]"
    if isinstance(v, str) and v == ELL:
        return "..."
    return json.dumps(v)


def _render(v, indent, width, lead=""):
    """The lines of `v` (the first starting with `lead`) at `indent`: compact when it fits,
    else its items packed into lines, a container that does not fit on a line of its own broken
    in turn."""
    one = lead + _compact(v)
    if indent + len(one) <= width or not isinstance(v, (dict, list)) or not v:
        return [" " * indent + one]
    opening, closing = ("{", "}") if isinstance(v, dict) else ("[", "]")
    if isinstance(v, dict):
        items = [("", ELL) if k.startswith(ELL_KEY) else (json.dumps(k) + ": ", x)
                 for k, x in v.items()]
    else:
        items = [("", x) for x in v]
    lines, cur, empty = [], " " * indent + lead + opening, True
    for n, (key, x) in enumerate(items):
        sep = "," if n < len(items) - 1 else closing
        piece = key + _compact(x) + sep
        gap = "" if empty else " "
        if len(cur) + len(gap) + len(piece) <= width:
            cur, empty = cur + gap + piece, False
            continue
        if indent + 1 + len(piece) <= width or not isinstance(x, (dict, list)):
            lines.append(cur)
            cur, empty = " " * (indent + 1) + piece, False
            continue
        lines.append(cur)
        sub = _render(x, indent + 1, width, key)
        lines += sub[:-1]
        cur, empty = sub[-1] + sep, False
    lines.append(cur)
    return lines


# --------------------------------------------------------------------------------------------
# the pages

_FENCE = re.compile(r"^(\s*)(```+|~~~+)\s*([\w+-]*)\s*$")
_TAG = re.compile(r"<!--\s*(docs-test|docs-file|docs-cmd|docs-number):(.*?)-->", re.S)
_CONTIN = re.compile(r"^(?:\w+=\S*\s+)*contin(?:\s|$)")
SHELL_INFOS = {"console", "bash", "sh", "shell"}


@dataclass
class Command:
    """One command of a block, with the output the page shows (None: not shown)."""

    cmd: str
    line: int                       # 1-based line of the page
    shown: list[str] | None = None
    exit: int = 0
    out_span: tuple[int, int] | None = None   # page lines (0-based, end excluded) of `shown`


@dataclass
class Block:
    """A fenced console/bash block with contin commands, or a file the page writes."""

    page: str
    line: int                       # 1-based line of the fence
    info: str
    indent: str
    commands: list[Command]
    opts: dict
    not_run: list[str] = field(default_factory=list)     # non-contin lines of a bash block
    files: list[tuple[str, str]] = field(default_factory=list)   # written before the block
    setup: list[str] = field(default_factory=list)

    @property
    def marker(self) -> str | None:
        if "long" in self.opts:
            return "long"
        if "slow" in self.opts:
            return "slow"
        return None

    @property
    def name(self) -> str:
        words = self.commands[0].cmd.split()
        k = next((i for i, w in enumerate(words) if w == "contin"), 0)
        what = " ".join(words[k + 1:k + 3])
        more = f" +{len(self.commands) - 1}" if len(self.commands) > 1 else ""
        return f"{self.page}:{self.line} {what}{more}"

    def tol(self, page_opts: dict) -> tuple[float, float]:
        rtol = float(self.opts.get("rtol", page_opts.get("rtol", DEFAULT_RTOL)))
        atol = float(self.opts.get("atol", page_opts.get("atol", DEFAULT_ATOL)))
        return rtol, atol


@dataclass
class Number:
    """A number in prose, tagged with the command and JSON field it comes from."""

    page: str
    line: int
    text: str                       # the number as written
    cmd: str
    field: str
    opts: dict
    span: tuple[int, int]           # character offsets of `text` in the page


@dataclass
class Page:
    path: str
    text: str
    opts: dict
    blocks: list[Block]
    numbers: list[Number]
    cmds: dict                      # docs-cmd names -> (command, opts)


def parse_opts(text: str) -> dict:
    """`key=value key="a value" flag` -> dict (a bare flag maps to "")."""
    out = {}
    for tok in shlex.split(text):
        k, eq, v = tok.partition("=")
        out[k.strip()] = v if eq else ""
    return out


def _line_of(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def parse_page(path: str, text: str | None = None) -> Page:
    """The command blocks, files and tagged numbers of a page (path relative to the root)."""
    if text is None:
        text = (ROOT / path).read_text(encoding="utf-8")
    lines = text.split("\n")
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line) + 1)
    page_opts, cmds, nums, blocks = {}, {}, [], []
    tags: dict[int, list] = {}
    for m in _TAG.finditer(text):
        tags.setdefault(_line_of(text, m.start()), []).append(m)
    for ms in tags.values():                       # named commands first: numbers use them
        for m in ms:
            if m.group(1) == "docs-cmd":
                opts = parse_opts(m.group(2))
                if "name" not in opts or "cmd" not in opts:
                    raise ValueError(f"{path}:{_line_of(text, m.start())}: docs-cmd needs "
                                     "name= and cmd=")
                cmds[opts["name"]] = (opts["cmd"], opts)
    pending_opts, pending_files, pending_setup, pending_nums = {}, [], [], []
    i = 0
    while i < len(lines):
        ln = i + 1
        for m in tags.get(ln, []):
            kind, body = m.group(1), m.group(2)
            if kind == "docs-test":
                o = parse_opts(body.strip().split("\n")[0])
                if "page" in o:
                    page_opts.update({k: v for k, v in o.items() if k != "page"})
                else:
                    if "setup" in o:
                        pending_setup.append(o.pop("setup"))
                    pending_opts.update(o)
            elif kind == "docs-file":
                first, _, rest = body.strip("\n ").partition("\n")
                if rest.strip():                      # a file the page does not show
                    pending_files.append((first.strip(),
                                          textwrap.dedent(rest).strip("\n") + "\n"))
                else:                                 # the next fenced block is the file
                    pending_opts["_file"] = first.strip()
            elif kind == "docs-number":
                n = _number(path, text, m, parse_opts(body), cmds)
                if "text" in n.opts:                  # a number in the next block's comments
                    pending_nums.append(n)
                else:
                    nm = re.match(r"\s*(" + _NUM + ")", text[m.end():m.end() + 40])
                    if nm is None:
                        raise ValueError(f"{path}:{n.line}: docs-number is not followed by a "
                                         "number (or give text=)")
                    n.text = nm.group(1)
                    n.span = (m.end() + nm.start(1), m.end() + nm.end(1))
                    nums.append(n)
        f = _FENCE.match(lines[i])
        if not f:
            i += 1
            continue
        indent, fence, info = f.group(1), f.group(2), f.group(3).lower()
        j = i + 1
        while j < len(lines) and not (lines[j].strip().startswith(fence[:3]) and
                                      lines[j].strip().strip(fence[0]) == ""):
            j += 1
        body = [x[len(indent):] if x.startswith(indent) else x.lstrip() for x in lines[i + 1:j]]
        for n in pending_nums:                        # find each in a comment of this block
            for q in range(i + 1, j):
                hash_at = lines[q].find("#")
                hit = None if hash_at < 0 else re.search(
                    r"(?<![\w.])" + re.escape(n.opts["text"]) + r"(?![\w])", lines[q][hash_at:])
                num = NUM_RE.search(n.opts["text"])
                if hit and num:
                    n.text = num.group()
                    n.line = q + 1
                    at = starts[q] + hash_at + hit.start() + num.start()
                    n.span = (at, at + len(num.group()))
                    break
            else:
                raise ValueError(f"{path}:{n.line}: docs-number text={n.opts['text']!r} is not "
                                 "in a # comment of the next block")
            nums.append(n)
        pending_nums = []
        if "_file" in pending_opts:
            pending_files.append((pending_opts.pop("_file"), "\n".join(body) + "\n"))
        elif info in SHELL_INFOS:
            blk = _shell_block(path, ln, info, indent, body, i + 1, pending_opts)
            if blk is not None:
                blk.files, blk.setup = pending_files, pending_setup
                blocks.append(blk)
                pending_files, pending_setup = [], []
            pending_opts = {}
        else:
            pending_opts = {}
        i = j + 1
    for blk in blocks:                 # a page's `slow` applies to its blocks not `fast`
        if "slow" in page_opts and "fast" not in blk.opts and "long" not in blk.opts:
            blk.opts["slow"] = ""
    return Page(path, text, page_opts, blocks, nums, cmds)


def _number(path, text, m, opts, cmds) -> Number:
    line = _line_of(text, m.start())
    cmd = opts.get("cmd", "")
    if cmd in cmds:
        opts = {**cmds[cmd][1], **{k: v for k, v in opts.items() if k != "cmd"}}
        cmd = cmds[cmd][0]
    if not _CONTIN.match(cmd) or not opts.get("field"):
        raise ValueError(f"{path}:{line}: docs-number needs cmd= (a contin command or a "
                         "docs-cmd name) and field=")
    return Number(path, line, "", cmd, opts["field"], opts, (0, 0))


def _shell_block(path, ln, info, indent, body, first, opts) -> Block | None:
    """A console block (`$ ` commands, the rest their output) or a bash block (one command a
    line, none of them with output shown); None when no command is a contin command."""
    commands, not_run = [], []
    if info == "console":
        cur = None
        k = 0
        while k < len(body):
            line = body[k]
            if line.startswith("$ "):
                cmd, start = line[2:], k
                while cmd.rstrip().endswith("\\") and k + 1 < len(body):
                    k += 1
                    cmd = cmd.rstrip()[:-1].rstrip() + " " + body[k].strip()
                cur = Command(cmd.strip(), first + start + 1, [], 0,
                              (first + k + 1, first + k + 1))
                commands.append(cur)
            elif cur is not None:
                cur.shown.append(line)
                cur.out_span = (cur.out_span[0], first + k + 1)
            k += 1
        for c in commands:
            while c.shown and not c.shown[-1].strip():
                c.shown.pop()
                c.out_span = (c.out_span[0], c.out_span[1] - 1)
            if c.shown and re.fullmatch(r"\[exit (\d+)\]", c.shown[-1].strip()):
                c.exit = int(re.fullmatch(r"\[exit (\d+)\]", c.shown[-1].strip()).group(1))
                c.shown.pop()
                c.out_span = (c.out_span[0], c.out_span[1] - 1)
            if not c.shown:
                c.shown = None
    else:
        k = 0
        while k < len(body):
            line, start = body[k], k
            while line.rstrip().endswith("\\") and k + 1 < len(body):
                k += 1
                line = line.rstrip()[:-1].rstrip() + " " + body[k].strip()
            k += 1
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            commands.append(Command(line.strip(), first + start + 1, None,
                                    int(opts.get("exit", 0))))
    run = [c for c in commands if _CONTIN.match(c.cmd)]
    not_run = [c.cmd for c in commands if not _CONTIN.match(c.cmd)]
    if not run:
        return None
    return Block(path, ln, info, indent, run, dict(opts), not_run)


def load_pages(paths=None) -> list[Page]:
    return [parse_page(p) for p in (paths or PAGES)]


# --------------------------------------------------------------------------------------------
# running

def contin_bin_dir(tmp: Path) -> str:
    """A folder whose `contin` is the console script of this interpreter (or a shim for it)."""
    here = Path(sys.executable).parent
    if (here / "contin").exists():
        return str(here)
    found = shutil.which("contin")
    if found:
        return str(Path(found).parent)
    shim = tmp / "bin" / "contin"
    shim.parent.mkdir(parents=True, exist_ok=True)
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m contin.cli "$@"\n')
    shim.chmod(0o755)
    return str(shim.parent)


def cache_dir() -> str:
    """The shared JAX compilation cache: $CONTIN_CACHE_DIR, else the CLI's default."""
    return os.environ.get("CONTIN_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "contin", "jax")


def command_env(bindir: str) -> dict:
    env = dict(os.environ)
    for k in ("COLUMNS", "LINES", "FORCE_COLOR"):
        env.pop(k, None)
    env.update(PATH=bindir + os.pathsep + env.get("PATH", ""), CONTIN_CACHE_DIR=cache_dir(),
               MPLBACKEND="Agg", PYTHONUNBUFFERED="1", NO_COLOR="1",
               CONTIN_PROGRESS_EVERY="100000")   # no plain progress lines (timing-dependent)
    return env


@dataclass
class Result:
    cmd: str
    rc: int
    stdout: str
    combined: str                   # stdout and stderr in the order they came
    seconds: float
    cached: bool = False            # taken from an earlier run of the same command


def run_command(cmd: str, cwd: Path, env: dict, timeout: float) -> Result:
    """Run one shell command line, keeping stdout alone and stdout+stderr interleaved."""
    t0 = time.perf_counter()
    p = subprocess.Popen(["bash", "-c", cmd], cwd=cwd, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, start_new_session=True)
    sel = selectors.DefaultSelector()
    sel.register(p.stdout, selectors.EVENT_READ, "out")
    sel.register(p.stderr, selectors.EVENT_READ, "err")
    out, both, open_ = [], [], 2
    while open_:
        left = timeout - (time.perf_counter() - t0)
        if left <= 0:
            os.killpg(p.pid, 9)
            p.wait()
            both.append(f"\n[killed after {timeout:g} s]".encode())
            break
        for key, _ in sel.select(timeout=min(left, 5.0)):
            chunk = os.read(key.fileobj.fileno(), 65536)
            if not chunk:
                sel.unregister(key.fileobj)
                open_ -= 1
                continue
            both.append(chunk)
            if key.data == "out":
                out.append(chunk)
    rc = p.wait()
    dec = lambda b: _ANSI.sub("", b"".join(b).decode("utf-8", "replace"))  # noqa: E731
    return Result(cmd, rc, dec(out), dec(both), time.perf_counter() - t0)


def output_lines(text: str) -> list[str]:
    lines = [x.rstrip() for x in text.split("\n")]
    while lines and not lines[-1]:
        lines.pop()
    return lines


def shown_json(cmd: Command):
    """The shown output as JSON with elisions, or None when it is text."""
    if not cmd.shown or cmd.shown[0].lstrip()[:1] not in "{[":
        return None
    try:
        return parse_elided_json("\n".join(cmd.shown))
    except ValueError:
        return None


def parse_stdout_json(stdout: str):
    """The JSON object a command printed (the whole stdout, else its last JSON line)."""
    try:
        return json.loads(stdout)
    except json.JSONDecodeError:
        pass
    lines = stdout.split("\n")
    for k in range(len(lines) - 1, -1, -1):
        if lines[k].lstrip().startswith(("{", "[")):
            try:
                return json.loads("\n".join(lines[k:]))
            except json.JSONDecodeError:
                continue
    raise ValueError("the command printed no JSON on stdout")


def check_command(c: Command, r: Result, rtol, atol, ignore) -> list[str]:
    """Problems of one command's run against the page: its exit status and its shown output."""
    problems = []
    if r.rc != c.exit:
        tail = "\n".join(output_lines(r.combined)[-15:])
        problems.append(f"exit status {r.rc}, the page says {c.exit}; output ends:\n{tail}")
    if c.shown is None:
        return problems
    exp = shown_json(c)
    if exp is not None:
        try:
            act = parse_stdout_json(r.stdout)
        except ValueError as e:
            return problems + [f"{e}; output:\n{r.combined[:2000]}"]
        return problems + compare_json(exp, act, rtol, atol, ignore)
    return problems + compare_text(c.shown, output_lines(r.combined), rtol, atol)


def new_shown(c: Command, r: Result, rtol, atol, ignore) -> list[str] | None:
    """The shown output of `c` rewritten from the run `r` (None: keep it as it is)."""
    if c.shown is None:
        return None
    exp = shown_json(c)
    if exp is not None:
        try:
            act = parse_stdout_json(r.stdout)
        except ValueError:
            return None
        if not compare_json(exp, act, rtol, atol, ignore):
            out = list(c.shown)
        else:
            new = merge_json(exp, act, rtol, atol, ignore)
            out = updated_json("\n".join(c.shown), exp, new).split("\n")
    else:
        actual = output_lines(r.combined)
        if not compare_text(c.shown, actual, rtol, atol):
            out = list(c.shown)
        else:
            out = updated_text(c.shown, actual, rtol, atol)
    if r.rc != 0:
        out.append(f"[exit {r.rc}]")
    return out


def field_value(obj, path: str):
    """`special_points[label=H1].params.v`, `hopf[0].lpc[0].v`: a value inside a JSON object."""
    cur = obj
    for part in re.findall(r"[^.\[\]]+|\[[^\]]*\]", path):
        if part.startswith("["):
            sel = part[1:-1]
            if "=" in sel:
                k, v = sel.split("=", 1)
                cur = next((x for x in cur if str(x.get(k)) == v), None)
                if cur is None:
                    raise KeyError(f"no item with {k}={v} at {path!r}")
            else:
                cur = cur[int(sel)]
        else:
            cur = cur[part]
    return cur


def check_number(n: Number, obj) -> str | None:
    """A problem of one tagged prose number against the JSON its command printed, or None."""
    try:
        value = field_value(obj, n.field)
    except (KeyError, IndexError, TypeError, ValueError) as e:
        return f"{n.page}:{n.line}: field {n.field!r} of `{n.cmd}`: {e}"
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return f"{n.page}:{n.line}: field {n.field!r} of `{n.cmd}` is {value!r}, not a number"
    value = float(value) * float(n.opts.get("scale", 1.0))
    if "abs" in n.opts:
        value = abs(value)
    if "rtol" in n.opts or "atol" in n.opts:
        ok = close(to_float(n.text), value, float(n.opts.get("rtol", 0.0)),
                   float(n.opts.get("atol", 0.0)))
        how = f"rtol={n.opts.get('rtol', 0)}, atol={n.opts.get('atol', 0)}"
    else:
        ok = rounded_close(n.text, value)
        how = "rounded to the digits shown"
    if ok:
        return None
    return (f"{n.page}:{n.line}: the page says {n.text}, `{n.cmd}` gives {n.field} = "
            f"{value!r} ({how})")


def format_like(shown: str, value: float) -> str:
    """`value` written with the digits of `shown` (decimals, or significant digits with an
    exponent), for rewriting a prose number."""
    s = shown.replace("\u2212", "-")
    mant, e, exp = s.lower().partition("e")
    if e:
        digits = len(mant.lstrip("+-").replace(".", "").lstrip("0"))
        m, x = f"{value:.{max(digits - 1, 0)}e}".split("e")
        out = f"{m}e{int(x)}"
    else:
        decimals = len(mant.split(".")[1]) if "." in mant else 0
        out = f"{value:.{decimals}f}"
    if shown.startswith("\u2212") or (shown.startswith("-") is False and out.startswith("-")
                                      and "\u2212" in shown):
        out = out.replace("-", "\u2212")
    if shown.startswith("+") and not out.startswith("-"):
        out = "+" + out
    return out


# --------------------------------------------------------------------------------------------
# a page's run: its blocks in order, in one folder

def _tokens(cmd: str) -> list[str]:
    try:
        return shlex.split(cmd, comments=True)
    except ValueError:
        return cmd.split()


def files_of(cmd: str) -> tuple[set, set, set]:
    """(files read, files written, prefixes written) of a command, from its arguments: `-o X`
    writes X (a prefix without extension: X_*), a FILE.h5 or FILE.h5:LABEL argument reads it
    (the `-o` file too with --resume)."""
    toks = _tokens(cmd)
    out = None
    for i, t in enumerate(toks):
        if t in ("-o", "--output") and i + 1 < len(toks):
            out = toks[i + 1]
        elif t.startswith("--output="):
            out = t.split("=", 1)[1]
    reads = {t.split(":")[0] for t in toks if re.fullmatch(r"[\w./-]+\.h5(:\w+)?", t)}
    if out is not None and "--resume" not in toks:
        reads.discard(out)
    writes, prefixes = set(), set()
    if out is not None:
        (writes if "." in Path(out).name else prefixes).add(out)
    return reads, writes, prefixes


class Session:
    """What the pages of one session share: the console script, the compilation cache, and the
    runs of commands that read no file (the same command gives the same output and files on
    any page, so it runs once)."""

    def __init__(self, base: Path):
        self.base = base
        self.env = command_env(contin_bin_dir(base))
        self.cache: dict[str, tuple[Result, Path]] = {}

    def run(self, cmd: str, folder: Path, timeout: float) -> Result:
        """Run `cmd` in `folder`; a command that reads no file of the folder is taken from an
        earlier run where there is one, with the files it wrote."""
        pure = self.pure(cmd, folder)
        key = " ".join(_tokens(cmd))           # the comment after `#` aside
        if pure and key in self.cache:
            r, saved = self.cache[key]
            shutil.copytree(saved, folder, dirs_exist_ok=True)
            return Result(r.cmd, r.rc, r.stdout, r.combined, 0.0, cached=True)
        before = _snapshot(folder)
        r = run_command(cmd, folder, self.env, timeout)
        if pure:
            saved = self.base / "cache" / str(len(self.cache))
            saved.mkdir(parents=True)
            for rel, stamp in _snapshot(folder).items():
                if before.get(rel) != stamp:
                    (saved / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(folder / rel, saved / rel)
            self.cache[key] = (r, saved)
        return r

    @staticmethod
    def pure(cmd: str, folder: Path) -> bool:
        """Whether `cmd` is contin commands (one, or joined by &&) whose arguments name no file
        of `folder` other than the outputs they write."""
        line = cmd.split("#")[0]
        parts = [p.strip() for p in line.split("&&")]
        if re.search(r"[;|<>`$]|&(?!&)", line.replace("&&", "")) or \
                not all(p.startswith("contin ") for p in parts):
            return False
        outs: set = set()
        for part in parts:
            toks = _tokens(part)
            if "--resume" in toks:
                return False
            outs |= {toks[i + 1] for i, t in enumerate(toks[:-1]) if t in ("-o", "--output")}
            if any((folder / t.split(":")[0]).exists() for t in toks[1:]
                   if t.split(":")[0] not in outs and not t.startswith("-") and t.split(":")[0]):
                return False
        return True


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for f in folder.rglob("*"):
        if f.is_file():
            st = f.stat()
            out[str(f.relative_to(folder))] = (st.st_mtime_ns, st.st_size)
    return out


class PageRun:
    """The folder of one page and the blocks run in it so far."""

    def __init__(self, page: Page, session: Session):
        self.page, self.session = page, session
        self.folder = session.base / page.path.replace("/", "_").removesuffix(".md")
        self.ran: set[int] = set()
        self.times: dict[int, float] = {}
        self.folder.mkdir(parents=True, exist_ok=True)
        for blk in page.blocks:                 # the page's files, shown or not
            for name, content in blk.files:
                target = self.folder / name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text(content, encoding="utf-8")

    def _io(self):
        io = []
        for blk in self.page.blocks:
            io.append(_block_io([c.cmd for c in blk.commands]))
        return io

    def needs(self, k: int, cmds: list[str] | None = None) -> list[int]:
        """The earlier blocks that write files block k (or commands `cmds` after the page's
        blocks), or they in turn, read."""
        io = self._io()
        if cmds is not None:
            io.append(_block_io(cmds))
            k = len(io) - 1
        need, todo = set(), [k]
        while todo:
            j = todo.pop()
            for f in io[j][0]:
                for i in range(j - 1, -1, -1):
                    _, w, p = io[i]
                    if f in w or any(f.startswith(x + "_") for x in p):
                        if i not in need:
                            need.add(i)
                            todo.append(i)
                        break
        return sorted(need)

    def run_block(self, k: int) -> list[tuple[Command, Result]]:
        blk = self.page.blocks[k]
        for cmd in blk.setup:
            subprocess.run(["bash", "-c", cmd], cwd=self.folder, env=self.session.env,
                           check=True, stdout=subprocess.DEVNULL)
        timeout = float(blk.opts.get("timeout", DEFAULT_TIMEOUT))
        out = []
        t0 = time.perf_counter()
        for c in blk.commands:
            out.append((c, self.session.run(c.cmd, self.folder, timeout)))
        self.times[k] = time.perf_counter() - t0
        self.ran.add(k)
        return out

    def prepare(self, k: int, cmds: list[str] | None = None) -> list[int]:
        """Run (unchecked) the earlier blocks that block k (or `cmds`) needs and that have not
        run yet."""
        todo = [j for j in self.needs(k, cmds) if j not in self.ran]
        for j in todo:
            self.run_block(j)
        return todo

    def check_block(self, k: int) -> tuple[list[str], list[tuple[Command, Result]]]:
        self.prepare(k)
        blk = self.page.blocks[k]
        rtol, atol = blk.tol(self.page.opts)
        ignore = tuple(x for x in blk.opts.get("ignore", "").split(",") if x)
        results = self.run_block(k)
        problems = []
        for c, r in results:
            ps = check_command(c, r, rtol, atol, ignore)
            if ps:
                problems.append(f"$ {c.cmd}   ({self.page.path}:{c.line}, {r.seconds:.1f} s)\n  "
                                + "\n  ".join(p.replace("\n", "\n  ") for p in ps))
        return problems, results

    def json_of(self, cmd: str, timeout: float = DEFAULT_TIMEOUT):
        """The JSON `cmd` (a tagged prose number's command) prints, run in the page's folder
        after the blocks it needs."""
        self.prepare(len(self.page.blocks), [cmd])
        r = self.session.run(cmd, self.folder, timeout)
        if r.rc != 0:
            raise RuntimeError(f"`{cmd}` exited {r.rc}:\n{r.combined[-3000:]}")
        return parse_stdout_json(r.stdout), r

    def check_numbers(self, cmd: str) -> tuple[list[str], Result]:
        nums = number_commands(self.page)[cmd]
        obj, r = self.json_of(cmd, float(nums[0].opts.get("timeout", DEFAULT_TIMEOUT)))
        return [p for p in (check_number(n, obj) for n in nums) if p], r


def _block_io(cmds: list[str]):
    reads, writes, prefixes = set(), set(), set()
    for cmd in cmds:
        r, w, p = files_of(cmd)
        reads |= {f for f in r if f not in writes and
                  not any(f.startswith(x + "_") for x in prefixes)}
        writes |= w
        prefixes |= p
    return reads, writes, prefixes


def number_commands(page: Page) -> dict[str, list[Number]]:
    groups: dict[str, list[Number]] = {}
    for n in page.numbers:
        groups.setdefault(n.cmd, []).append(n)
    return groups


def number_value(n: Number, obj) -> float:
    v = float(field_value(obj, n.field)) * float(n.opts.get("scale", 1.0))
    return abs(v) if "abs" in n.opts else v


# --------------------------------------------------------------------------------------------
# update mode

def update_pages(paths, include_long=False, prose=False, log=print) -> list[str]:
    """Rewrite the shown output of every block of the pages from a real run (with `prose` also
    the tagged numbers); returns the pages changed. Long blocks run only with include_long."""
    changed = []
    session = Session(Path(tempfile.mkdtemp(prefix="contin-docs-")))
    for path in paths:
        page = parse_page(path)
        run = PageRun(page, session)
        text = page.text
        starts = [0]
        for line in text.split("\n"):
            starts.append(starts[-1] + len(line) + 1)
        edits = []   # (start char, end char, new text)
        skipped = set()
        for k, blk in enumerate(page.blocks):
            why = ("long (--long runs it)" if blk.marker == "long" and not include_long else
                   blk.opts.get("skip") if "skip" in blk.opts else
                   "it needs a block not run" if set(run.needs(k)) & skipped else None)
            if why:
                log(f"{blk.name}: not run: {why}")
                skipped.add(k)
                continue
            rtol, atol = blk.tol(page.opts)
            ignore = tuple(x for x in blk.opts.get("ignore", "").split(",") if x)
            run.prepare(k)
            results = run.run_block(k)
            log(f"{blk.name}: {run.times[k]:.1f} s")
            for c, r in results:
                if r.rc != c.exit:
                    log(f"  warning: `{c.cmd}` exited {r.rc}, the page says {c.exit}: not "
                        f"rewritten; output ends:\n    " +
                        "\n    ".join(output_lines(r.combined)[-5:]))
                    continue
                new = new_shown(c, r, rtol, atol, ignore)
                old = None if c.shown is None else c.shown + ([f"[exit {c.exit}]"] if c.exit
                                                               else [])
                if new is None or new == old:
                    continue
                s, e = c.out_span[0], c.out_span[1] + (1 if c.exit else 0)
                edits.append((starts[s], starts[e] - 1,
                              "\n".join(blk.indent + x if x else x for x in new)))
                log(f"  rewritten: {c.cmd}")
        if prose:
            for cmd, nums in number_commands(page).items():
                if "long" in nums[0].opts and not include_long:
                    log(f"{path} numbers of `{cmd}`: long, not run")
                    continue
                try:
                    obj, _ = run.json_of(cmd)
                except (RuntimeError, ValueError) as err:
                    log(f"  warning: {err}")
                    continue
                for n in nums:
                    if check_number(n, obj) is not None:
                        new = format_like(n.text, number_value(n, obj))
                        edits.append((n.span[0], n.span[1], new))
                        log(f"  {path}:{n.line}: {n.text} -> {new}")
        for s, e, new in sorted(edits, reverse=True):
            text = text[:s] + new + text[e:]
        if text != page.text:
            (ROOT / path).write_text(text, encoding="utf-8")
            changed.append(path)
    return changed
