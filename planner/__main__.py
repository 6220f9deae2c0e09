"""``python -m planner``: the ``uniplan`` command line."""

import sys

from planner.cli import main

sys.exit(main())
