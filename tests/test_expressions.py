"""contin.expressions: user events parsed against a whitelist and evaluated by a tree walk."""

import ast
import math
from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest

from contin.errors import InputError
from contin.expressions import MAX_LENGTH, check_event_name, names_used, parse_event

TYPES = {"EP", "LP", "H", "BP", "LPC", "PD", "NS", "BPC", "GR", "GH", "BT", "ZH", "CP", "CPC"}
PARAMS = ["v", "mu", "k1", "k2", "k3"]
STATES = ["x0", "y", "z"]
X = np.array([0.5, -2.0, 3.0])
P = {"v": 300.0, "mu": 0.15, "k1": 1.0, "k2": 2.0, "k3": 3.0}
CYCLE = SimpleNamespace(T=0.04, amplitude=np.array([0.1, 0.004, 0.2]), x0=np.array([1.5, -0.3, 0.0]))


def eq(text):
    return parse_event(text, params=PARAMS, states=STATES, cycle=False, builtin_types=TYPES)


def po(text):
    return parse_event(text, params=PARAMS, states=STATES, cycle=True, builtin_types=TYPES)


@pytest.mark.parametrize("text, expected", [
    ("FAST=v-300", 0.0),
    ("A=v - 299.5", 0.5),
    ("A=max(abs(x0), y)**2", 0.25),
    ("A=min(y, z, x0, -7)", -7.0),
    ("A=-2**2", -4.0),
    ("A=(-2)**2", 4.0),
    ("A=2**3**2", 512.0),
    ("A=1 + 2*3 - 4/8", 6.5),
    ("A=1e-3", 1e-3),
    ("A=+mu*k2 - -k1", 1.3),
    ("A=sqrt(k3 + 1)", 2.0),
    ("A= z / (k1 + k2) ", 1.0),
])
def test_equilibrium_values(text, expected):
    event = eq(text)
    value = event(X, P)
    assert type(value) is float and value == pytest.approx(expected, rel=1e-15, abs=1e-15)


def test_event_fields_and_names_used():
    event = eq("FAST = v - 300")
    assert (event.name, event.text, event.cycle) == ("FAST", "v - 300", False)
    assert names_used(event) == {"v"}
    assert names_used(eq("A=max(abs(x0), y)**2 + 1")) == {"x0", "y"}
    assert names_used(po("AMP=2*amplitude_y - 0.01 + x0")) == {"amplitude_y", "x0"}
    assert names_used(po("A=sqrt(T)")) == {"T"}


def test_cycle_values():
    assert po("AMP=2*amplitude_y - 0.01")(CYCLE, P) == pytest.approx(-0.002)
    assert po("TLONG=sqrt(T)")(CYCLE, P) == pytest.approx(0.2)
    assert po("A=x0 + y")(CYCLE, P) == pytest.approx(1.2)        # the point on the section
    assert po("A=max(amplitude_x0, amplitude_z) - mu")(CYCLE, P) == pytest.approx(0.05)


def test_only_needed_attributes_are_read():
    class Lazy:
        T = 0.5
        x0 = np.zeros(3)

        @property
        def amplitude(self):
            raise AssertionError("amplitude computed though unused")

    assert po("A=T - 0.25")(Lazy(), P) == 0.25


@pytest.mark.parametrize("text, expected", [
    ("A=v/0", math.nan), ("A=0/0", math.nan), ("A=sqrt(y)", math.nan),
    ("A=y**0.5", math.nan), ("A=0**-1", math.nan), ("A=min(sqrt(y), 1)", math.nan),
    ("A=10**400", math.inf), ("A=(-10)**401", -math.inf), ("A=1e308*10", math.inf),
    ("A=1e308*10 - 1e308*10", math.nan),
])
def test_no_exceptions_during_evaluation(text, expected):
    value = eq(text)(X, P)
    assert math.isnan(value) if math.isnan(expected) else value == expected


def test_no_eval_exec_compile():
    """No eval or exec; compile only as ast.parse calls it, to an AST (PyCF_ONLY_AST), never
    to a code object."""
    real_compile = compile

    def ast_only(source, filename, mode, flags=0, *args, **kwargs):
        assert flags & ast.PyCF_ONLY_AST, "compile to code"
        return real_compile(source, filename, mode, flags, *args, **kwargs)

    with mock.patch("builtins.eval", side_effect=AssertionError("eval")), \
            mock.patch("builtins.exec", side_effect=AssertionError("exec")), \
            mock.patch("builtins.compile", side_effect=ast_only) as spy:
        assert eq("A=max(abs(x0), y)**2 + sqrt(v) - 1e-3")(X, P) == pytest.approx(
            0.25 + math.sqrt(300) - 1e-3)
        assert po("A=2*amplitude_y - T")(CYCLE, P) == pytest.approx(-0.032)
        with pytest.raises(InputError):
            eq("A=__import__('os').system('true')")
    assert spy.call_count == 3                       # each parse went through ast.parse


def refused(text, *fragments, cycle=False):
    with pytest.raises(InputError) as info:
        (po if cycle else eq)(text)
    message = str(info.value)
    assert "\n" not in message and message.startswith('--event "')
    for fragment in fragments:
        assert fragment in message, message
    return message


ALLOWED = "allowed: numbers, parameters (v, mu, k1, k2, ...), states (x0, y, z), + - * / **"


@pytest.mark.parametrize("text, fragment", [
    ("A=v-300x", "cannot parse the expression 'v-300x'"),
    ("A=(v", "cannot parse the expression '(v'"),
    ("A=v\n-3", "--event \"A=v\\n-3\": cannot parse the expression 'v\\n-3'"),
    ("A=x0.__class__", "'x0.__class__' is not allowed (attribute access)"),
    ("A=x0[0]", "'x0[0]' is not allowed (subscripts)"),
    ("A=__import__('os')", "the call \"__import__('os')\" is not allowed (only abs, sqrt, min, max)"),
    ("A=open('f')", "the call \"open('f')\" is not allowed"),
    ("A=eval('1')", "the call \"eval('1')\" is not allowed"),
    ("A=(lambda: 1)()", "the call '(lambda: 1)()' is not allowed"),
    ("A=lambda: 1", "'lambda: 1' is not allowed (lambda)"),
    ("A=v < 300", "'v < 300' is not allowed (comparisons)"),
    ("A=v and mu", "(and/or)"),
    ("A=v if mu else k1", "(if/else)"),
    ("A='abc'", "\"'abc'\" is not a number"),
    ("A=f'{v}'", "(strings)"),
    ("A=1j", "'1j' is not a number"),
    ("A=" + "9" * 400, "is too large"),
    ("A=True", "'True' is not a number"),
    ("A=None", "'None' is not a number"),
    ("A=v//2", "the operator in 'v//2' is not allowed"),
    ("A=v%2", "the operator in 'v%2' is not allowed"),
    ("A=~1", "'~1' is not allowed"),
    ("A=not v", "'not v' is not allowed"),
    ("A=(v, mu)", "(tuples)"),
    ("A=abs(x=v)", "keyword or starred arguments in 'abs(x=v)' are not allowed"),
    ("A=min(*y)", "keyword or starred arguments"),
    ("A=abs(v, mu)", "abs takes 1 argument, 'abs(v, mu)' has 2"),
    ("A=sqrt()", "sqrt takes 1 argument, 'sqrt()' has 0"),
    ("A=max(v)", "max takes 2 or more arguments, 'max(v)' has 1"),
    ("A=vv - 300", "unknown name 'vv' (did you mean 'v'?)"),
    ("A=MU", "unknown name 'MU' (did you mean 'mu'?)"),
    ("A=qqq", "unknown name 'qqq'"),
    ("A=T - 0.06", "'T' exists only for cycles"),
    ("A=amplitude_y", "'amplitude_y' exists only for cycles"),
    ("A=", "the expression is empty"),
])
def test_expression_refusals(text, fragment):
    assert refused(text, fragment).endswith(ALLOWED + ", abs, sqrt, min, max")


def test_cycle_refusals_and_listing():
    message = refused("A=amplitude_q", "unknown name 'amplitude_q' (did you mean 'amplitude_",
                      cycle=True)
    assert "states (x0, y, z), T, amplitude_<state>, + - * / **" in message
    refused("A=TT", "did you mean 'T'?", cycle=True)


def test_ambiguous_names():
    def parse(text, params, states, cycle=False):
        return parse_event(text, params=params, states=states, cycle=cycle, builtin_types=TYPES)

    with pytest.raises(InputError, match="name 'a' is ambiguous"):
        parse("E=a+1", ["a", "b"], ["a", "y"])
    assert parse("E=b+y", ["a", "b"], ["a", "y"])([0, 4], {"a": 1, "b": 2}) == 6.0  # unused: fine
    with pytest.raises(InputError, match="name 'T' is ambiguous"):
        parse("E=T", ["T"], ["y"], cycle=True)
    assert parse("E=T", ["T"], ["y"])([0.0], {"T": 7.0}) == 7.0     # a parameter T of an equilibrium


@pytest.mark.parametrize("text, fragment", [
    ("V300=v-300", "event name 'V300' ends in a digit; labels are the name plus a number "
                   "(V3001 would be ambiguous)"),
    ("=v", "the event name is empty"),
    (" =v", "the event name is empty"),
    ("lp=v", "event name 'lp' is the built-in special-point type LP"),
    ("Cpc=v", "is the built-in special-point type CPC"),
    ("H=v", "type H"),
    ("1A=v", "event name '1A' is not allowed; an event name is letters, digits and _"),
    ("_A=v", "event name '_A' is not allowed"),
    ("A B=v", "event name 'A B' is not allowed"),
    ("A.b=v", "event name 'A.b' is not allowed"),
    ("v-300", "expected NAME=EXPR"),
    ("", "expected NAME=EXPR"),
])
def test_name_refusals(text, fragment):
    with pytest.raises(InputError) as info:
        eq(text)
    message = str(info.value)
    assert message.startswith(f'--event "{text}": ') and fragment in message and "\n" not in message


def test_length_and_depth_limits():
    long_text = "A=" + "+".join(["v"] * 300)
    assert len(long_text) > MAX_LENGTH
    message = refused(long_text, f"characters long; at most {MAX_LENGTH}")
    assert len(message) < 250                                      # the quote is cut short
    refused("A=" + "-" * 200 + "v", "nested more than 50 levels deep")
    assert eq("A=" + "(" * 120 + "v" + ")" * 120)(X, P) == 300.0    # parentheses add no depth
    refused("A=" + "(" * 240 + "v" + ")" * 240, "cannot parse")    # the parser's own limit
    refused("A=" + "abs(" * 60 + "v" + ")" * 60, "nested more than 50 levels deep")
    assert eq("A=" + "-" * 40 + "v")(X, P) == 300.0


def test_check_event_name():
    check_event_name("AMP", TYPES)
    check_event_name("V300_", TYPES)
    check_event_name("TLONG", TYPES)
    for name, fragment in [("V3001", "ends in a digit"), ("", "empty"), ("bpc", "type BPC"),
                           ("a-b", "not allowed")]:
        with pytest.raises(InputError, match=fragment) as info:
            check_event_name(name, TYPES)
        assert not str(info.value).startswith("--event")
