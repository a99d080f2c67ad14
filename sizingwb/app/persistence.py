"""The save / restore hooks FreeCAD calls on a Python proxy, for every
FreeCAD version (headless-safe: imports nothing)."""

__all__ = ["StateHooks"]


class StateHooks:
    """FreeCAD 0.20 saves and restores a Python proxy (of a document object
    or of a view provider) through ``__getstate__`` / ``__setstate__``,
    0.21+ through ``dumps`` / ``loads``.  A subclass defines ``dumps`` and
    ``loads``; this routes the older pair to them."""

    def __getstate__(self):
        return self.dumps()

    def __setstate__(self, state):
        return self.loads(state)
