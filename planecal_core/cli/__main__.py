"""``python -m planecal_core.cli``: the ``planecal`` command."""

import sys

from . import main

# Guarded: the motion loop's process is spawned, and spawn imports the parent's main module.
if __name__ == "__main__":
    sys.exit(main())
