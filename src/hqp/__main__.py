"""``python -m hqp``: the ``hqp`` command (see :mod:`hqp.cli`)."""

import sys

from hqp.cli import main

sys.exit(main())
