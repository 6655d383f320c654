"""Make ``contin.problems`` importable whatever is imported first.

An installed contin has the top-level ``problems/`` folder inside the package as
``contin.problems``.  Python started in a source checkout imports ``contin`` from the working
tree, where ``problems/`` sits beside ``contin/``: register that folder as the package
``contin.problems`` (with its ``__path__``, so ``import contin.problems.wheel_rail`` works too).
Runs on ``import contin``, before anything else can ask for it.
"""

import importlib.util
import os
import sys


def register() -> None:
    if "contin.problems" in sys.modules:
        return
    here = os.path.dirname(os.path.abspath(__file__))
    if os.path.isfile(os.path.join(here, "problems", "__init__.py")):
        return  # installed layout: the ordinary import finds it
    folder = os.path.join(os.path.dirname(here), "problems")
    init = os.path.join(folder, "__init__.py")
    if not os.path.isfile(init):
        return
    spec = importlib.util.spec_from_file_location("contin.problems", init,
                                                  submodule_search_locations=[folder])
    module = importlib.util.module_from_spec(spec)
    sys.modules["contin.problems"] = module
    spec.loader.exec_module(module)
