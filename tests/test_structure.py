"""The layout rules of issue 13, checked on the source: no module of contin imports the package
front back, no model name is tested inside contin/, importing contin has no side effect beyond
float64 (matplotlib and the models stay unloaded), and no module grows past ~500 lines without
saying why in its docstring."""

import ast
import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(__file__), "..")
PACKAGE = os.path.join(ROOT, "contin")


def modules():
    for d, _, files in os.walk(PACKAGE):
        if "__pycache__" in d:
            continue
        for f in files:
            if f.endswith(".py"):
                yield os.path.join(d, f)


def builtin_names():
    return {f[:-3] for f in os.listdir(os.path.join(ROOT, "problems"))
            if f.endswith(".py") and not f.startswith("_")}


def test_no_module_imports_the_package_front():
    """``from . import NAME`` must name a module (never a name the front re-exports), and no
    module imports ``contin`` by its absolute name: the package front is imported by nobody
    inside it (no import circles through __init__.py)."""
    bad = []
    for path in modules():
        if os.path.basename(path) in ("__init__.py", "__main__.py"):
            continue
        tree = ast.parse(open(path, encoding="utf-8").read())
        here = os.path.dirname(path)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level and node.module is None:
                base = here
                for _ in range(node.level - 1):
                    base = os.path.dirname(base)
                for alias in node.names:
                    sub = os.path.join(base, alias.name)
                    if not (os.path.isfile(sub + ".py") or os.path.isdir(sub)):
                        bad.append(f"{os.path.relpath(path, ROOT)}:{node.lineno} "
                                   f"from {'.' * node.level} import {alias.name}")
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and \
                    (node.module or "").split(".")[0] == "contin":
                bad.append(f"{os.path.relpath(path, ROOT)}:{node.lineno} from {node.module}")
            elif isinstance(node, ast.Import) and any(a.name.split(".")[0] == "contin"
                                                      for a in node.names):
                bad.append(f"{os.path.relpath(path, ROOT)}:{node.lineno} import contin")
    assert not bad, bad


def test_no_model_name_is_tested_inside_contin():
    """No comparison (``==``, ``in``, ...) in contin/ involves the name of a built-in problem:
    model-specific behaviour belongs to the problem (hooks it declares), not the library."""
    names = builtin_names()
    bad = []
    for path in modules():
        tree = ast.parse(open(path, encoding="utf-8").read())
        for node in ast.walk(tree):
            if isinstance(node, ast.Compare):
                for part in [node.left, *node.comparators]:
                    for c in ast.walk(part):
                        if isinstance(c, ast.Constant) and c.value in names:
                            bad.append(f"{os.path.relpath(path, ROOT)}:{node.lineno} {c.value!r}")
    assert not bad, bad


def test_importing_contin_loads_neither_matplotlib_nor_a_model():
    """Nor scipy, lineax or h5py: together about 0.7 s of every command's start-up, for work
    only some commands do."""
    code = ("import sys, contin, contin.cli; "
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('matplotlib', 'scipy', 'lineax', 'equinox', 'h5py', 'pydantic') "
            "or (m.startswith('contin.problems.') and m != 'contin.problems')]; "
            "print(bad); assert not bad, bad; "
            "import jax; assert jax.config.jax_enable_x64")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_no_module_over_500_lines_without_a_reason():
    """A module longer than 500 lines says why in its docstring (the word "long")."""
    bad = []
    for path in modules():
        text = open(path, encoding="utf-8").read()
        if text.count("\n") > 520:
            doc = ast.get_docstring(ast.parse(text)) or ""
            if "long" not in doc.lower():
                bad.append(f"{os.path.relpath(path, ROOT)}: {text.count(chr(10))} lines")
    assert not bad, bad
