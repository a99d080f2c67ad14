"""FreeCAD GUI layer of sizingwb: workbench, commands, task panels, overlays.

Imported only when ``FreeCAD.GuiUp``. This file imports nothing, so the
package can be found without a running GUI; its submodules need FreeCADGui.
"""
