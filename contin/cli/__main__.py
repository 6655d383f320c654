"""``python -m contin.cli``."""

from . import main

main()
