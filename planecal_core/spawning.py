"""Starting processes from under a UI that captures stderr.

`real_stderr` is for anything that spawns a process (the motion loop's
process, a planner's process pool) while Textual, or any UI like it, has
replaced ``sys.stderr`` with an object that has no file descriptor.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def real_stderr() -> Iterator[None]:
    """A real file as sys.stderr while a process is spawned.

    multiprocessing hands ``sys.stderr.fileno()`` to its resource tracker; a UI
    that captures stderr (Textual does) answers -1 and the spawn fails with
    "bad value(s) in fds_to_keep" (Textualize/textual#3593).
    """
    saved = sys.stderr
    try:
        usable = saved is not None and saved.fileno() >= 0
    except (AttributeError, OSError, ValueError):
        usable = False
    if not usable:
        sys.stderr = sys.__stderr__ if sys.__stderr__ is not None else open(os.devnull, "w")
    try:
        yield
    finally:
        sys.stderr = saved
