"""The "Sizing" workbench loads in the real FreeCAD GUI (under Xvfb).

FreeCAD is started as ``xvfb-run -a freecad script.py`` with a private user
folder whose Mod folder links this checkout. FreeCAD reports a failing
InitGui.py only as a console message, so the output is checked as well.
"""

import os
import sys
import xml.etree.ElementTree as ET

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402  (helpers beside this file)

pytestmark = _gui.GUI_MARKS

BODY = """
import os
import FreeCAD, FreeCADGui as Gui

workbenches = Gui.listWorkbenches()
result["listed"] = sorted(workbenches)
result["guiup"] = bool(FreeCAD.GuiUp)

Gui.activateWorkbench("SizingWorkbench")
wb = Gui.activeWorkbench()
result["active"] = wb.name()
result["menu_text"] = wb.MenuText
result["icon"] = wb.Icon
result["toolbars"] = wb.listToolbars()
result["toolbar_items"] = wb.getToolbarItems().get("Sizing")

import sizingwb, sizingwb.gui.workbench as sw
result["file"] = os.path.realpath(sizingwb.__file__)
result["commands"] = list(sw.COMMANDS)
result["menu_name"] = sw.MENU_NAME
result["menus"] = wb.listMenus()
"""


def test_workbench_loads_in_gui(run_freecad, fc_user_home, repo_root):
    run = run_freecad(BODY, home=fc_user_home, gui=True, timeout=120)
    run.assert_clean()
    r = run.result

    assert r["guiup"] is True
    assert "SizingWorkbench" in r["listed"]
    assert r["active"] == "SizingWorkbench"
    assert r["menu_text"] == "Sizing"
    assert r["file"] == str(repo_root / "sizingwb" / "__init__.py")

    # FreeCAD replaces the class's icon by package.xml's; either way it must
    # be a file of this checkout.
    icon = os.path.realpath(r["icon"])
    assert icon.startswith(str(repo_root) + "/") and icon.endswith(".svg")
    assert ET.parse(icon).getroot().tag.endswith("svg")

    assert "Sizing" in r["toolbars"]
    assert r["toolbar_items"] == r["commands"]  # every listed command, in order
    if r["commands"]:  # FreeCAD creates no menu for an empty command list
        assert r["menu_name"] in r["menus"]
