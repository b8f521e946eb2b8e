"""``python -m planecal_core.cli``: the ``planecal`` command."""

import sys

from . import main

sys.exit(main())
