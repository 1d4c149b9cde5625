"""``python -m slipfit``: the command-line interface."""
import sys

from slipfit.cli import main

if __name__ == "__main__":
    sys.exit(main())
