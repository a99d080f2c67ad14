"""Paths of the workbench's SVG icons (``resources/icons`` of the checkout).

A module of its own, below every other GUI module, so that the view
providers, the task panels, the commands and the workbench all take their
icons from here and none has to import another for them.  Needs no Qt.
"""

import os

__all__ = ["ICON_DIR", "icon", "icon_path"]

#: The checkout's ``resources/icons`` folder.
ICON_DIR = os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
    "resources", "icons")


def icon_path(name="sizingwb.svg"):
    """Absolute path of the file ``name`` in ``resources/icons``."""
    return os.path.join(ICON_DIR, name)


def icon(name):
    """Path of ``resources/icons/<name>.svg`` (a command's or object's icon)."""
    return icon_path(name + ".svg")
