"""`Problem`: a JAX-differentiable vector field ``f(x, p)`` with named parameters and states.

A problem file defines ``problem = Problem(vector_field, x0=..., params=...)`` (design.md,
contract 1). :func:`load_problem` resolves a file path, ``module:attr`` or a built-in name from
``problems/`` (installed as ``contin.problems``).
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import pkgutil
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ._x64 import require_x64
from .errors import InputError

VectorField = Callable[[jnp.ndarray, Mapping[str, jnp.ndarray]], jnp.ndarray]


def _finite_float(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"parameter {name!r}: {value!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"parameter {name!r} is {v}: parameters must be finite numbers")
    return v


class Problem:
    """A vector field ``f(x, p)`` with defaults for every parameter.

    Parameters
    ----------
    vector_field : callable ``(x, p) -> dx/dt``; ``x`` an ``(n,)`` array, ``p`` a dict mapping each
        parameter name to a scalar. Written with ``jax.numpy`` so that contin can differentiate it.
    x0 : an equilibrium (or a guess for one) at the default parameters.
    params : every parameter with its default value.
    state : names of the state components (default ``x0, x1, ...``).
    name : a short name, used in files and output.
    surfaces : optional ``{name: g(x, p)}``; the zero sets of ``g`` are where ``f`` is non-smooth.
        A key may be a tuple of names for one function returning that many values (surfaces that
        share their work, e.g. the creep saturation of every wheel).
    section : optional ``(h(x, p), direction)``: the default Poincaré section ``h = 0`` crossed
        with ``sign(dh/dt) = direction``.
    symmetry : optional ``(n, n)`` matrix ``S`` with ``f(Sx, p) = S f(x, p)``.
    bounds : optional ``{state: (lo, hi)}``: where the model is defined (a contact table's
        range); branches stop with ``bounds_note`` in the message when a solution leaves it.
    param_bounds : optional ``{param: (lo, hi, what)}``: open intervals of admissible values
        (e.g. a speed > 0); other values are refused, and branches stop at the bounds.
    """

    def __init__(
        self,
        vector_field: VectorField,
        x0,
        params: Mapping[str, float],
        state: tuple[str, ...] | None = None,
        name: str | None = None,
        surfaces: Mapping[str, Callable] | None = None,
        section: tuple[Callable, int] | None = None,
        symmetry=None,
        description: str = "",
        bounds: Mapping[str, tuple[float, float]] | None = None,
        bounds_note: str = "",
        param_bounds: Mapping[str, tuple[float, float, str]] | None = None,
    ):
        require_x64()
        if not callable(vector_field):
            raise InputError("Problem: vector_field must be a callable f(x, p)")
        self.vector_field = vector_field
        self.params = {str(k): _finite_float(k, v) for k, v in dict(params).items()}
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.size == 0:
            raise InputError("Problem: x0 must have at least one component")
        if not np.all(np.isfinite(x0)):
            raise InputError(f"Problem: x0 contains non-finite values {x0.tolist()}")
        self.x0 = x0
        self.n = int(x0.size)
        if state is None:
            state = tuple(f"x{i}" for i in range(self.n))
        state = tuple(str(s) for s in state)
        if len(state) != self.n:
            raise InputError(f"Problem: {len(state)} state names for {self.n} states")
        self.state_names = state
        self.name = name or getattr(vector_field, "__name__", "problem")
        self._surface_groups = []          # (names, function, vector-valued?)
        for k, v in dict(surfaces or {}).items():
            names = tuple(str(n) for n in k) if isinstance(k, tuple) else (str(k),)
            if not callable(v):
                raise InputError(f"Problem: surface {k!r} must be a callable g(x, p)")
            self._surface_groups.append((names, v, isinstance(k, tuple)))
        self.surfaces = {n: v for names, v, _ in self._surface_groups for n in names}
        if len(self.surfaces) != sum(len(g[0]) for g in self._surface_groups):
            raise InputError("Problem: surface names must be unique")
        self.section = section
        self.symmetry = None if symmetry is None else np.asarray(symmetry, dtype=float)
        # states outside these ranges leave the model's domain (e.g. a contact table's range)
        self.bounds = {}
        for k, (lo, hi) in dict(bounds or {}).items():
            if k not in state:
                raise InputError(f"Problem: bounds name unknown state {k!r}")
            self.bounds[k] = (float(lo), float(hi))
        self.bounds_note = bounds_note
        # open intervals of admissible parameter values, with what the parameter is
        self.param_bounds = {}
        for k, b in dict(param_bounds or {}).items():
            self.check_param(k)
            lo, hi = float(b[0]), float(b[1])
            self.param_bounds[k] = (lo, hi, str(b[2]) if len(b) > 2 else k)
        for k, v in self.params.items():
            self.check_value(k, v)
        self.description = description
        self.source: str | None = None  # how it was loaded (file, module:attr, built-in name)
        # Compiled functions are shared by every copy made with `with_params`.
        self._cache: dict = {}
        self._check_shape()

    # -- parameters -----------------------------------------------------------------------
    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(self.params)

    def check_param(self, name: str) -> str:
        """Return ``name`` if it is a parameter of the problem, else raise a clear error."""
        if name not in self.params:
            raise InputError(
                f"unknown parameter {name!r} for problem {self.name!r}; "
                f"its parameters are: {', '.join(self.params)}"
            )
        return name

    def check_value(self, name: str, value: float) -> float:
        """``value`` if it is admissible for parameter ``name`` (``param_bounds``), else an error."""
        if name in self.param_bounds:
            lo, hi, what = self.param_bounds[name]
            if not (lo < value < hi):
                rng = (f"> {lo:g}" if math.isinf(hi) else f"< {hi:g}" if math.isinf(lo)
                       else f"in ({lo:g}, {hi:g})")
                raise InputError(f"parameter {name!r} ({what}) must be {rng}, got {value:g}")
        return value

    def clip_window(self, name: str, window: tuple) -> tuple:
        """A continuation window for ``name`` intersected with its admissible interval."""
        if name not in self.param_bounds:
            return window
        lo, hi, _ = self.param_bounds[name]
        eps = 1e-9 * max(1.0, abs(lo) if math.isfinite(lo) else 1.0)
        return (max(window[0], lo + eps), min(window[1], hi - eps))

    def with_params(self, **overrides) -> "Problem":
        """A copy with some parameter defaults replaced (names checked, values finite)."""
        new = object.__new__(Problem)
        new.__dict__.update(self.__dict__)
        new.params = dict(self.params)
        for k, v in overrides.items():
            self.check_param(k)
            new.params[k] = self.check_value(k, _finite_float(k, v))
        return new

    def param_vector(self, params: Mapping[str, float] | None = None) -> np.ndarray:
        p = self.params if params is None else params
        return np.array([float(p[k]) for k in self.params], dtype=float)

    def param_dict(self, pvec) -> dict:
        return {k: pvec[i] for i, k in enumerate(self.params)}

    # -- evaluation -----------------------------------------------------------------------
    def f(self, x, pvec):
        """The vector field with the parameters as one vector (the order of ``params``)."""
        return jnp.asarray(self.vector_field(x, self.param_dict(pvec)), dtype=jnp.float64)

    @property
    def surface_names(self) -> tuple[str, ...]:
        return tuple(self.surfaces)

    @property
    def impact_surface_names(self) -> tuple[str, ...]:
        """The surfaces whose crossings are physical impacts (walls, flanges): those defined one
        by one.  A vector-valued group (the bogie's creep saturation switches) marks where the
        field changes form, not a contact, and is left out of impact maps and diagrams."""
        return tuple(n for names, _, vector in self._surface_groups if not vector
                     for n in names)

    def outside_bounds(self, lo, hi, margin: float = 0.0) -> str | None:
        """A message when the state range ``[lo, hi]`` (per state) leaves ``bounds`` (shrunk by
        ``margin`` of their width on each side), else None."""
        for name, (blo, bhi) in self.bounds.items():
            i = self.state_names.index(name)
            w = margin * (bhi - blo)
            if lo[i] < blo + w or hi[i] > bhi - w:
                worst = lo[i] if lo[i] < blo else hi[i]
                return (f"{name} reaches {worst:.6g}, outside [{blo:.6g}, {bhi:.6g}]"
                        + (f" ({self.bounds_note})" if self.bounds_note else ""))
        return None

    def g(self, x, pvec):
        """The switching-surface functions stacked, ``(k,)``, or ``None`` without surfaces."""
        if not self.surfaces:
            return None
        p = self.param_dict(pvec)
        return jnp.concatenate([jnp.asarray(h(x, p), dtype=jnp.float64).reshape(len(names))
                                for names, h, _ in self._surface_groups])

    @property
    def g_or_none(self):
        """``self.g`` when the problem has switching surfaces, else ``None`` (for the integrators)."""
        return self.g if self.surfaces else None

    def __call__(self, x, params: Mapping[str, float] | None = None):
        p = dict(self.params)
        p.update(params or {})
        return np.asarray(self.f(jnp.asarray(x, dtype=float), jnp.asarray(self.param_vector(p))))

    def _check_shape(self):
        try:
            out = jax.eval_shape(
                self.f, jax.ShapeDtypeStruct((self.n,), jnp.float64),
                jax.ShapeDtypeStruct((len(self.params),), jnp.float64),
            )
        except KeyError as e:
            raise InputError(
                f"Problem {self.name!r}: the vector field uses parameter {e.args[0]!r}, "
                f"which is not in params ({', '.join(self.params)})"
            ) from None
        except Exception as e:  # noqa: BLE001  (any failure to trace the field is the user's)
            raise InputError(
                f"Problem {self.name!r}: the vector field cannot be evaluated by JAX "
                f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}). Write it with jax.numpy (not numpy or math), and "
                "use jnp.where instead of Python `if` on states or parameters") from None
        if out.shape != (self.n,):
            raise InputError(
                f"Problem {self.name!r}: vector field returns shape {out.shape}, "
                f"expected ({self.n},) like x0"
            )
        for names, h, vector in self._surface_groups:
            name = names if vector else names[0]
            try:
                shp = jax.eval_shape(lambda x, pv: jnp.asarray(h(x, self.param_dict(pv))),
                                     jax.ShapeDtypeStruct((self.n,), jnp.float64),
                                     jax.ShapeDtypeStruct((len(self.params),), jnp.float64)).shape
            except Exception as e:  # noqa: BLE001
                raise InputError(f"Problem {self.name!r}: surface {name!r} cannot be evaluated "
                                 f"by JAX ({type(e).__name__}: {e})") from None
            want = ((len(names),),) if vector else ((), (1,))
            if shp not in want:
                raise InputError(f"Problem {self.name!r}: surface {name!r} must return "
                                 f"{'%d values' % len(names) if vector else 'a scalar'}, "
                                 f"not shape {shp}")

    def cached(self, key, build: Callable):
        """A compiled function shared by this problem and its `with_params` copies."""
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def __repr__(self):
        return f"Problem({self.name!r}, n={self.n}, params={self.params})"


def _problems_package():
    """``contin.problems``: the top-level ``problems/`` folder, installed under that name.

    Run from a source checkout (``contin/`` imported from the working tree) the installed
    mapping is not in effect, so the folder beside ``contin/`` is registered under that name.
    """
    import sys

    try:
        return importlib.import_module("contin.problems")
    except ImportError:
        folder = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                              "problems")
        init = os.path.join(folder, "__init__.py")
        if not os.path.exists(init):
            raise
        spec = importlib.util.spec_from_file_location(
            "contin.problems", init, submodule_search_locations=[folder])
        module = importlib.util.module_from_spec(spec)
        sys.modules["contin.problems"] = module
        spec.loader.exec_module(module)
        return module


def builtin_problems() -> list[str]:
    """Names of the problems shipped in ``problems/``."""
    _pkg = _problems_package()
    return sorted(
        m.name for m in pkgutil.iter_modules(_pkg.__path__)
        if not m.name.startswith("_") and m.name not in {"wheel_rail"}
    )


def _from_module(module, attr: str, spec: str) -> Problem:
    obj = getattr(module, attr, None)
    if obj is None:
        raise InputError(f"{spec}: the module defines no {attr!r}")
    if callable(obj) and not isinstance(obj, Problem):
        obj = obj()
    if not isinstance(obj, Problem):
        raise InputError(f"{spec}: {attr!r} is a {type(obj).__name__}, not a contin.Problem")
    return obj


def load_problem(spec: "str | Problem") -> Problem:
    """Load a problem from a file path, ``module:attr``, or a built-in name (e.g. ``lorenz``)."""
    if isinstance(spec, Problem):
        return spec
    spec = str(spec)
    head, _, tail = spec.rpartition(":") if ":" in spec else (spec, "", "")
    is_file = (spec.endswith(".py") or os.path.sep in spec or head.endswith(".py")
               or os.path.isfile(spec))
    if is_file:
        path, attr = (head, tail) if (head and not os.path.exists(spec)) else (spec, "problem")
        if not os.path.exists(path):
            raise InputError(f"problem file {path!r} does not exist")
        modname = "contin_user_problem_" + str(abs(hash(os.path.abspath(path))))
        mspec = importlib.util.spec_from_file_location(modname, path)
        module = importlib.util.module_from_spec(mspec)
        try:
            mspec.loader.exec_module(module)
        except InputError:
            raise
        except Exception as e:  # noqa: BLE001  (a broken problem file is bad input)
            raise InputError(f"problem file {path!r} failed to load: {type(e).__name__}: {e}") \
                from None
        prob = _from_module(module, attr, spec)
        prob.source = os.path.abspath(path) + ("" if attr == "problem" else ":" + attr)
        return prob
    if ":" in spec:
        modname, attr = spec.split(":", 1)
        try:
            module = importlib.import_module(modname)
        except ImportError as e:
            raise InputError(f"cannot import module {modname!r}: {e}") from None
        prob = _from_module(module, attr, spec)
        prob.source = spec
        return prob
    names = builtin_problems()
    if spec not in names:
        raise InputError(
            f"unknown problem {spec!r}: give a file path, module:attr, or one of the built-in "
            f"problems: {', '.join(names)}"
        )
    module = importlib.import_module(f"contin.problems.{spec}")
    prob = _from_module(module, "problem", spec)
    prob.source = spec
    return prob
