"""``python -m uniplan``: the ``uniplan`` command line."""

import sys

from uniplan.cli import main

sys.exit(main())
