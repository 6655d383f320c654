"""`Problem`: a JAX-differentiable vector field ``f(x, p)`` with named parameters and states.

A problem file defines ``problem = Problem(vector_field, x0=..., params=...)``
(``docs/problem-files.md``). :func:`load_problem` resolves a file path, ``module:attr`` or a
built-in name from ``problems/`` (installed as ``contin.problems``).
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
    units : optional ``{name: unit}`` for parameters and states, and ``"t"`` for time (e.g.
        ``{"v": "m/s", "kx": "N/m", "y": "m", "t": "s"}``): shown in tables, JSON, files and plot
        axes (:mod:`contin.units`; contin never converts, the numbers are in these units).
    motion_label : optional callable ``(motion, trajectory) -> dict``: the problem's own labels
        of a periodic motion found by simulation (``contin.classify.classify`` calls it with the
        :class:`~contin.classify.Motion` and the :class:`~contin.simulate.Trajectory`; e.g. the
        bogie's n-p-q per wheelset), kept in ``Motion.label`` and the scan maps.
    state_scale : optional typical size of the states (in their units, e.g. 0.01 for a lateral
        displacement in m): makes the first Lyapunov coefficient dimensionless, ``l1 s²``, for
        the design margin of :func:`contin.design` (default 1).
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
        units: Mapping[str, str] | None = None,
        motion_label: Callable | None = None,
        state_scale: float | None = None,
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
        self.state_scale = 1.0 if state_scale is None else _finite_float("state_scale",
                                                                          state_scale)
        if not self.state_scale > 0:
            raise InputError(f"Problem: state_scale must be > 0, got {state_scale}")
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
        from .units import check_units

        self.units = check_units(units, tuple(self.params) + self.state_names)
        self.description = description
        if motion_label is not None and not callable(motion_label):
            raise InputError("Problem: motion_label must be a callable "
                             "(motion, trajectory) -> dict")
        self.motion_label = motion_label
        self.source: str | None = None  # how it was loaded (file, module:attr, built-in name)
        # what a file records of it (never code): see `identity` and docs/reliability.md
        self.identity: dict = {"kind": "python", "name": self.name}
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

    def describe_bounds(self, name: str) -> str:
        """The domain of parameter ``name`` in words: ``"> 0"``, ``"in (0, 1)"``, or ``"any"``."""
        if name not in self.param_bounds:
            return "any value"
        lo, hi, _ = self.param_bounds[name]
        return (f"> {lo:g}" if math.isinf(hi) else f"< {hi:g}" if math.isinf(lo)
                else f"in ({lo:g}, {hi:g})")

    def check_value(self, name: str, value: float, what: str = "") -> float:
        """``value`` if it is admissible for parameter ``name`` (``param_bounds``), else an error
        naming the parameter and its domain (``what``: e.g. ``"the stop value"``)."""
        if name in self.param_bounds:
            lo, hi, meaning = self.param_bounds[name]
            if not (lo < value < hi):
                raise InputError(f"{what + ' of ' if what else ''}parameter {name!r} ({meaning}) "
                                 f"must be {self.describe_bounds(name)}, got {value:g}: "
                                 f"{self.name} is defined only there")
        return value

    def clip_window(self, name: str, window: tuple) -> tuple:
        """A continuation window for ``name`` intersected with its admissible interval."""
        return self.param_window(name, window)[0]

    def param_window(self, name: str, window: tuple) -> tuple[tuple, tuple]:
        """``(window, bounds)``: the window intersected with the domain of ``name``, and per edge
        the text of the bound that cut it (None where the window's own edge stays)."""
        if name not in self.param_bounds:
            return tuple(window), (None, None)
        lo, hi, what = self.param_bounds[name]
        eps = 1e-9 * max(1.0, abs(lo) if math.isfinite(lo) else 1.0)
        eps_hi = 1e-9 * max(1.0, abs(hi) if math.isfinite(hi) else 1.0)
        new = (max(window[0], lo + eps), min(window[1], hi - eps_hi))
        text = f"{name} ({what}: {self.describe_bounds(name)})"
        return new, (text if new[0] != window[0] else None, text if new[1] != window[1] else None)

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
        """A compiled function shared by this problem and its `with_params` copies. Those of
        the curves whose keys name every option they are built from are also kept across
        processes (:mod:`contin.export_cache`, when enabled)."""
        if key not in self._cache:
            from .export_cache import persistent

            built = build()
            name = key[0] if isinstance(key, tuple) else key
            self._cache[key] = persistent(built, self, key) if name in PERSISTENT_KEYS else built
        return self._cache[key]

    def __repr__(self):
        return f"Problem({self.name!r}, n={self.n}, params={self.params})"


#: ``Problem.cached`` keys whose compiled functions depend on nothing but the problem and the key
#: (checked by reading each build): these may be exported across processes
PERSISTENT_KEYS = frozenset({"equilibria", "hopf_curve", "fold_curve", "lpc_curve", "bt_refine",
                             "cycle_section", "shooting", "collocation",
                             "hopf_start_dJ"})


def _problems_package():
    """``contin.problems``: the top-level ``problems/`` folder, installed under that name (a
    source checkout registers it on ``import contin``: see ``contin/_problems_path.py``)."""
    return importlib.import_module("contin.problems")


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


def source_sha256(path: str) -> str | None:
    """The SHA-256 of a problem's defining file (not of what it imports), or None."""
    import hashlib

    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except (OSError, TypeError):
        return None


def load_builtin(name: str) -> Problem:
    """A built-in problem by name, from ``problems/`` only (a name, never a path)."""
    names = builtin_problems()
    if name not in names:
        raise InputError(
            f"unknown problem {name!r}: give a file path, module:attr, or one of the built-in "
            f"problems: {', '.join(names)}")
    module = importlib.import_module(f"contin.problems.{name}")
    prob = _from_module(module, "problem", name)
    prob.source = name
    prob.identity = {"kind": "builtin", "name": name,
                     "sha256": source_sha256(getattr(module, "__file__", None))}
    return prob


def load_problem(spec: "str | Problem") -> Problem:
    """Load a problem from a file path, ``module:attr``, or a built-in name (e.g. ``lorenz``).

    Only ever called with what a user typed or passed: never with anything read from a file
    (files record an identity, which :func:`problem_for_file` checks)."""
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
        if os.path.isdir(path):
            raise InputError(f"problem file {path!r} is a folder")
        modname = "contin_user_problem_" + str(abs(hash(os.path.abspath(path))))
        mspec = importlib.util.spec_from_file_location(modname, path)
        if mspec is None or mspec.loader is None:
            raise InputError(f"problem file {path!r} is not a Python file (give a .py file)")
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
        prob.identity = {"kind": "file", "name": prob.name, "path": os.path.abspath(path),
                         "attr": attr, "sha256": source_sha256(path)}
        return prob
    if ":" in spec:
        modname, attr = spec.split(":", 1)
        try:
            module = importlib.import_module(modname)
        except ImportError as e:
            raise InputError(f"cannot import module {modname!r}: {e}") from None
        prob = _from_module(module, attr, spec)
        prob.source = spec
        path = getattr(module, "__file__", None)
        prob.identity = {"kind": "module", "name": prob.name, "module": spec,
                         "path": os.path.abspath(path) if path else None,
                         "sha256": source_sha256(path)}
        return prob
    return load_builtin(spec)


def describe_identity(identity: dict) -> str:
    """A problem identity in words, for messages and ``contin info``."""
    kind, name = identity.get("kind"), identity.get("name", "?")
    if kind == "builtin":
        return f"the built-in problem {name!r}"
    if kind == "file":
        return f"the problem file {identity.get('path')} ({name!r})"
    if kind == "module":
        return f"the problem {identity.get('module')} ({name!r})"
    if kind == "legacy":
        return (f"the problem {name!r}, loaded from {identity.get('source')!r} (recorded by an "
                "older contin, without a SHA-256)")
    return f"the problem {name!r}, built in Python"


def problem_for_file(identity: dict, file: str, given=None,
                     trust_changed: bool = False) -> Problem:
    """The problem to restart a file's work with, by the trust model (docs/reliability.md):
    a built-in name resolves from ``problems/`` only; any other problem must be ``given`` by the
    user (``--problem PATH``, ``problem=``), and is refused when its source's SHA-256 differs
    from the recorded one (or none was recorded) unless ``trust_changed``.  Nothing named in the
    file is imported or executed."""
    kind = identity.get("kind")
    if given is None:
        if kind == "builtin":
            try:
                return load_builtin(str(identity.get("name")))
            except InputError as e:
                raise InputError(f"{file}: records {describe_identity(identity)}, which this "
                                 f"contin does not have ({e})") from None
        raise InputError(
            f"{file} was computed with {describe_identity(identity)}; contin never loads code "
            "named in a file: give the problem again with --problem PATH (Python: problem=...)")
    prob = load_problem(given)
    mine = prob.identity
    recorded = identity.get("sha256")
    if kind == "builtin":
        same = mine.get("kind") == "builtin" and mine.get("name") == identity.get("name")
        why = f"it was computed with {describe_identity(identity)}, not {describe_identity(mine)}"
    elif mine.get("kind") == "python":
        # a Problem object handed over in Python: nothing to hash; the names must agree
        same = mine.get("name") == identity.get("name")
        why = (f"it was computed with {describe_identity(identity)}, not with a problem named "
               f"{mine.get('name')!r}")
    elif not recorded:
        same = False
        why = (f"it records no SHA-256 of its problem's source ({describe_identity(identity)}), "
               "so the problem given cannot be checked against it")
    else:
        same = mine.get("sha256") == recorded
        why = (f"the source of {describe_identity(mine)} has SHA-256 "
               f"{str(mine.get('sha256'))[:12]}…, but the file was computed with "
               f"{describe_identity(identity)}, SHA-256 {recorded[:12]}…")
    if not same and not trust_changed:
        raise InputError(f"{file}: {why}; if that problem is the right one, add "
                         "--trust-changed-problem (Python: trust_changed_problem=True)")
    return prob
