"""Workers that tell their screen how they ended, with typed messages posted from their own thread.

A thread worker never touches a widget: it runs its job and posts one
message (`post_message` is safe from any thread), which the screen handles
on Textual's thread::

    class Planned(Message): ...            # the result, typed
    class PlanFailed(Failed): ...          # the error, typed

    @work(thread=True, exclusive=True, group="plan", exit_on_error=False)
    def _make_plan(self, ...) -> None:
        deliver(self, lambda: make_it(...), self.Planned, self.PlanFailed)

    @on(Planned)
    def _planned(self, message: Planned) -> None: ...
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from textual.message import Message
from textual.message_pump import MessagePump
from textual.worker import get_current_worker

from .errors import error_text

T = TypeVar("T")


class Failed(Message):
    """A worker's job raised `error`.

    Attributes
    ----------
    error : Exception
    """

    def __init__(self, error: Exception) -> None:
        super().__init__()
        self.error = error

    @property
    def text(self) -> str:
        """The error as the message line shows it (`error_text`)."""
        return error_text(self.error)


def deliver(target: MessagePump, job: Callable[[], T], done: Callable[[T], Message],
            failed: Callable[[Exception], Failed], discard: Callable[[T], None] | None = None) -> None:
    """Run `job` in the calling worker's thread and post `done(result)` or `failed(error)` to `target`.

    A worker cancelled meanwhile (an exclusive worker of its group started
    after it) posts nothing: its result goes to `discard`, e.g. to close what
    it opened.

    Parameters
    ----------
    target : MessagePump
        The screen or widget the messages go to.
    job : callable () -> result
    done : callable (result) -> Message
    failed : callable (Exception) -> Failed
    discard : callable (result), optional
    """
    worker = get_current_worker()
    try:
        result = job()
    except Exception as exc:  # a bug as well as a user's mistake reaches the message line
        if not worker.is_cancelled:
            target.post_message(failed(exc))
        return
    if worker.is_cancelled:
        if discard is not None:
            discard(result)
        return
    target.post_message(done(result))
