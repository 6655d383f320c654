"""``python -m contin.problems.wheel_rail --write`` regenerates s1002_uic60.csv (``--wide``: the
bogie's s1002_uic60_wide.csv); the command is :func:`.build.main`."""

from .build import main

main()
