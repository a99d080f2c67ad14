"""The README's macro example must keep running as written."""

import os
import re

import pytest

pytest.importorskip("Part")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_readme_macro_example_runs(tmp_path, monkeypatch):
    text = open(os.path.join(REPO, "README.md")).read()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has no python example"
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(blocks[0], "README.md", "exec"), scope)
    assert os.path.getsize(tmp_path / "part.stl") > 84
    assert scope["report"]["watertight"]
    assert scope["field"].failed == []


def test_readme_document_object_example_runs():
    import FreeCAD
    text = open(os.path.join(REPO, "README.md")).read()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)
              if "make_sizing_field" in b]
    assert blocks, "the README has no document-object example"
    before = set(FreeCAD.listDocuments())
    scope = {}
    try:
        exec(compile(blocks[0], "README.md", "exec"), scope)
        assert scope["mesh"].Watertight and scope["mesh"].Triangles > 100
        assert scope["field"].BackgroundVertices > 0
    finally:
        for name in set(FreeCAD.listDocuments()) - before:
            FreeCAD.closeDocument(name)
