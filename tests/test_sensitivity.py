"""Sensitivities of special points (contin.sensitivity) against independent references: analytic
values (the Brusselator's B_H = 1 + A², ω = A; the Bautin normal form; exactly constructed NS, BPC,
GH and BT points) and central finite differences of re-located points (Richardson-extrapolated,
every point located by contin's own continuation, not by the defining systems under test)."""

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

import contin
from contin import Problem
from contin import defining_systems as ds
from contin.cli import app
from contin.errors import InputError

TWO_PI = 2 * math.pi


def richardson(located, p0: float, rel: float = 1e-3):
    """``d located/dp`` at ``p0``: central differences at ``h`` and ``h/2`` combined to O(h⁴)."""
    h = rel * abs(p0) if p0 else rel
    D = [(np.asarray(located(p0 + s), float) - np.asarray(located(p0 - s), float)) / (2 * s)
         for s in (h, h / 2)]
    return (4 * D[1] - D[0]) / 3


# -- equilibria -------------------------------------------------------------------------------------
def brusselator_hopf(A):
    prob = contin.load_problem("brusselator").with_params(A=A)
    eq = contin.equilibria(prob, "B", stop=1.0 + A * A + 1.0, x0=[A, 1.0 / A])
    return eq.special("H", 1)


def test_brusselator_hopf_analytic_and_l1_against_relocated_points():
    """B_H = 1 + A², ω = A: dB_H/dA = 2A, dω/dA = 1 exactly; dl1/dA against finite differences of
    the l1 that contin reports at re-located Hopf points."""
    A = 1.3
    d = contin.sensitivity(brusselator_hopf(A))
    assert d.type == "H" and d.critical == ("B",) and d.wrt == ("A",)
    assert d.values["B"] == pytest.approx(1 + A * A, rel=1e-12)
    assert d["B"]["A"] == pytest.approx(2 * A, rel=1e-10)
    assert d["omega"]["A"] == pytest.approx(1.0, rel=1e-10)
    fd = richardson(lambda a: brusselator_hopf(a).data["l1"], A)
    assert d["l1"]["A"] == pytest.approx(float(fd), rel=1e-6)
    assert d.elasticities["B"]["A"] == pytest.approx(A * 2 * A / (1 + A * A), rel=1e-10)


def test_c1_from_bordered_solves_is_independent_of_the_phase_of_q():
    """c1 by the differentiable bordered formula equals contin's eig-based c1 at the point, and
    does not change when the bordering vectors give q (and p) another phase."""
    h = brusselator_hopf(1.3)
    prob = h.resolved_problem()
    pvec = jnp.asarray(prob.param_vector(h.params))
    A = np.asarray(contin.load_problem("brusselator").f(jnp.asarray(h.x), pvec))
    import jax

    J = np.asarray(jax.jacfwd(prob.f)(jnp.asarray(h.x), pvec))
    omega = h.data["omega"]
    b = ds.hopf_borders(J, omega)
    g = lambda y: prob.f(y, pvec)  # noqa: E731
    c1 = complex(ds.first_lyapunov(g, jnp.asarray(h.x), omega, b))
    assert np.max(np.abs(A)) < 1e-12
    assert c1.real == pytest.approx(h.data["c1"][0], rel=1e-10)
    assert c1.imag == pytest.approx(h.data["c1"][1], rel=1e-10)
    for alpha in (0.7, 2.0, -2.9):
        turned = {k: v * np.exp(1j * alpha) for k, v in b.items()}
        c1t = complex(ds.first_lyapunov(g, jnp.asarray(h.x), omega, turned))
        assert abs(c1t - c1) <= 1e-12 * abs(c1)


@pytest.fixture(scope="module")
def wheelset():
    prob = contin.load_problem("aki_wheelset")
    return prob, contin.equilibria(prob, "v", stop=400.0).special("H", 1)


PHYSICAL = ("m", "I", "f11", "f22", "a", "r0", "gamma", "ky", "kx", "L")


def test_wheelset_hopf_sensitivities_against_relocated_points(wheelset):
    """dv_H/dp, dω/dp and dl1/dp for the wheelset's 10 physical parameters against Richardson
    finite differences of Hopf points re-located by continuation (to 1e-13 in arclength): v and ω
    to 1e-5 relative, l1 to 1e-4."""
    prob, h = wheelset
    d = contin.sensitivity(h)
    assert set(d.wrt) == set(prob.param_names) - {"v"}
    for name in PHYSICAL:
        def located(value, name=name):
            hh = contin.equilibria(prob.with_params(**{name: value}), "v",
                                   stop=400.0).special("H", 1)
            return hh.params["v"], hh.data["omega"], hh.data["l1"]

        fd = richardson(located, prob.params[name])
        scale = 1.0 / prob.params[name]   # |dq/dp| for an elasticity of 1, per unit of q
        assert d["v"][name] == pytest.approx(fd[0], rel=1e-5), name
        # ω does not depend on gamma and r0 here (they enter only the y equation's stiffness
        # through the yaw moment): an absolute floor of 1e-7 of ω per relative change
        assert d["omega"][name] == pytest.approx(fd[1], rel=1e-5,
                                                 abs=1e-7 * h.data["omega"] * scale), name
        assert d["l1"][name] == pytest.approx(fd[2], rel=1e-4, abs=1e-9 * scale), name
    # the cubic spring does not move the linear critical speed, only l1 (exactly linearly)
    assert d["v"]["alpha_yyy"] == 0.0
    assert d["l1"]["alpha_yyy"] == pytest.approx(h.data["l1"] / prob.params["alpha_yyy"],
                                                 rel=1e-10)


def test_fold_of_equilibria_analytic():
    """f = (mu + b x − x², −y): the fold at x = b/2, mu = −b²/4, so dmu/db = −b/2."""
    prob = Problem(lambda x, p: jnp.array([p["mu"] + p["b"] * x[0] - x[0] ** 2, -x[1]]),
                   x0=[2.0, 0.0], params={"mu": 1.0, "b": 1.5}, name="fold_test")
    eq = contin.equilibria(prob, "mu", stop=-2.0)
    d = contin.sensitivity(eq.special("LP", 1))
    assert d.values["mu"] == pytest.approx(-1.5 ** 2 / 4, rel=1e-10)
    assert d["mu"]["b"] == pytest.approx(-1.5 / 2, rel=1e-10)
    # and against folds re-located by continuation
    fd = richardson(lambda b: contin.equilibria(prob.with_params(b=b), "mu", stop=-2.0,
                                                x0=[b / 2 + 1.5, 0.0]).special("LP", 1)
                    .params["mu"], 1.5)
    assert d["mu"]["b"] == pytest.approx(float(fd), rel=1e-5)


# -- cycles -----------------------------------------------------------------------------------------
def test_bautin_fold_of_cycles_and_hopf_analytic():
    """Bautin normal form r' = beta1 r + beta2 r³ − r⁵: the LPC at beta1 = −beta2²/4 (period 2π),
    so dbeta1/dbeta2 = −beta2/2, dT/dbeta2 = 0; at the Hopf point l1 = 2 beta2 (|q| = 1)."""
    prob = contin.load_problem("bautin").with_params(beta2=1.2, beta1=-1.0)
    eq = contin.equilibria(prob, "beta1", stop=0.5)
    h = eq.special("H", 1)
    dh = contin.sensitivity(h)
    assert dh.values["l1"] == pytest.approx(2 * 1.2, rel=1e-10)
    assert dh["l1"]["beta2"] == pytest.approx(2.0, rel=1e-10)
    assert dh["beta1"]["beta2"] == pytest.approx(0.0, abs=1e-12)
    po = contin.cycles(h, stop=-1.0)
    d = contin.sensitivity(po.special("LPC", 1))
    assert d.values["beta1"] == pytest.approx(-1.2 ** 2 / 4, rel=1e-8)
    assert d["beta1"]["beta2"] == pytest.approx(-1.2 / 2, rel=1e-6)
    assert d["period"]["beta2"] == pytest.approx(0.0, abs=1e-6)


def wheelset_lpc(prob):
    eq = contin.equilibria(prob, "v", stop=400.0)
    return contin.cycles(eq.special("H", 1), stop=100.0).special("LPC", 1)


@pytest.mark.parametrize("name", ["gamma"] + [pytest.param(k, marks=pytest.mark.slow)
                                               for k in ("kx", "ky", "m", "L")])
def test_wheelset_fold_of_cycles_against_relocated_points(wheelset, name):
    """The wheelset's nonlinear critical speed (LPC) and its period against finite differences of
    folds re-located on cycle branches continued from re-located Hopf points: 1e-4 relative."""
    prob, _ = wheelset
    d = contin.sensitivity(wheelset_lpc(prob), wrt=[name])

    def located(value):
        lpc = wheelset_lpc(prob.with_params(**{name: value}))
        return lpc.params["v"], lpc.data["period"]

    fd = richardson(located, prob.params[name])
    assert d["v"][name] == pytest.approx(fd[0], rel=1e-4)
    assert d["period"][name] == pytest.approx(fd[1], rel=1e-4)


def rossler_pd(prob):
    eq = contin.equilibria(prob, "c", stop=0.3)
    return contin.cycles(eq.special("H", 1), stop=3.0).special("PD", 1)


def test_rossler_period_doubling_against_relocated_points():
    """Rössler's first PD (c = 2.8324) and its period against finite differences of re-located
    period doublings: 1e-4 relative."""
    prob = contin.load_problem("rossler")
    d = contin.sensitivity(rossler_pd(prob), wrt="a")
    fd = richardson(lambda a: (lambda pd: (pd.params["c"], pd.data["period"]))(
        rossler_pd(prob.with_params(a=a))), 0.2)
    assert d["c"]["a"] == pytest.approx(fd[0], rel=1e-4)
    assert d["period"]["a"] == pytest.approx(fd[1], rel=1e-4)


def transverse(x, p):
    """A cycle r1² = mu + 1 of angular speed w (period 2π/w) carrying a transverse focus with
    multipliers exp((mu − mu_ns ± i om2) 2π/w) and a pitchfork direction x5 with multiplier
    exp((mu − mu_bpc) 2π/w): NS at mu = mu_ns with theta = 2π om2/w, BPC at mu = mu_bpc (the
    symmetry x5 → −x5), exactly (tests/test_cycles.py's construction, with its constants as
    parameters)."""
    mu, w = p["mu"], p["w"]
    r1 = x[0] ** 2 + x[1] ** 2
    r2 = x[2] ** 2 + x[3] ** 2
    return jnp.array([
        (mu + 1) * x[0] - w * x[1] - x[0] * r1,
        w * x[0] + (mu + 1) * x[1] - x[1] * r1,
        (mu - p["mu_ns"]) * x[2] - p["om2"] * x[3] - x[2] * r2,
        p["om2"] * x[2] + (mu - p["mu_ns"]) * x[3] - x[3] * r2,
        (mu - p["mu_bpc"]) * x[4] - x[4] ** 3,
    ])


def test_neimark_sacker_and_branch_point_of_cycles_analytic():
    """NS at mu = mu_ns: dmu/dmu_ns = 1, dtheta/dom2 = 2π/w, dtheta/dw = −2π om2/w², dT/dw =
    −2π/w²; BPC at mu = mu_bpc: dmu/dmu_bpc = 1, and neither moves with the other's parameter."""
    w, om2 = 1.1, 0.3
    prob = Problem(transverse, x0=np.zeros(5),
                   params={"mu": -2.0, "w": w, "om2": om2, "mu_ns": 0.5, "mu_bpc": 0.2},
                   name="transverse_sensitivity", symmetry=np.diag([1.0, 1.0, 1.0, 1.0, -1.0]))
    eq = contin.equilibria(prob, "mu", stop=-0.5)
    po = contin.cycles(eq.special("H", 1), stop=1.0)
    ns = contin.sensitivity(po.special("NS", 1))
    assert ns.values["theta"] == pytest.approx(TWO_PI * om2 / w, rel=1e-6)
    assert ns["mu"]["mu_ns"] == pytest.approx(1.0, rel=1e-6)
    assert ns["mu"]["mu_bpc"] == pytest.approx(0.0, abs=1e-9)
    assert ns["theta"]["om2"] == pytest.approx(TWO_PI / w, rel=1e-6)
    assert ns["theta"]["w"] == pytest.approx(-TWO_PI * om2 / w**2, rel=1e-6)
    assert ns["period"]["w"] == pytest.approx(-TWO_PI / w**2, rel=1e-6)
    bpc = contin.sensitivity(po.special("BPC", 1))
    assert bpc["mu"]["mu_bpc"] == pytest.approx(1.0, rel=1e-6)
    assert bpc["mu"]["mu_ns"] == pytest.approx(0.0, abs=1e-9)
    assert bpc["period"]["w"] == pytest.approx(-TWO_PI / w**2, rel=1e-6)


def test_grazing_point_analytic():
    """The dead-band Hopf form: its circle of radius √mu grazes |x| = eta at mu = eta² with period
    2π/omega, so dmu/deta = 2 eta, dmu/dk = dmu/domega = 0 and dT/domega = −2π/omega²; the
    defining system is tangency at an unknown time, not the sampled extreme."""
    prob = contin.load_problem("hopf_deadband").with_params(eta=0.6, omega=1.3)
    eq = contin.equilibria(prob, "mu", stop=0.5)
    import warnings

    with warnings.catch_warnings():   # past the graze the walls' kink costs the multipliers
        warnings.simplefilter("ignore", RuntimeWarning)   # accuracy (1e-5); not used here
        po = contin.cycles(eq.special("H", 1), stop=0.38, settings={"ds_max": 0.02},
                           method=contin.Shooting(steps=1000))
    d = contin.sensitivity(po.special("GR", 1))
    assert d.values["mu"] == pytest.approx(0.36, rel=1e-8)
    assert d["mu"]["eta"] == pytest.approx(1.2, rel=1e-7)
    assert d["mu"]["k"] == pytest.approx(0.0, abs=1e-8)
    assert d["mu"]["omega"] == pytest.approx(0.0, abs=1e-8)
    # to the discretisation error of the branch's RK4 (1000 steps a period)
    assert d["period"]["omega"] == pytest.approx(-TWO_PI / 1.3**2, rel=1e-6)


# -- codimension two ---------------------------------------------------------------------------------
def test_bautin_and_bogdanov_takens_points_analytic():
    """Normal forms with their organising centre moved to (a, b): the GH of the Bautin form (on
    its Hopf curve) and the BT of ``x' = y, y' = (beta1 − a) + (beta2 − b) y + x² + x y`` (on its
    fold curve) sit at beta1 = a, beta2 = b,
    so d beta1/da = d beta2/db = 1 and d beta1/db = d beta2/da = 0."""
    def bautin(x, p):
        r2 = x[0] ** 2 + x[1] ** 2
        g = (p["beta1"] - p["a"]) + (p["beta2"] - p["b"]) * r2 - r2**2
        return jnp.array([g * x[0] - x[1], x[0] + g * x[1]])

    prob = Problem(bautin, x0=[0.0, 0.0], params={"beta1": -1.0, "beta2": 1.7, "a": 0.3,
                                                 "b": 0.4}, name="bautin_shifted")
    h = contin.equilibria(prob, "beta1", stop=1.0).special("H", 1)
    gh = contin.hopf_curve(h, "beta2", stop=-0.5).special("GH", 1)
    d = contin.sensitivity(gh)
    assert set(d.critical) == {"beta1", "beta2"} and set(d.wrt) == {"a", "b"}
    np.testing.assert_allclose([d["beta1"]["a"], d["beta2"]["b"]], 1.0, rtol=1e-9)
    np.testing.assert_allclose([d["beta1"]["b"], d["beta2"]["a"]], 0.0, atol=1e-9)

    def bt_form(x, p):
        return jnp.array([x[1], (p["beta1"] - p["a"]) + (p["beta2"] - p["b"]) * x[1]
                          + x[0] ** 2 + x[0] * x[1]])

    prob = Problem(bt_form, x0=[-2.0, 0.0], params={"beta1": 0.3 - 4.0, "beta2": 1.4, "a": 0.3,
                                                   "b": 0.4}, name="bt_shifted")
    lp = contin.equilibria(prob, "beta1", stop=0.3).special("LP", 1)   # at x = 0, beta1 = a
    bt = contin.fold_curve(lp, "beta2", stop=-1.0).special("BT", 1)    # trace beta2 − b = 0
    d = contin.sensitivity(bt)
    np.testing.assert_allclose([d["beta1"]["a"], d["beta2"]["b"]], 1.0, rtol=1e-9)
    np.testing.assert_allclose([d["beta1"]["b"], d["beta2"]["a"]], 0.0, atol=1e-9)


# -- errors, JSON and the command ---------------------------------------------------------------------
def test_bad_requests_are_clear_errors(wheelset):
    _, h = wheelset
    with pytest.raises(InputError, match="unknown parameter 'kz'"):
        contin.sensitivity(h, wrt=["kz"])
    with pytest.raises(InputError, match="critical parameter"):
        contin.sensitivity(h, wrt="v")
    with pytest.raises(InputError, match="special point"):
        contin.sensitivity("H1")


def test_transcritical_branch_point_has_no_sensitivity():
    prob = Problem(lambda x, p: jnp.array([p["mu"] * x[0] - x[0] ** 2]), x0=[0.0],
                   params={"mu": -1.0}, name="transcritical_test")
    bp = contin.equilibria(prob, "mu", stop=1.0).special("BP", 1)
    with pytest.raises(InputError, match="symmetry"):
        contin.sensitivity(bp)


def test_cli_sensitivity_table_json_and_figure(tmp_path):
    runner = CliRunner()
    eq = tmp_path / "eq.h5"
    r = runner.invoke(app, ["eq", "brusselator", "--param", "B", "--stop", "3", "--set", "A=1.3",
                            "-o", str(eq), "--quiet"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["sensitivity", f"{eq}:h1", "--json", "--figure",
                            str(tmp_path / "t.png")])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["label"] == "H1" and out["type"] == "H"
    assert out["sensitivities"]["B"]["A"] == pytest.approx(2.6, rel=1e-10)
    assert out["sensitivities"]["omega"]["A"] == pytest.approx(1.0, rel=1e-10)
    assert set(out["sensitivities"]) == {"B", "omega", "l1"}
    assert out["elasticities"]["B"]["A"] == pytest.approx(1.3 * 2.6 / 2.69, rel=1e-10)
    assert out["params"]["A"] == 1.3 and "units" in out
    assert (tmp_path / "t.png").stat().st_size > 10_000
    r = runner.invoke(app, ["sensitivity", f"{eq}:H1"])
    assert r.exit_code == 0 and "elasticity" in r.stdout and "1 % more A moves B by" in r.stdout
    r = runner.invoke(app, ["sensitivity", f"{eq}:H1", "--wrt", "kx"])
    assert r.exit_code == 2 and "unknown parameter 'kx'" in r.output
    r = runner.invoke(app, ["sensitivity", f"{eq}:H1", "--figure", str(tmp_path / "t.txt")])
    assert r.exit_code == 2


# -- critical speeds as differentiable functions -------------------------------------------------------
def test_critical_speed_is_differentiable_analytic_brusselator():
    """With B as the "speed": B_H = 1 + A² (supercritical, so linear = nonlinear), d/dA = 2A by
    jax.grad, jax.jacfwd and under jax.jit."""
    import jax

    from contin.critical_speed import critical_speed

    prob = contin.load_problem("brusselator")
    f = lambda A, kind="linear": critical_speed(prob, {"A": A}, kind, param="B", stop=4.0)  # noqa
    assert float(f(1.3)) == pytest.approx(1 + 1.3**2, rel=1e-12)
    assert float(f(1.3, "nonlinear")) == pytest.approx(1 + 1.3**2, rel=1e-12)
    assert float(jax.grad(f)(1.3)) == pytest.approx(2.6, rel=1e-10)
    assert float(jax.jacfwd(f)(1.2)) == pytest.approx(2.4, rel=1e-10)
    assert float(jax.jit(jax.grad(f))(1.1)) == pytest.approx(2.2, rel=1e-10)
    assert float(jax.jit(f)(1.1)) == pytest.approx(1 + 1.1**2, rel=1e-12)


def test_critical_speeds_of_the_wheelset_and_their_gradients():
    """Linear: the first Hopf point, its gradient against Richardson differences of the function
    itself (each value a new continuation). Nonlinear (subcritical Hopf): the fold of cycles, its
    gradient against a central difference. No Hopf point below stop: an error, or inf."""
    import jax

    from contin.critical_speed import critical_speed
    from contin.errors import NumericalError

    prob = contin.load_problem("aki_wheelset")
    lin = lambda p: critical_speed(prob, p)  # noqa: E731
    p0 = {"kx": 1e7, "ky": 5e6}
    assert float(lin(p0)) == pytest.approx(340.5454764, rel=1e-9)
    g = jax.grad(lin)(p0)
    for k in p0:
        fd = richardson(lambda x, k=k: float(lin({**p0, k: x})), p0[k])
        assert float(g[k]) == pytest.approx(float(fd), rel=1e-5), k
    J = jax.jacfwd(lin)(p0)
    assert all(float(J[k]) == pytest.approx(float(g[k]), rel=1e-12) for k in p0)
    nl = lambda kx: critical_speed(prob, {"kx": kx}, "nonlinear")  # noqa: E731
    v_lpc = float(nl(1e7))
    assert v_lpc == pytest.approx(219.6738973, rel=1e-8) and v_lpc < float(lin(p0))
    h = 1e4
    fd = (float(nl(1e7 + h)) - float(nl(1e7 - h))) / (2 * h)
    assert float(jax.grad(nl)(1e7)) == pytest.approx(fd, rel=1e-4)
    with pytest.raises(NumericalError, match="no Hopf point"):
        critical_speed(prob, {"kx": 2e7})
    assert math.isinf(float(critical_speed(prob, {"kx": 2e7}, missing="inf")))
    with pytest.raises(InputError, match="kind"):
        critical_speed(prob, {"kx": 1e7}, "quadratic")
    with pytest.raises(InputError, match="unknown"):
        critical_speed(prob, {"kz": 1e7})


def test_nonlinear_critical_speed_near_the_bautin_point_from_the_normal_form():
    """Bautin form r' = beta1 r + beta2 r³ − r⁵: the fold at beta1 = −beta2²/4 exactly, by the
    cycle branch for beta2 = 0.5 and by the normal form's asymptote for beta2 = 0.01 (the gap
    below 1e-4: the fold's cycles are too small for shooting), with the gradient −beta2/2 either
    way; on the wheelset just past its GH point the asymptote agrees with the cycle branch's LPC."""
    import jax

    from contin.critical_speed import BautinFold, bautin_asymptote, critical_speed, locator

    prob = contin.load_problem("bautin")
    f = lambda b: critical_speed(prob, {"beta2": b}, "nonlinear", param="beta1", stop=1.0)  # noqa
    for b2, route in ((0.5, contin.SpecialPoint), (0.01, BautinFold)):
        assert float(f(b2)) == pytest.approx(-b2**2 / 4, rel=1e-8)
        assert float(jax.grad(f)(b2)) == pytest.approx(-b2 / 2, rel=1e-8)
        loc = locator(prob, ["beta2"], "nonlinear", param="beta1", stop=1.0)
        assert isinstance(loc.point(np.array([b2]))[0], route)
    wheel = contin.load_problem("aki_wheelset").with_params(kx=6.05e6)
    h = contin.equilibria(wheel, "v", stop=400.0).special("H", 1)
    near = bautin_asymptote(h, "v")
    lpc = contin.cycles(h, stop=100.0).special("LPC", 1)
    assert near.params["v"] == pytest.approx(lpc.params["v"], rel=1e-6)
    # the gap itself to the asymptote's next order in Re c1 (1.2 % of it here, at l1 = 0.002)
    assert near.shift == pytest.approx(lpc.params["v"] - h.params["v"], rel=0.02)
