"""``python -m closed_loop_cli``: the same as the ``closed-loop`` console script."""

import sys

from .main import main

sys.exit(main())
