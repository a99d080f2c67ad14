"""The "Sizing" workbench class, registered by the top-level ``InitGui.py``.

Needs a running FreeCAD GUI: ``FreeCADGui.Workbench`` (the base class that
``Gui.addWorkbench`` demands) exists only after FreeCAD's GUI start script ran.

Commands are listed once, in :data:`COMMANDS`. A command module registers
them with ``FreeCADGui.addCommand``; the workbench imports
:data:`COMMAND_MODULES` (those that exist) in ``Initialize`` and then puts
every listed command that is registered into the toolbar and the menu.
"""

import importlib
import importlib.util

import FreeCAD
import FreeCADGui

from .icons import icon_path

#: Command names shown in the "Sizing" toolbar and menu, in this order
#: (registered by :mod:`sizingwb.gui.commands` and :mod:`sizingwb.gui.fem_commands`).
COMMANDS = ("Sizing_Field", "Sizing_BoundaryLayer", "Sizing_Mesh", "Sizing_Overlay",
            "Sizing_Quality", "Sizing_FemMesh", "Sizing_GmshMesh")

#: Modules that register the commands above when imported (absent ones are
#: skipped, so the workbench loads before they are written).
COMMAND_MODULES = ("sizingwb.gui.commands", "sizingwb.gui.fem_commands")

TOOLBAR_NAME = "Sizing"
MENU_NAME = "&Sizing"


def _import_command_modules():
    for module_name in COMMAND_MODULES:
        if importlib.util.find_spec(module_name) is not None:
            importlib.import_module(module_name)


def registered_commands(names=None):
    """The names in ``names`` (default :data:`COMMANDS`) that FreeCAD knows.

    Warns on the FreeCAD console about each listed name that no module
    registered, instead of letting the toolbar silently drop it.
    """
    names = COMMANDS if names is None else tuple(names)
    known = set(FreeCADGui.listCommands())
    present = [n for n in names if n in known]
    for missing in (n for n in names if n not in known):
        FreeCAD.Console.PrintWarning(f"sizingwb: command {missing} is not registered\n")
    return present


class SizingWorkbench(FreeCADGui.Workbench):
    """Element sizing control and surface meshing (Owen & Saigal 1997)."""

    MenuText = "Sizing"
    ToolTip = "Neighborhood-based element sizing control and surface meshing"
    Icon = icon_path()

    def Initialize(self):
        """Called by FreeCAD once, on first activation."""
        _import_command_modules()
        commands = registered_commands()
        # Created even while empty, so the workbench's place in the UI exists.
        self.appendToolbar(TOOLBAR_NAME, commands)
        self.appendMenu(MENU_NAME, commands)

    def Activated(self):
        pass

    def Deactivated(self):
        pass

    def GetClassName(self):
        return "Gui::PythonWorkbench"
