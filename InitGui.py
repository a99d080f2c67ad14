# FreeCAD exec()s this file at GUI start-up (it is not imported): names bound
# here are locals of FreeCAD's loader and __file__ is undefined. So it only
# imports the workbench class from a real module and registers it.
import FreeCADGui

from sizingwb.gui.workbench import SizingWorkbench

FreeCADGui.addWorkbench(SizingWorkbench)
