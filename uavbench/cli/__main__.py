"""`python -m uavbench.cli`: the `uavbench` command without its entry point."""

import sys

from . import main

sys.exit(main())
