"""``python -m comparisons.cli``: the ``pps3`` command line."""

import sys

from comparisons.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
