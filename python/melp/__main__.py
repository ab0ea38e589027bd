"""``python -m melp <command> ...``: the ``melp`` command (see :mod:`melp.cli`)."""

import sys

from melp.cli import main

sys.exit(main())
