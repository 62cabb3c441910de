"""``python -m natural_control.cli``: the command line."""

import sys

from . import main

sys.exit(main())
