"""``python -m piezoancf``: the same command line as ``piezoancf``."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
