"""``python -m supercav_ctrl``: the ``supercav-ctrl`` command."""

import sys

from supercav_ctrl.cli.main import main

sys.exit(main())
