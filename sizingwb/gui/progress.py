"""Progress and cancel for long field builds and meshing in the GUI.

:class:`Progress` is a context manager that, while open, installs the
document objects' hooks (``sizingwb.app.progress.set_hooks``): every
``progress(done, total, text)`` call updates a progress bar and a message
in the main window's status bar and lets Qt repaint (at most every
:data:`REPAINT_INTERVAL_S` seconds); ``cancel()`` answers True once the
user pressed the status bar's Cancel button or Esc.  The object builders
then raise ``sizingwb.api.BuildCancelled`` and keep their previous result.

FreeCAD 0.20 has ``FreeCAD.Base.ProgressIndicator``, but only between
steps (documents recompute objects as single steps), its abort asks a modal
question, and while ``doc.recompute()`` runs its progress bar filters all
input (Esc goes to it, clicks elsewhere beep).  So this module keeps its own
application event filter in front of FreeCAD's (re-installed before every
repaint) and handles Esc and the Cancel button's clicks there.

While a Progress is open :func:`busy` is True, so commands can refuse to
start another build from inside the repaint.
"""

import time

import FreeCAD

__all__ = ["Progress", "busy", "current", "REPAINT_INTERVAL_S"]

REPAINT_INTERVAL_S = 0.05
_current = []


def busy():
    """True while a :class:`Progress` is open."""
    return bool(_current)


def current():
    """The innermost open :class:`Progress`, or None."""
    return _current[-1] if _current else None


def _qt():
    try:
        from PySide import QtCore, QtGui
        return QtCore, QtGui
    except ImportError:
        return None, None


class Progress:
    """Shows progress of `title` in the status bar and collects cancel
    requests (Cancel button, Esc).  Use as ``with Progress("Meshing") as p:``.

    Attributes: ``cancelled`` (bool), ``calls`` (progress calls seen),
    ``last`` ((done, total, text) of the last call)."""

    def __init__(self, title):
        self.title = str(title)
        self.cancelled = False
        self.calls = 0
        self.last = None
        self._t_paint = 0.0
        self._widgets = []
        self._bar = None
        self.cancel_button = None
        self._filter = None
        self._old_hooks = None

    # ------------------------------------------------------------ hooks
    def progress(self, done, total, text=""):
        """Hook: `done` of `total` steps finished, `text` names the last one."""
        self.calls += 1
        self.last = (int(done), int(total), str(text))
        if self._bar is not None:
            self._bar.setMaximum(max(int(total), 1))
            self._bar.setValue(min(int(done), max(int(total), 1)))
            self._message("%s: %d of %d (%s)   Esc cancels" % (self.title, done, total, text))
        self._repaint()

    def cancel(self):
        """Hook: True once the user asked to cancel."""
        self._repaint()
        return self.cancelled

    def request_cancel(self):
        """Ask the running build to stop (the Cancel button and Esc do this)."""
        self.cancelled = True
        self._message("%s: cancelling..." % self.title)

    # ------------------------------------------------------------ Qt
    def _repaint(self, force=False):
        QtCore, QtGui = _qt()
        if QtGui is None or not FreeCAD.GuiUp:
            return
        now = time.perf_counter()
        if force or now - self._t_paint >= REPAINT_INTERVAL_S:
            self._t_paint = now
            if self._filter is not None:
                # FreeCAD's recompute installs its progress bar's filter after
                # ours; it grabs Esc (then asks a modal question) and beeps at
                # clicks.  Installing again moves ours to the front.
                QtGui.QApplication.instance().installEventFilter(self._filter)
            QtGui.QApplication.processEvents()

    def _message(self, text):
        bar = self._status_bar()
        if bar is not None:
            bar.showMessage(text)

    @staticmethod
    def _status_bar():
        if not FreeCAD.GuiUp:
            return None
        try:
            import FreeCADGui
            return FreeCADGui.getMainWindow().statusBar()
        except Exception:
            return None

    def _show(self):
        QtCore, QtGui = _qt()
        bar = self._status_bar()
        if QtGui is None or bar is None:
            return
        self._bar = QtGui.QProgressBar()
        self._bar.setObjectName("SizingProgressBar")
        self._bar.setMaximumWidth(220)
        self._bar.setRange(0, 1)
        self._bar.setValue(0)
        button = QtGui.QPushButton("Cancel")
        button.setObjectName("SizingProgressCancel")
        button.setToolTip("Stop %s (Esc); the object keeps its previous result"
                          % self.title.lower())
        button.clicked.connect(self.request_cancel)
        for w in (self._bar, button):
            bar.addPermanentWidget(w)
            w.show()
        self._widgets = [self._bar, button]
        self.cancel_button = button
        self._filter = _EscFilter(self)
        QtGui.QApplication.instance().installEventFilter(self._filter)
        self._message("%s..." % self.title)
        self._repaint(force=True)

    def _hide(self):
        QtCore, QtGui = _qt()
        if self._filter is not None and QtGui is not None:
            QtGui.QApplication.instance().removeEventFilter(self._filter)
        self._filter = None
        bar = self._status_bar()
        for w in self._widgets:
            if bar is not None:
                bar.removeWidget(w)
            w.deleteLater()
        self._widgets, self._bar, self.cancel_button = [], None, None
        if bar is not None:
            bar.clearMessage()

    # ------------------------------------------------------------ context
    def __enter__(self):
        from ..app import progress as hooks
        self._old_hooks = getattr(hooks, "get_hooks", lambda: None)()
        hooks.set_hooks(progress=self.progress, cancel=self.cancel)
        _current.append(self)
        try:
            self._show()
        except Exception as exc:  # no status bar: hooks still work
            FreeCAD.Console.PrintWarning("sizingwb: no progress bar (%s)\n" % exc)
        return self

    def __exit__(self, *exc):
        from ..app import progress as hooks
        if _current and _current[-1] is self:
            _current.pop()
        try:
            self._hide()
        finally:
            old = self._old_hooks
            if isinstance(old, dict):
                hooks.set_hooks(**old)
            elif isinstance(old, (tuple, list)) and len(old) == 2:
                hooks.set_hooks(progress=old[0], cancel=old[1])
            else:
                hooks.set_hooks(progress=None, cancel=None)
        return False


def _is_key(event, key):
    """True when the key event is ``key`` (a Qt.Key enum).

    ``QKeyEvent.key()`` is a plain int, ``Qt.Key_Escape`` an enum; under
    PySide6 (Qt6, FreeCAD 1.1) an enum no longer equals its int, so the code
    becomes an enum first.  PySide2 accepts the same call."""
    QtCore, _ = _qt()
    try:
        return QtCore.Qt.Key(event.key()) == key
    except (TypeError, ValueError):
        return False


def _make_filter_class():
    QtCore, QtGui = _qt()
    if QtCore is None:
        return None

    class EscFilter(QtCore.QObject):
        """Application event filter: Esc asks the Progress to cancel."""

        def __init__(self, progress):
            super().__init__()
            self._progress = progress

        def eventFilter(self, watched, event):
            kind = event.type()
            if kind == QtCore.QEvent.KeyPress and _is_key(event, QtCore.Qt.Key_Escape):
                self._progress.request_cancel()
                return True
            if (kind in (QtCore.QEvent.MouseButtonPress, QtCore.QEvent.MouseButtonRelease)
                    and watched is self._progress.cancel_button):
                # handled here: FreeCAD's recompute filter would swallow it
                if kind == QtCore.QEvent.MouseButtonRelease:
                    self._progress.request_cancel()
                return True
            return False

    return EscFilter


_EscFilterClass = None


def _EscFilter(progress):
    global _EscFilterClass
    if _EscFilterClass is None:
        _EscFilterClass = _make_filter_class()
    return _EscFilterClass(progress)
