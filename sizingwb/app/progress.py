"""Progress and cancel hooks for the document objects' ``execute``.

The GUI installs its own hooks (a progress bar, an Esc check) with
:func:`set_hooks`; headless, progress goes to ``FreeCAD.Console`` (at most
four lines per build) and nothing cancels.  Both hooks are plain
callables so this module needs neither Qt nor FreeCAD:

* ``progress(done, total, text)``: ``done`` of ``total`` steps (faces)
  finished; ``text`` says what ran, e.g. ``"Sizing field: Box.Face3"``;
* ``cancel() -> bool``: True stops the running build with
  :class:`sizingwb.api.BuildCancelled`.
"""

import contextlib

__all__ = ["set_hooks", "reset_hooks", "hooks", "hooks_set", "console_progress"]


def console_progress(done, total, text):
    """Default progress hook: a line on FreeCAD's console at every quarter
    of the steps (plain ``print`` without FreeCAD)."""
    step = max(1, -(-total // 4))
    if done != total and done % step:
        return
    line = "sizingwb: %s (%d/%d)\n" % (text, done, total)
    try:
        import FreeCAD
    except ImportError:
        print(line, end="")
    else:
        FreeCAD.Console.PrintMessage(line)


def _never():
    return False


_hooks = {"progress": console_progress, "cancel": _never}


def set_hooks(progress=None, cancel=None):
    """Install ``progress(done, total, text)`` and ``cancel() -> bool``.

    ``None`` restores that hook's default (console lines / never cancel).
    Returns the previous ``(progress, cancel)`` pair.
    """
    for name, fn in (("progress", progress), ("cancel", cancel)):
        if fn is not None and not callable(fn):
            raise TypeError("%s hook must be callable or None, got %r" % (name, fn))
    old = (_hooks["progress"], _hooks["cancel"])
    _hooks["progress"] = progress or console_progress
    _hooks["cancel"] = cancel or _never
    return old


def reset_hooks():
    """Back to the defaults (console progress, no cancel)."""
    set_hooks(None, None)


def hooks(phase):
    """``(progress, cancel)`` callables for sizingwb's ``build``/``mesh``:
    ``progress(done, total, name)`` forwards ``"<phase>: <name>"`` to the
    installed hook."""
    report = _hooks["progress"]

    def progress(done, total, name):
        report(done, total, "%s: %s" % (phase, name))

    return progress, _hooks["cancel"]


@contextlib.contextmanager
def hooks_set(progress=None, cancel=None):
    """``with hooks_set(progress=..., cancel=...):`` installs the hooks for
    the block and restores the previous ones afterwards."""
    old = set_hooks(progress, cancel)
    try:
        yield
    finally:
        set_hooks(*old)
