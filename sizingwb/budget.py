"""A time budget for one face, shared by the field build (:mod:`sizingwb.api`)
and the mesher (:mod:`sizingwb.mesher`), below both."""

import time

from .errors import FaceBudgetExceeded

__all__ = ["Budget"]


class Budget:
    """Deadline for one face: ``check()`` raises FaceBudgetExceeded once
    ``seconds`` (wall clock) have passed since it was made (None: never)."""

    def __init__(self, seconds, what):
        self.seconds = seconds
        self.what = what
        self.deadline = None if seconds is None else time.perf_counter() + seconds

    def check(self):
        if self.deadline is None:
            return
        if time.perf_counter() > self.deadline:
            raise FaceBudgetExceeded("%s ran out of its time budget (%g s)"
                                     % (self.what, self.seconds))
