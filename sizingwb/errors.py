"""The errors the headless stack raises, in one module below api and mesher.

Both :mod:`sizingwb.api` and :mod:`sizingwb.mesher` raise them, so they live
here and neither has to import the other for them (the names stay
importable from ``sizingwb.api`` too).
"""

__all__ = ["SizingError", "BuildCancelled", "FaceBudgetExceeded"]


class SizingError(ValueError):
    """The sizing field cannot be built or meshed from the given input (an
    absurd size, with the count it would give; no face that can be
    meshed)."""


class BuildCancelled(RuntimeError):
    """The build or the meshing was cancelled through the ``cancel``
    callback."""


class FaceBudgetExceeded(RuntimeError):
    """A face ran out of its time budget (see ``SizingField(face_budget=)``)."""
