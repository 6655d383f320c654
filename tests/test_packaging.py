"""pyproject.toml installs every package of contin (a non-editable install must have them all:
`pip install .` once shipped without contin.cli)."""

import os
import tomllib

ROOT = os.path.join(os.path.dirname(__file__), "..")


def test_every_package_is_installed():
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        listed = set(tomllib.load(f)["tool"]["setuptools"]["packages"])
    found = set()
    for top in ("contin",):
        for d, _, files in os.walk(os.path.join(ROOT, top)):
            if "__init__.py" in files and "__pycache__" not in d:
                found.add(os.path.relpath(d, ROOT).replace(os.sep, "."))
    assert found <= listed, f"not installed: {sorted(found - listed)}"
