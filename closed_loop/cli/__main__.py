"""``python -m closed_loop.cli``: the same as the ``closed-loop`` console script."""

import sys

from closed_loop.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
