"""Selection resolving: shapes, document objects, (object, "FaceN") pairs."""

import pytest

FreeCAD = pytest.importorskip("FreeCAD", reason="FreeCAD is not importable")
Part = pytest.importorskip("Part", reason="FreeCAD's Part module is not importable")

from sizingwb.cad.selection import edges_from_selection, faces_from_selection  # noqa: E402


@pytest.fixture
def doc():
    d = FreeCAD.newDocument("SelectionTest")
    box = d.addObject("Part::Feature", "Box")
    box.Shape = Part.makeBox(10, 7, 5)
    other = d.addObject("Part::Feature", "Other")
    other.Shape = Part.makeBox(1, 1, 1, FreeCAD.Vector(40, 0, 0))
    d.recompute()
    yield d
    FreeCAD.closeDocument(d.Name)


class FakeGuiSelection:
    def __init__(self, obj, subs):
        self.Object = obj
        self.SubElementNames = subs


def test_faces_from_shapes_and_objects(doc):
    box = doc.getObject("Box")
    named = faces_from_selection(box.Shape)
    assert [n for n, _ in named] == ["Face%d" % i for i in range(1, 7)]
    assert all(f.isSame(g) for (_, f), g in zip(named, box.Shape.Faces))
    assert [n for n, _ in faces_from_selection(box.Shape.Faces[2])] == ["Face"]
    assert len(faces_from_selection(box)) == 6
    pair = faces_from_selection((box, "Face3"))
    assert pair[0][0] == "Box.Face3" and pair[0][1].isSame(box.Shape.Faces[2])
    many = faces_from_selection([(box, ["Face1", "Face6"]), FakeGuiSelection(box, ("Face2",))])
    assert [n for n, _ in many] == ["Box.Face1", "Box.Face6", "Box.Face2"]
    assert len(faces_from_selection(FakeGuiSelection(box, ()))) == 6  # whole object


def test_bad_face_selections(doc):
    box = doc.getObject("Box")
    with pytest.raises(ValueError, match="empty"):
        faces_from_selection([])
    with pytest.raises(ValueError, match="empty"):
        faces_from_selection(None)
    with pytest.raises(TypeError, match="not a face"):
        faces_from_selection((box, "Edge2"))
    with pytest.raises(TypeError, match="not a face"):
        faces_from_selection(box.Shape.Edges[0])
    with pytest.raises(TypeError, match="not a face"):
        faces_from_selection(box.Shape.Vertexes[0])
    with pytest.raises(TypeError):
        faces_from_selection(Part.Wire(box.Shape.Faces[0].OuterWire.Edges))
    with pytest.raises(ValueError, match="no Face9"):
        faces_from_selection((box, "Face9"))
    with pytest.raises(TypeError):
        faces_from_selection(42)
    with pytest.raises(TypeError):
        faces_from_selection(Part.makeLine((0, 0, 0), (1, 0, 0)))


def test_edges_on_faces(doc):
    box = doc.getObject("Box")
    faces = faces_from_selection((box, ["Face1"]))
    names = ["Edge%d" % (i + 1) for i, e in enumerate(box.Shape.Edges)
             if any(e.isSame(x) for x in faces[0][1].Edges)]
    assert len(names) == 4
    got = edges_from_selection((box, names), faces)
    assert [n for n, _ in got] == ["Box." + n for n in names]
    off = [("Edge%d" % (i + 1)) for i, e in enumerate(box.Shape.Edges)
           if not any(e.isSame(x) for x in faces[0][1].Edges)]
    with pytest.raises(ValueError, match="not on the selected faces"):
        edges_from_selection((box, off[0]), faces)
    with pytest.raises(ValueError, match="not on the selected faces"):
        edges_from_selection(doc.getObject("Other").Shape.Edges[0], faces)
    with pytest.raises(TypeError, match="not an edge"):
        edges_from_selection((box, "Face1"))
    with pytest.raises(ValueError, match="empty"):
        edges_from_selection([])
