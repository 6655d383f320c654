"""User events as safe arithmetic expressions: ``--event "FAST=v-300"``.

An event ``NAME=EXPR`` marks the points of a branch where EXPR changes sign; they are labelled
NAME1, NAME2, ... EXPR is data, never code: it is parsed with :mod:`ast` and checked against a
whitelist, then evaluated by walking our own small tree. Nothing here calls ``eval``, ``exec`` or
``compile``. Allowed are numbers, parameter and state names, for cycles also ``T`` (the period)
and ``amplitude_<state>`` (max |x_i| over the orbit), ``+ - * / **``, unary ``+ -``, parentheses
and the calls ``abs(e)``, ``sqrt(e)``, ``min(e, e, ...)``, ``max(e, e, ...)``. Evaluation is in
floats and never raises: division by zero, ``sqrt`` of a negative and a negative base to a
fractional power give nan (the engine sees no sign change there), overflow gives inf.

Hand-written rather than a dependency: the whitelist walk is about a hundred lines, while
asteval or simpleeval allow far more (comparisons, strings, attributes) than an event needs.
"""

from __future__ import annotations

import ast
import difflib
import math
import operator
import re
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

from .errors import InputError

MAX_LENGTH = 500   # characters of NAME=EXPR
MAX_DEPTH = 50     # nesting of the expression tree
_ARITY = {"abs": (1, 1), "sqrt": (1, 1), "min": (2, None), "max": (2, None)}
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_REFUSED = {ast.Attribute: "attribute access", ast.Subscript: "subscripts",
            ast.Compare: "comparisons", ast.BoolOp: "and/or", ast.IfExp: "if/else",
            ast.Lambda: "lambda", ast.Starred: "starred arguments", ast.NamedExpr: ":=",
            ast.JoinedStr: "strings", ast.List: "lists", ast.Tuple: "tuples",
            ast.Dict: "dicts", ast.Set: "sets"}


def _div(a, b):
    return a / b if b != 0 else math.nan


def _pow(a, b):
    try:
        return math.pow(a, b)
    except ValueError:          # 0 ** -1, (-8) ** 0.5
        return math.nan
    except OverflowError:       # 10 ** 400, (-10) ** 401
        return -math.inf if a < 0 and b % 2 == 1 else math.inf


def _sqrt(a):
    return math.sqrt(a) if a >= 0 else math.nan    # nan >= 0 is False: nan


def _extreme(pick):
    return lambda *a: math.nan if any(map(math.isnan, a)) else pick(a)


_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: _div, ast.Pow: _pow}
_FUNCS = {"abs": abs, "sqrt": _sqrt, "min": _extreme(min), "max": _extreme(max)}


def _name_problem(name: str, builtin_types: Collection[str]) -> str | None:
    """Why ``name`` cannot name an event, or None when it can."""
    rule = "an event name is letters, digits and _, starting with a letter"
    if not name:
        return f"the event name is empty; {rule}"
    if not _NAME.match(name):
        return f"event name {name!r} is not allowed; {rule}"
    if name[-1].isdigit():
        return (f"event name {name!r} ends in a digit; labels are the name plus a number "
                f"({name}1 would be ambiguous), so end it in a letter or _, e.g. {name}_")
    clash = [t for t in builtin_types if t.upper() == name.upper()]
    if clash:
        return f"event name {name!r} is the built-in special-point type {clash[0]}; choose another"
    return None


def check_event_name(name: str, builtin_types: Collection[str]) -> None:
    """Raise one :class:`InputError` line when ``name`` cannot name an event."""
    problem = _name_problem(name, builtin_types)
    if problem:
        raise InputError(problem)


@dataclass(frozen=True)
class Event:
    """A parsed event: ``event(x, p)`` for equilibria (``x`` the state, ``p`` a dict of
    parameter values), ``event(c, p)`` for cycles (``c.T``, ``c.amplitude``, ``c.x0``)."""

    name: str
    text: str
    cycle: bool
    _tree: tuple = field(repr=False, compare=False)
    _lookups: tuple = field(repr=False, compare=False)   # (name, kind, state index)

    def __call__(self, point, p) -> float:
        env = {}
        for name, kind, i in self._lookups:
            if kind == "param":
                env[name] = float(p[name])
            elif kind == "state":
                env[name] = float((point.x0 if self.cycle else point)[i])
            elif kind == "T":
                env[name] = float(point.T)
            else:
                env[name] = float(point.amplitude[i])
        return float(_evaluate(self._tree, env))


def names_used(event: Event) -> set[str]:
    """The names ``event`` reads, e.g. ``{"v", "amplitude_y"}``: a caller computes amplitudes
    or the section point only when needed."""
    return {name for name, _, _ in event._lookups}


def _evaluate(tree, env):
    kind = tree[0]
    if kind == "num":
        return tree[1]
    if kind == "name":
        return env[tree[1]]
    if kind == "neg":
        return -_evaluate(tree[1], env)
    if kind == "bin":
        return tree[1](_evaluate(tree[2], env), _evaluate(tree[3], env))
    return tree[1](*(_evaluate(a, env) for a in tree[2]))


def _listing(names: Sequence[str]) -> str:
    return ", ".join(list(names[:4]) + (["..."] if len(names) > 4 else []))


def parse_event(text: str, *, params: Sequence[str], states: Sequence[str], cycle: bool,
                builtin_types: Collection[str]) -> Event:
    """Parse ``NAME=EXPR`` into an :class:`Event`; every refusal is one :class:`InputError` line
    that quotes the text and says what is allowed."""
    shown = (text[:80] if text.isprintable() else repr(text[:80])[1:-1]) + \
        ("..." if len(text) > 80 else "")
    prefix = f'--event "{shown}": '
    if len(text) > MAX_LENGTH:
        raise InputError(f"{prefix}the event is {len(text)} characters long; at most {MAX_LENGTH}")
    if "=" not in text:
        raise InputError(f"{prefix}expected NAME=EXPR, e.g. FAST=v-300")
    name, expr = (s.strip() for s in text.split("=", 1))
    problem = _name_problem(name, builtin_types)
    if problem:
        raise InputError(prefix + problem)
    params, states = list(params), list(states)
    cycle_names = (["T"] + [f"amplitude_{s}" for s in states]) if cycle else []
    allowed = (f"allowed: numbers, parameters ({_listing(params)}), states ({_listing(states)})"
               + (", T, amplitude_<state>" if cycle else "") + ", + - * / **, abs, sqrt, min, max")
    lookups: dict[str, tuple] = {}

    def fail(what):
        raise InputError(f"{prefix}{what}; {allowed}")

    def resolve(ident):
        found = ([("param", None)] if ident in params else []) + \
                [("state", i) for i, s in enumerate(states) if s == ident]
        if ident in cycle_names:
            found.append(("T", None) if ident == "T" else ("amp", states.index(ident[10:])))
        if len(found) > 1:
            fail(f"name {ident!r} is ambiguous (a parameter and a state, or more)")
        if found:
            lookups[ident] = (ident, *found[0])
            return
        if not cycle and (ident == "T" or ident.startswith("amplitude_")):
            fail(f"{ident!r} exists only for cycles (contin po), not in an equilibrium event")
        known = params + states + cycle_names
        close = [k for k in known if k.lower() == ident.lower()] or \
            difflib.get_close_matches(ident, known, n=1)
        fail(f"unknown name {ident!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))

    def build(node, depth):
        if depth > MAX_DEPTH:
            fail(f"the expression is nested more than {MAX_DEPTH} levels deep")
        seg = ast.get_source_segment(expr, node) or type(node).__name__
        if isinstance(node, ast.Constant):
            if type(node.value) not in (int, float):
                fail(f"{seg!r} is not a number")
            try:
                return ("num", float(node.value))
            except OverflowError:
                fail(f"the number {seg!r} is too large")
        if isinstance(node, ast.Name):
            resolve(node.id)
            return ("name", node.id)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            inner = build(node.operand, depth + 1)
            return ("neg", inner) if isinstance(node.op, ast.USub) else inner
        if isinstance(node, ast.BinOp):
            if type(node.op) not in _BINOPS:
                fail(f"the operator in {seg!r} is not allowed")
            return ("bin", _BINOPS[type(node.op)], build(node.left, depth + 1),
                    build(node.right, depth + 1))
        if isinstance(node, ast.Call):
            fname = node.func.id if isinstance(node.func, ast.Name) else None
            if fname not in _FUNCS:
                fail(f"the call {seg!r} is not allowed (only abs, sqrt, min, max)")
            if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
                fail(f"keyword or starred arguments in {seg!r} are not allowed")
            lo, hi = _ARITY[fname]
            if len(node.args) < lo or (hi is not None and len(node.args) > hi):
                need = f"{lo} argument" if lo == hi else f"{lo} or more arguments"
                fail(f"{fname} takes {need}, {seg!r} has {len(node.args)}")
            return ("call", _FUNCS[fname], tuple(build(a, depth + 1) for a in node.args))
        what = next((w for t, w in _REFUSED.items() if isinstance(node, t)), None)
        fail(f"{seg!r} is not allowed" + (f" ({what})" if what else ""))

    if not expr:
        fail("the expression is empty")
    try:
        tree = ast.parse(expr, mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        reason = getattr(exc, "msg", None) or type(exc).__name__
        fail(f"cannot parse the expression {expr!r} ({reason})")
    built = build(tree, 0)
    return Event(name, expr, cycle, built, tuple(lookups.values()))
