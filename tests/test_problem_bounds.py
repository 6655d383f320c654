"""Every built-in problem declares where it is defined (``param_bounds``, issue 11).

The bounds are open intervals of the values where the equations make sense (a division by the
parameter, a speed, a mass, a dead band), not plausibility ranges: stiffnesses and dampings that
only multiply stay free.  Fast: no continuation runs, only field evaluations.
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import contin
from contin import InputError, load_problem

#: the parameters each built-in problem bounds; every problem must be listed (an empty set is a
#: decision: the abstract validation problems are defined for every real parameter value)
EXPECTED = {
    "ab": set(),
    "aki_wheelset": {"v", "m", "I", "r0", "a", "L"},
    "bautin": set(),
    "brusselator": set(),
    "brusselator_1d": {"A", "L"},
    "cusp_of_cycles": set(),
    "fold": set(),
    "hopf_abs": set(),
    "hopf_deadband": {"eta"},
    "hopf_normal_form": set(),
    "lorenz": set(),
    "pitchfork": set(),
    "rossler": set(),
    "sim_torus": set(),
    "wang_bogie": {"v", "mu", "N", "eta", "mw", "Iwz", "mt", "Itz", "Itx", "a0", "dw", "ds",
                   "lt"},
}
RAILWAY = ("aki_wheelset", "wang_bogie")


@pytest.fixture(scope="module")
def problems():
    return {name: load_problem(name) for name in contin.builtin_problems()}


def test_every_builtin_problem_has_a_bounds_decision():
    assert set(contin.builtin_problems()) == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_declared_bounds_contain_the_defaults(problems, name):
    prob = problems[name]
    assert set(prob.param_bounds) == EXPECTED[name]
    for k, (lo, hi, what) in prob.param_bounds.items():
        assert lo < hi and what and what != k, (name, k)
        assert lo < prob.params[k] < hi, (name, k, prob.params[k])
    for k, (lo, hi) in prob.bounds.items():
        assert lo < prob.x0[prob.state_names.index(k)] < hi, (name, k)


@pytest.mark.parametrize("name,param", sorted((n, k) for n, ks in EXPECTED.items() for k in ks))
def test_values_on_or_beyond_a_bound_are_refused(problems, name, param):
    prob = problems[name]
    lo, hi, what = prob.param_bounds[param]
    for bad in (lo, lo - 1.0) if math.isfinite(lo) else (hi, hi + 1.0):
        with pytest.raises(InputError, match=f"'{param}'") as err:
            prob.with_params(**{param: bad})
        assert what in str(err.value)


@pytest.mark.parametrize("name", RAILWAY)
@pytest.mark.parametrize("v", [0.0, -10.0])
def test_railway_models_refuse_non_positive_speed(problems, name, v):
    with pytest.raises(InputError) as err:
        problems[name].with_params(v=v)
    msg = str(err.value)
    assert "'v'" in msg and "> 0" in msg and f"got {v:g}" in msg
    # the continuation window is cut at the bound, the text naming v and its domain
    (lo, hi), (why_lo, why_hi) = problems[name].param_window("v", (-10.0, 10.0))
    assert 0.0 < lo < 1e-6 and hi == 10.0
    assert why_lo == f"v ({problems[name].param_bounds['v'][2]}: > 0)" and why_hi is None


def test_stiffnesses_and_dampings_stay_free(problems):
    aki = problems["aki_wheelset"]
    assert aki.with_params(kx=1e9).params["kx"] == 1e9          # hopf-curve ... --stop 1e9
    assert aki.with_params(kx=-1e6, ky=0.0, f11=0.0, gamma=-0.1).params["kx"] == -1e6
    assert aki.describe_bounds("kx") == "any value"
    assert aki.param_window("kx", (1e6, 1e9)) == ((1e6, 1e9), (None, None))
    bogie = problems["wang_bogie"]
    free = {k: 0.0 for k in ("k1x", "k1y", "c1x", "c2y", "k0", "G", "Iwy", "spin", "htw")}
    assert bogie.with_params(**free).params["G"] == 0.0
    assert bogie.with_params(k1x=1e9).params["k1x"] == 1e9


def _field(prob, x, **params):
    """The field with parameters set directly (bypassing the bounds check)."""
    p = dict(prob.params, **params)
    return np.asarray(prob.f(jnp.asarray(x, dtype=float), jnp.asarray(prob.param_vector(p))))


def test_wheelset_field_is_undefined_at_zero_speed(problems):
    """An independent reason for v > 0: the creep damping 2 f22 / v is infinite at v = 0."""
    aki = problems["aki_wheelset"]
    x = [1e-3, 1e-2, -5e-4, 2e-2]
    assert np.all(np.isfinite(_field(aki, x, v=1e-3)))
    at0 = _field(aki, x, v=0.0)
    assert not np.any(np.isfinite(at0[[1, 3]]))                  # both accelerations
    # even at the trivial equilibrium: 0 / 0
    assert not np.all(np.isfinite(_field(aki, np.zeros(4), v=0.0)))
    # the mass and the wheel radius are divided by as well
    assert not np.all(np.isfinite(_field(aki, x, m=0.0)))
    assert not np.all(np.isfinite(_field(aki, x, r0=0.0)))


def test_brusselator_1d_is_undefined_at_zero_feed_and_length(problems):
    prob = problems["brusselator_1d"]
    assert np.all(np.isfinite(_field(prob, prob.x0)))
    assert not np.all(np.isfinite(_field(prob, prob.x0, A=0.0)))   # boundary value B/A
    assert not np.all(np.isfinite(_field(prob, prob.x0, L=0.0)))   # dx = L/(N+1)


def test_negative_dead_band_is_not_a_dead_band(problems):
    """eta < 0: the spring force jumps at x = eta (by 2 k |eta|) and the walls |x| = eta vanish."""
    prob = problems["hopf_deadband"]
    k, eta = prob.params["k"], -0.5
    below, above = (_field(prob, [eta + s, 0.0], eta=eta)[1] for s in (-1e-9, 1e-9))
    assert abs(below - above) == pytest.approx(2 * k * abs(eta), rel=1e-6)
    below, above = (_field(prob, [0.5 + s, 0.0])[1] for s in (-1e-9, 1e-9))
    assert abs(below - above) < 1e-6                                # eta > 0: continuous
