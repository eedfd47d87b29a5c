"""``python -m polytope_planner``: the command line (:mod:`polytope_planner.app.cli`)."""

import sys

from .app.cli import main

sys.exit(main())
