"""Source rules that keep the GUI code working on PySide2 (Qt5: FreeCAD 0.20
to 1.0) and PySide6 (Qt6: FreeCAD 1.1's official builds).

Under PySide6 Qt enums and flags are Python enums: ``int(flag)`` raises,
an enum no longer equals the int a Qt call returns (``event.key()``), and
flags do not mix with plain ints.  FreeCAD's ``PySide`` module is the shim
that maps both bindings; nothing may import PySide2 or PySide6 directly.
These checks read the source (no Qt needed), so they fail before a user on
Qt6 would.
"""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
QT_ROOTS = {"QtCore", "QtGui", "QtWidgets", "Qt"}
BINDINGS = {"PySide2", "PySide6", "shiboken2", "shiboken6"}
INT_RETURNING = {"key", "exec", "exec_", "result"}  # plain ints under PySide6


def _sources():
    roots = [REPO / "sizingwb", REPO / "tests", REPO / "bench", REPO / "InitGui.py",
             REPO / "Init.py"]
    for root in roots:
        files = [root] if root.is_file() else sorted(root.rglob("*.py"))
        for path in files:
            if not any(part.startswith(".") for part in path.relative_to(REPO).parts):
                yield path


def _mentions_qt_enum(node):
    """True when the expression reads an attribute of a Qt module or class
    (``QtCore.Qt.Key_Escape``, ``QtGui.QDialogButtonBox.Ok``)."""
    for sub in ast.walk(node):
        if isinstance(sub, ast.Attribute):
            root = sub
            while isinstance(root, ast.Attribute):
                root = root.value
            if isinstance(root, ast.Name) and root.id in QT_ROOTS:
                return True
    return False


def _int_call_result(node):
    """A call such as ``event.key()`` whose PySide6 result is a plain int."""
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr in INT_RETURNING and not _mentions_qt_enum(node.func))


def _is_number(node):
    return isinstance(node, ast.Constant) and type(node.value) is int


def violations(source, name="<src>"):
    """[(line, message)] of the rules broken by the Python ``source``."""
    out = []
    for node in ast.walk(ast.parse(source, name)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in BINDINGS:
                    out.append((node.lineno, "imports %s: use FreeCAD's PySide shim" % alias.name))
        elif isinstance(node, ast.ImportFrom):
            if (node.module or "").split(".")[0] in BINDINGS:
                out.append((node.lineno, "imports from %s: use FreeCAD's PySide shim"
                            % node.module))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id == "int" and any(_mentions_qt_enum(a) for a in node.args)):
            out.append((node.lineno, "int() of a Qt enum or flag (fails under PySide6)"))
        elif isinstance(node, ast.BinOp) and isinstance(node.op, (ast.BitOr, ast.BitAnd,
                                                                  ast.BitXor)):
            sides = (node.left, node.right)
            if any(_mentions_qt_enum(s) for s in sides) and any(_is_number(s) for s in sides):
                out.append((node.lineno, "flag arithmetic with a plain int"))
        elif isinstance(node, ast.Compare):
            sides = [node.left] + list(node.comparators)
            if any(_mentions_qt_enum(s) for s in sides) and any(
                    _is_number(s) or _int_call_result(s) for s in sides):
                out.append((node.lineno, "an int compared with a Qt enum (never equal "
                            "under PySide6): make the int an enum first"))
    return out


def test_the_rules_catch_what_pyside6_breaks():
    """The checker itself: each pattern that fails under PySide6 is found,
    the PySide6-safe spelling is not."""
    bad = {
        "import PySide2.QtCore": 1,
        "from PySide6 import QtGui": 1,
        "x = int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)": 1,
        "ok = event.key() == QtCore.Qt.Key_Escape": 1,
        "m = QtCore.Qt.AlignLeft | 0x20": 1,
        "ok = ev.type() == 6 and QtCore.QEvent.KeyPress": 0,
    }
    for src, n in bad.items():
        assert len(violations(src)) == n, (src, violations(src))
    good = [
        "from PySide import QtCore, QtGui",
        "b = QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel",
        "ok = QtCore.Qt.Key(event.key()) == QtCore.Qt.Key_Escape",
        "ok = event.type() == QtCore.QEvent.KeyPress",
        "f = item.flags() & ~QtCore.Qt.ItemIsEditable",
        "n = int(s[4:]) - 1",
    ]
    for src in good:
        assert violations(src) == [], (src, violations(src))


@pytest.mark.parametrize("path", list(_sources()), ids=lambda p: str(p.relative_to(REPO)))
def test_source_follows_the_qt_rules(path):
    if path == Path(__file__).resolve():
        return  # this file spells the bad patterns out as strings only
    found = violations(path.read_text(encoding="utf-8"), str(path))
    assert not found, "\n".join("%s:%d: %s" % (path.relative_to(REPO), ln, msg)
                                for ln, msg in found)
