"""Traced functions kept across processes, so a warm command does not trace them again.

A warm ``contin eq`` spends more time tracing its compiled functions than running them (the
compile itself comes from JAX's persistent cache). Here each compiled function of a problem is
exported once (``jax.export``: StableHLO, serialised by flatbuffers, never pickle: a file read
back is data, not code) and a later process deserialises it instead of tracing the Python.

A stale entry must never give wrong numbers, so the key is a SHA-256 of everything the traced
program depends on, and whatever cannot be fingerprinted is not kept at all:

* contin's own source (every ``.py`` file of the package), the versions of Python, JAX, jaxlib
  and numpy, x64, the backend;
* the problem: only built-in problems loaded by name, whose vector field and surfaces are
  defined in the ``problems/`` folder, are kept (their key holds the hash of every file in that folder, so a
  changed model or contact table is a new key), the compiled code of each of their functions,
  the problem's identity (a model built on a user's data must record that data's hash there),
  its parameter and state names (parameter values are traced arguments, never baked in);
* the function: the curve's cache key (method options such as steps and segments), its entry
  name, and the shapes, dtypes and tree structure of its arguments.

Problems from a user's file or module are traced every time (what they import, and what data
they read, is not known); so is everything when the cache is not enabled (:func:`enable`; the
CLI enables it next to JAX's compilation cache).
"""

from __future__ import annotations

import hashlib
import json
import marshal
import os
import sys
import tempfile
from typing import Any

import jax
import numpy as np

_state: dict = {"dir": None, "source": None, "problems": None}


def enable(cache_dir: str) -> None:
    """Keep exported functions under ``cache_dir/exported`` (created on first write)."""
    _state["dir"] = os.path.join(cache_dir, "exported")


def default_cache_dir() -> str:
    """``$CONTIN_CACHE_DIR``, else ``~/.cache/contin/jax`` (the CLI's)."""
    return os.environ.get("CONTIN_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "contin", "jax")


def enable_cache(cache_dir: "str | None" = None) -> str:
    """Keep compiled work across processes, as the CLI does: JAX's persistent compilation cache
    and the exported traced programs, both in ``cache_dir`` (default: ``$CONTIN_CACHE_DIR``,
    else ``~/.cache/contin/jax``). A notebook's or script's first ``contin.equilibria`` call then
    loads instead of compiling. Returns the folder; raises ``OSError`` when it cannot be made.
    ``CONTIN_EXPORT_CACHE=0`` in the environment keeps the exported programs off (every process
    traces again; JAX's compilation cache stays on).
    """
    d = os.path.abspath(os.path.expanduser(cache_dir or default_cache_dir()))
    os.makedirs(d, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", d)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    if os.environ.get("CONTIN_EXPORT_CACHE", "1").strip().lower() not in ("0", "no", "off",
                                                                          "false"):
        enable(d)
    return d


def disable() -> None:
    _state["dir"] = None


def enabled() -> bool:
    return _state["dir"] is not None


def _tree_digest(root: str, suffixes: "tuple[str, ...] | None") -> str:
    h = hashlib.sha256()
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
        for name in sorted(filenames):
            if suffixes is not None and not name.endswith(suffixes):
                continue
            path = os.path.join(dirpath, name)
            h.update(os.path.relpath(path, root).encode())
            with open(path, "rb") as f:
                h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()


def _source_digest() -> str:
    """contin's source and the versions the traced programs depend on (once per process)."""
    if _state["source"] is None:
        import jaxlib

        here = os.path.dirname(os.path.abspath(__file__))
        _state["source"] = json.dumps([
            _tree_digest(here, (".py",)), sys.version, jax.__version__, jaxlib.__version__,
            np.__version__, bool(jax.config.jax_enable_x64), jax.default_backend()])
    return _state["source"]


def _problems_dir() -> "tuple[str, str]":
    """The built-in problems' folder and the digest of every file in it (once per process)."""
    if _state["problems"] is None:
        import importlib

        root = os.path.abspath(list(importlib.import_module("contin.problems").__path__)[0])
        _state["problems"] = (root, _tree_digest(root, None))
    return _state["problems"]


def _callables(obj, depth: int = 0):
    """The functions held by a problem (its vector field, surfaces, section, ...)."""
    if callable(obj) and hasattr(obj, "__code__"):
        yield obj
    elif isinstance(obj, dict) and depth < 3:
        for v in obj.values():
            yield from _callables(v, depth + 1)
    elif isinstance(obj, (list, tuple)) and depth < 3:
        for v in obj:
            yield from _callables(v, depth + 1)


def problem_key(problem) -> "str | None":
    """The part of the key that fingerprints ``problem``, or None when it cannot be kept: a
    built-in problem loaded by name, every function of it defined in ``problems/``."""
    if problem.identity.get("kind") != "builtin":
        return None  # a user's file or module, or a Problem built in this process
    root, digest = _problems_dir()
    codes = []
    for name, value in sorted(vars(problem).items()):
        if name.startswith("_"):
            continue
        for fn in _callables(value):
            path = os.path.abspath(getattr(fn.__code__, "co_filename", ""))
            if os.path.commonpath([root, path]) != root:
                return None  # defined outside problems/: unknown dependencies
            codes.append(name + ":" + hashlib.sha256(marshal.dumps(fn.__code__)).hexdigest())
    if not codes:
        return None
    return json.dumps([digest, codes, problem.identity, list(problem.params),
                       list(problem.state_names)], sort_keys=True, default=str)


def _signature(leaves, tree) -> tuple:
    """The arguments' tree, types, shapes, dtypes and weak types: what a traced program is
    specialised on (cheap: computed at every call; the disk key is its text, made once)."""
    return tree, tuple((type(leaf), getattr(leaf, "shape", None), getattr(leaf, "dtype", None),
                        getattr(getattr(leaf, "aval", None), "weak_type", False))
                       for leaf in leaves)


def _signature_text(sig: tuple) -> str:
    tree, leaves = sig
    return "|".join([str(tree)] + [f"{t.__name__}:{shape}:{dtype}:{weak}"
                                   for t, shape, dtype, weak in leaves])


class Persistent:
    """A compiled function whose traced program is exported to disk and read back by later
    processes (per argument signature). Attributes not defined here are the jitted function's."""

    def __init__(self, jitted, key: str):
        self._jitted = jitted
        self._key = key
        self._calls: dict = {}

    def __getattr__(self, name):
        return getattr(self._jitted, name)

    def __call__(self, *args):
        leaves, tree = jax.tree_util.tree_flatten(args)
        if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
            return self._jitted(*args)  # called inside another traced function
        sig = _signature(leaves, tree)
        call = self._calls.get(sig)
        if call is None:
            call = self._calls[sig] = self._load_or_export(_signature_text(sig), args)
        return call(*args)

    def _load_or_export(self, sig: str, args):
        directory = _state["dir"]
        if directory is None:
            return self._jitted
        digest = hashlib.sha256((self._key + "\n" + sig).encode()).hexdigest()
        path = os.path.join(directory, digest + ".jaxexport")
        try:
            with open(path, "rb") as f:
                exported = jax.export.deserialize(bytearray(f.read()))
            return jax.jit(exported.call)
        except FileNotFoundError:
            pass
        except Exception:  # noqa: BLE001  a damaged entry is traced again and replaced
            pass
        try:
            exported = jax.export.export(self._jitted)(*args)
            blob = exported.serialize()
        except Exception:  # noqa: BLE001  not exportable: trace as usual
            return self._jitted
        try:
            os.makedirs(directory, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
            with os.fdopen(fd, "wb") as f:
                f.write(blob)
            os.replace(tmp, path)
        except OSError:
            pass  # the cache is an optimisation, never a reason to fail
        return jax.jit(exported.call)


def persistent(value: Any, problem, cache_key, entry: str = "") -> Any:
    """``value`` (a compiled function, or a dict/tuple of them as ``Problem.cached`` builds) with
    every jitted function wrapped in :class:`Persistent`, when ``problem`` can be fingerprinted
    and the cache is enabled; otherwise ``value`` unchanged."""
    if _state["dir"] is None:
        return value
    pkey = problem_key(problem)
    if pkey is None:
        return value
    return _wrap(value, _source_digest() + "\n" + pkey + "\n" + repr(cache_key), entry)


def _wrap(value, key: str, entry: str):
    if isinstance(value, dict):
        return {k: _wrap(v, key, f"{entry}/{k}") for k, v in value.items()}
    if isinstance(value, tuple):
        return tuple(_wrap(v, key, f"{entry}/{i}") for i, v in enumerate(value))
    if _is_jitted(value):
        return Persistent(value, key + "\n" + entry)
    if _is_jitted(getattr(value, "jitted", None)):  # a host-side wrapper of one compiled call
        value.jitted = Persistent(value.jitted, key + "\n" + entry)
    return value


def _is_jitted(value) -> bool:
    return callable(value) and hasattr(value, "lower") and hasattr(value, "trace")
