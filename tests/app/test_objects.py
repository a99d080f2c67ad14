"""The document objects in-process (/usr/bin/python3 + FreeCAD): defaults and
units, recompute on shape and property changes, bad parameters, undo,
progress and cancel, persistence within one process.

Oracles: the macro API (``sizingwb.SizingField``) built directly on the same
shape, the box's own BRep (face count, area, which edges bound which face),
FreeCAD's Mesh kernel (facet count, area) and the undo stack.
"""

import json

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD")
import Mesh  # noqa: E402

from sizingwb import api  # noqa: E402
from sizingwb.app import objects as O  # noqa: E402
from sizingwb.app import progress  # noqa: E402


def box_of(doc):
    return doc.getObject("Box")


def edge_name_not_on(shape, face_index):
    """An edge of ``shape`` that does not bound face ``face_index`` (1-based),
    found from the BRep itself."""
    face = shape.Faces[face_index - 1]
    for i, e in enumerate(shape.Edges, 1):
        if not any(e.isSame(fe) for fe in face.Edges):
            return "Edge%d" % i
    raise AssertionError("every edge is on the face")


def edge_name_on(shape, face_index):
    face = shape.Faces[face_index - 1]
    for i, e in enumerate(shape.Edges, 1):
        if any(e.isSame(fe) for fe in face.Edges):
            return "Edge%d" % i
    raise AssertionError("no edge on the face")


def api_vertices(shape_or_links, **kw):
    return api.SizingField(shape_or_links, **kw).build().summary()["background_vertices"]


# ------------------------------------------------------------------ field

def test_field_defaults_units_groups_and_tooltips(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, [])])
    assert f.TypeId == "App::FeaturePython"
    assert f.Proxy.Type == O.TYPE_FIELD and O.is_field(f)
    assert f.GlobalSize.Value == 5.0 and f.GlobalSize.Unit == FreeCAD.Units.Length
    assert f.MinSize.Value == 0.0 and f.MinSize.Unit == FreeCAD.Units.Length
    assert f.MaxSpanningAngle.Value == 20.0 and f.MaxSpanningAngle.Unit == FreeCAD.Units.Angle
    assert f.UseCurvature is False
    assert f.Epsilon == pytest.approx(0.05)
    assert f.Interpolation == "Natural neighbor"
    assert f.getEnumerationsOfProperty("Interpolation") == ["Natural neighbor", "Linear"]
    assert list(f.QuadtreeGrid) == [0, 0]
    assert f.Layers == []
    for prop in ("Faces", "GlobalSize", "MinSize", "UseCurvature", "MaxSpanningAngle",
                 "Epsilon", "Interpolation", "QuadtreeGrid", "Layers", "FaceCount",
                 "BackgroundVertices", "FailedFaces", "BuildTime"):
        assert f.getDocumentationOfProperty(prop), prop
    assert f.getGroupOfProperty("GlobalSize") == "Sizing"
    assert f.getGroupOfProperty("MaxSpanningAngle") == "Curvature"
    for prop in ("FaceCount", "BackgroundVertices", "FailedFaces", "BuildTime"):
        assert f.getGroupOfProperty(prop) == "Result"
        assert "ReadOnly" in f.getEditorMode(prop), prop
    assert "ReadOnly" not in f.getEditorMode("GlobalSize")
    # whole object stored as an empty sub-element; every face of the box
    assert f.Faces == [(box, ("",))]
    assert f.FaceCount == len(box.Shape.Faces) == 6
    assert f.FailedFaces == []
    assert f.BackgroundVertices == api_vertices(box.Shape, global_size=5.0)
    assert f.Proxy.field is not None and len(f.Proxy.field) == 6


def test_field_on_selected_faces_and_options(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, ["Face1", "Face6"])], global_size=3.0, min_size=0.5,
                            interpolation="Linear", epsilon=0.1)
    assert f.FaceCount == 2
    assert f.Faces == [(box, ("Face1", "Face6"))]
    spec = f.Proxy.field
    assert spec.face_names == ["Box.Face1", "Box.Face6"]
    assert (spec.global_size, spec.min_size, spec.interpolation, spec.epsilon) == (
        3.0, 0.5, "linear", pytest.approx(0.1))
    assert f.BackgroundVertices == api_vertices(
        [box.Shape.Faces[0], box.Shape.Faces[5]], global_size=3.0, min_size=0.5,
        interpolation="linear", epsilon=0.1)


def test_recompute_on_shape_change(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, [])], global_size=4.0)
    before = f.BackgroundVertices
    assert not f.MustExecute
    box.Length = 40.0
    assert f.MustExecute, "the field must depend on the box"
    assert doc.mustExecute()
    doc.recompute()
    assert "Touched" not in f.State and not f.MustExecute
    assert f.BackgroundVertices == api_vertices(box.Shape, global_size=4.0)
    assert f.BackgroundVertices > before  # longer edges, more boundary nodes
    assert f.Proxy.field.input_faces[0].BoundBox.XLength == pytest.approx(0.0)
    assert max(fc.BoundBox.XLength for fc in f.Proxy.field.input_faces) == pytest.approx(40.0)


def test_curvature_switch(doc):
    cyl = doc.addObject("Part::Cylinder", "Cyl")
    cyl.Radius, cyl.Height = 5.0, 4.0
    doc.recompute()
    f = O.make_sizing_field(doc, [cyl], global_size=5.0)
    flat = f.BackgroundVertices
    f.UseCurvature = True
    f.MaxSpanningAngle = 15.0
    doc.recompute()
    assert f.Proxy.field.max_spanning_angle == 15.0
    assert f.BackgroundVertices == api_vertices(cyl.Shape, global_size=5.0,
                                                max_spanning_angle=15.0)
    assert f.BackgroundVertices > flat


def test_proximity_switch(doc):
    """UseProximity (default on, also for a file saved before it existed)
    reaches the API: a plate 0.5 thick gets more background vertices with
    it, the same as the API's own count either way."""
    plate = doc.addObject("Part::Box", "Plate")
    plate.Length, plate.Width, plate.Height = 40.0, 20.0, 0.5
    doc.recompute()
    f = O.make_sizing_field(doc, [plate], global_size=5.0)
    assert f.UseProximity is True and f.Proxy.field.proximity is True
    assert f.getGroupOfProperty("UseProximity") == "Sizing"
    near = f.BackgroundVertices
    assert near == api_vertices(plate.Shape, global_size=5.0)
    f.UseProximity = False
    doc.recompute()
    assert f.Proxy.field.proximity is False
    assert f.BackgroundVertices == api_vertices(plate.Shape, global_size=5.0, proximity=False)
    assert f.BackgroundVertices < near
    f.removeProperty("UseProximity")
    f.Proxy.onDocumentRestored(f)
    assert f.UseProximity is True


@pytest.mark.parametrize("edit, words", [
    ({"GlobalSize": 0.0}, "global_size"),
    ({"MinSize": 8.0}, "min_size"),
    ({"UseCurvature": True, "MaxSpanningAngle": 0.0}, "max_spanning_angle"),
    ({"QuadtreeGrid": [0, 12]}, "quadtree_grid"),
    ({"QuadtreeGrid": [1, 5]}, "2 <= N, M <= 10"),
])
def test_bad_property_keeps_previous_result(doc, edit, words):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, [])], global_size=4.0)
    m = O.make_sizing_mesh(f)
    field_before, facets, tris = f.Proxy.field, m.Mesh.CountFacets, m.Triangles
    vertices = f.BackgroundVertices
    for k, v in edit.items():
        setattr(f, k, v)
    doc.recompute()
    assert not f.isValid()
    assert words in f.getStatusString() and f.Label in f.getStatusString()
    assert isinstance(f.Proxy._last_error, ValueError)
    # the previous result stays: built field, outputs, mesh
    assert f.Proxy.field is field_before
    assert f.BackgroundVertices == vertices
    assert m.Mesh.CountFacets == facets and m.Triangles == tris
    # a good value recovers
    f.GlobalSize, f.MinSize, f.UseCurvature, f.QuadtreeGrid = 3.0, 0.0, False, [0, 0]
    doc.recompute()
    assert f.isValid() and m.isValid()
    assert f.Proxy.field is not field_before
    assert m.Triangles > tris


@pytest.mark.parametrize("kwargs, exc, words", [
    ({"global_size": 0.0}, ValueError, "global_size"),
    ({"global_size": 3.0, "min_size": 5.0}, ValueError, "min_size"),
    ({"use_curvature": True, "max_spanning_angle": 0.0}, ValueError, "max_spanning_angle"),
    ({"interpolation": "cubic"}, ValueError, "interpolation"),
])
def test_make_field_with_bad_parameters_adds_nothing(doc, kwargs, exc, words):
    names = [o.Name for o in doc.Objects]
    with pytest.raises(exc, match=words):
        O.make_sizing_field(doc, [(box_of(doc), [])], **kwargs)
    assert [o.Name for o in doc.Objects] == names


@pytest.mark.parametrize("links, exc", [
    ([], ValueError),
    ([(None, "Face1")], TypeError),
])
def test_make_field_bad_links(doc, links, exc):
    with pytest.raises(exc):
        O.make_sizing_field(doc, links)
    assert [o.Name for o in doc.Objects] == ["Box"]


class FakeSelection:
    """What ``Gui.Selection.getSelectionEx()`` gives: ``.Object`` and
    ``.SubElementNames``."""

    def __init__(self, obj, subs):
        self.Object, self.SubElementNames = obj, tuple(subs)


def test_make_field_from_selection_objects(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [FakeSelection(box, ["Face2", "Face3"])], global_size=4.0)
    assert f.Faces == [(box, ("Face2", "Face3"))] and f.FaceCount == 2
    g = O.make_sizing_field(doc, FakeSelection(box, []), global_size=4.0)
    assert g.FaceCount == 6
    with pytest.raises(TypeError, match="not a face"):
        O.make_sizing_field(doc, [FakeSelection(box, ["Edge1"])])


def test_field_with_no_faces_left(doc):
    f = O.make_sizing_field(doc, [(box_of(doc), [])], global_size=4.0)
    f.Faces = []
    doc.recompute()
    assert not f.isValid() and "no faces linked" in f.getStatusString()


def test_make_field_rejects_vertices_and_meshes(doc):
    box = box_of(doc)
    with pytest.raises(TypeError, match="not a face"):
        O.make_sizing_field(doc, [(box, ["Vertex1"])])
    mesh_obj = doc.addObject("Mesh::Feature", "Plain")
    mesh_obj.Mesh = Mesh.Mesh([[(0, 0, 0), (1, 0, 0), (0, 1, 0)]])
    with pytest.raises(TypeError, match="no Part shape"):
        O.make_sizing_field(doc, [mesh_obj])
    assert sorted(o.Name for o in doc.Objects) == ["Box", "Plain"]


# ------------------------------------------------------------------ layers

def test_boundary_layer_refines_near_its_edge(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, ["Face1"])], global_size=4.0)
    plain = f.BackgroundVertices
    edge = edge_name_on(box.Shape, 1)
    lay = O.make_boundary_layer(f, [(box, [edge])], first_size=0.4, layers=3, growth=1.5)
    assert lay.Proxy.Type == O.TYPE_LAYER and O.is_layer(lay)
    assert f.Layers == [lay] and lay.Edges == [(box, (edge,))]
    assert lay.Mode == "Layers and growth"
    assert lay.FirstSize.Unit == FreeCAD.Units.Length
    assert "ReadOnly" in lay.getEditorMode("Thickness")
    assert "ReadOnly" not in lay.getEditorMode("Layers")
    for prop in ("Edges", "FirstSize", "Mode", "Layers", "GrowthRate", "Thickness",
                 "Transition"):
        assert lay.getDocumentationOfProperty(prop), prop
    assert f.BackgroundVertices > plain
    oracle = api.SizingField([box.Shape.Faces[0]], global_size=4.0)
    oracle.add_boundary_layer([box.Shape.Edges[int(edge[4:]) - 1]], first_size=0.4,
                              layers=3, growth=1.5)
    assert f.BackgroundVertices == oracle.build().summary()["background_vertices"]
    # the smallest size of the field is the layer's alpha
    assert f.Proxy.field.face(0).background_sizes.min() == pytest.approx(0.4)

    # editing the layer recomputes the field through the link
    lay.FirstSize = 0.2
    assert f.MustExecute
    doc.recompute()
    assert f.Proxy.field.face(0).background_sizes.min() == pytest.approx(0.2)


def test_boundary_layer_thickness_and_transition(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, ["Face1"])], global_size=4.0)
    lay = O.make_boundary_layer(f, [(box, [edge_name_on(box.Shape, 1)])], first_size=0.4,
                                thickness=1.2, transition=2.0)
    assert lay.Mode == "Thickness and transition"
    assert "ReadOnly" in lay.getEditorMode("Layers")
    assert "ReadOnly" in lay.getEditorMode("GrowthRate")
    spec = f.Proxy.field.layers[0][2]
    assert (spec.thickness, spec.transition, spec.layers, spec.growth) == (1.2, 2.0, None, None)
    lay.Mode = "Layers and growth"
    assert "ReadOnly" not in lay.getEditorMode("Layers")
    doc.recompute()
    spec = f.Proxy.field.layers[0][2]
    assert (spec.layers, spec.growth) == (5, pytest.approx(1.3))


def test_boundary_layer_edge_not_on_field_faces(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, ["Face1"])], global_size=4.0)
    off = edge_name_not_on(box.Shape, 1)
    with pytest.raises(ValueError, match="not on the selected faces"):
        O.make_boundary_layer(f, [(box, [off])], first_size=0.4)
    assert f.Layers == [] and [o.Name for o in doc.Objects] == ["Box", "SizingField"]
    with pytest.raises(ValueError, match="smaller than global_size"):
        O.make_boundary_layer(f, [(box, [edge_name_on(box.Shape, 1)])], first_size=4.0)
    with pytest.raises(TypeError, match="not an edge"):
        O.make_boundary_layer(f, [(box, ["Face1"])], first_size=0.4)
    assert f.Layers == [] and [o.Name for o in doc.Objects] == ["Box", "SizingField"]

    # moving an existing layer's edge off the faces: a clear error, old field kept
    lay = O.make_boundary_layer(f, [(box, [edge_name_on(box.Shape, 1)])], first_size=0.4)
    built = f.Proxy.field
    lay.Edges = [(box, off)]
    doc.recompute()
    assert not lay.isValid()
    assert "not on the selected faces" in lay.getStatusString()
    assert f.Proxy.field is built


def test_failed_build_during_creation_is_rolled_back(doc):
    """An absurd first size passes the parameter checks but fails in the
    build: the new layer is removed and the field keeps its layers."""
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, ["Face1"])], global_size=4.0)
    vertices = f.BackgroundVertices
    with pytest.raises(api.SizingError, match="absurd"):
        O.make_boundary_layer(f, [(box, [edge_name_on(box.Shape, 1)])], first_size=1e-6)
    assert f.Layers == [] and [o.Name for o in doc.Objects] == ["Box", "SizingField"]
    assert f.isValid() and f.BackgroundVertices == vertices


# ------------------------------------------------------------------ mesh

def test_mesh_object(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, [])], global_size=4.0)
    m = O.make_sizing_mesh(f)
    assert m.TypeId == "Mesh::FeaturePython"
    assert m.Proxy.Type == O.TYPE_MESH and O.is_mesh(m)
    assert m.Field == f
    res = m.Proxy.result
    assert m.Triangles == m.Mesh.CountFacets == len(res.triangles)
    assert m.Nodes == m.Mesh.CountPoints == len(res.points)
    # planar faces: the mesh covers the box's surface exactly, and closes it
    # (the Mesh kernel stores float32 points)
    assert m.Mesh.Area == pytest.approx(box.Shape.Area, rel=1e-6)
    assert m.Watertight is True and m.Mesh.isSolid()
    assert m.Mesh.Volume == pytest.approx(box.Shape.Volume, rel=1e-6)
    # quality figures agree with angles measured here from the points
    p = res.points[res.triangles]
    ang = []
    for k in range(3):
        a, b, c = p[:, k], p[:, (k + 1) % 3], p[:, (k + 2) % 3]
        u, v = b - a, c - a
        cos = (u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        ang.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    assert m.MinAngle == pytest.approx(np.min(ang), abs=1e-6)
    assert m.FractionMinAngleOk == pytest.approx(np.mean(np.min(ang, axis=0) >= 20.0))
    assert 0 < m.MeanGamma <= 1 and 0 <= m.FractionSizeOk <= 1
    for prop in ("Triangles", "Nodes", "MinAngle", "MeanGamma", "FractionMinAngleOk",
                 "FractionSizeOk", "Watertight"):
        assert "ReadOnly" in m.getEditorMode(prop), prop
        assert m.getGroupOfProperty(prop) == "Quality"
    assert "Hidden" in m.getEditorMode("QualityReport")
    assert json.loads(m.QualityReport)["n_triangles"] == m.Triangles
    assert m.Proxy.report["n_triangles"] == m.Triangles


def test_global_size_touches_and_changes_the_mesh(doc):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, [])], global_size=4.0)
    m = O.make_sizing_mesh(f)
    coarse = m.Triangles
    f.GlobalSize = 2.0
    assert "Touched" in f.State
    assert m.MustExecute and doc.mustExecute()
    doc.recompute()
    assert not m.MustExecute
    # half the size: about four times the triangles on the same area
    assert 2.5 * coarse < m.Triangles < 6 * coarse
    assert m.Mesh.CountFacets == m.Triangles
    f.GlobalSize = 8.0
    doc.recompute()
    assert m.Triangles < coarse


def test_make_mesh_rejects_non_fields(doc):
    with pytest.raises(TypeError, match="not a SizingField"):
        O.make_sizing_mesh(box_of(doc))
    assert [o.Name for o in doc.Objects] == ["Box"]


# ------------------------------------------------------------------ undo

def test_undo_of_creation_removes_the_objects(doc):
    doc.UndoMode = 1
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, [])], global_size=4.0)
    lay = O.make_boundary_layer(f, [(box, ["Edge1"])], first_size=0.5)
    m = O.make_sizing_mesh(f)
    assert doc.UndoNames[:3] == ["Create sizing mesh", "Add boundary layer",
                                 "Create sizing field"]
    names = (f.Name, lay.Name, m.Name)
    doc.undo()
    assert doc.getObject(names[2]) is None
    doc.undo()
    assert doc.getObject(names[1]) is None and doc.getObject(names[0]).Layers == []
    doc.undo()
    assert [o.Name for o in doc.Objects] == ["Box"]
    doc.redo()
    f = doc.getObject(names[0])
    assert f is not None and f.Proxy.Type == O.TYPE_FIELD
    doc.recompute()
    assert f.isValid() and f.FaceCount == 6


def test_aborted_creation_leaves_no_undo_step(doc):
    doc.UndoMode = 1
    count = doc.UndoCount
    with pytest.raises(ValueError):
        O.make_sizing_field(doc, [(box_of(doc), [])], global_size=-1.0)
    assert doc.UndoCount == count


# ------------------------------------------------------------------ progress / cancel

def test_progress_hook_sees_every_face(doc):
    calls = []
    with progress.hooks_set(progress=lambda d, t, s: calls.append((d, t, s))):
        f = O.make_sizing_field(doc, [(box_of(doc), [])], global_size=4.0)
        O.make_sizing_mesh(f)
    sizing = [c for c in calls if c[2].startswith("Sizing field")]
    meshing = [c for c in calls if c[2].startswith("Mesh")]
    assert [c[0] for c in sizing] == [1, 2, 3, 4, 5, 6] and {c[1] for c in sizing} == {6}
    assert [c[0] for c in meshing] == [1, 2, 3, 4, 5, 6]
    assert sizing[-1][2].endswith("Box.Face6")
    # the hooks are restored after the block
    assert progress.set_hooks() == (progress.console_progress, progress._never)


def test_cancel_keeps_previous_result(doc):
    f = O.make_sizing_field(doc, [(box_of(doc), [])], global_size=4.0)
    m = O.make_sizing_mesh(f)
    built, tris = f.Proxy.field, m.Triangles
    f.GlobalSize = 2.0
    with progress.hooks_set(cancel=lambda: True):
        doc.recompute()
        # cancelling is not an error: no exception (FreeCAD would print a
        # traceback), the previous results stay, and both are marked stale
        assert f.isValid() and f.Proxy.stale and m.Proxy.stale
        assert f.Proxy.field is built and m.Triangles == tris
        names = [o.Name for o in doc.Objects]
        with pytest.raises(api.BuildCancelled):
            O.make_sizing_mesh(f)
        assert [o.Name for o in doc.Objects] == names
    doc.recompute()
    assert f.isValid() and not f.Proxy.stale and not m.Proxy.stale
    assert m.Triangles > tris


def test_set_hooks_rejects_non_callables():
    with pytest.raises(TypeError):
        progress.set_hooks(progress=3)


# ------------------------------------------------------------------ persistence

def test_proxy_state_is_small_and_restores_type():
    for cls, typ in ((O.SizingFieldProxy, O.TYPE_FIELD), (O.BoundaryLayerProxy, O.TYPE_LAYER),
                     (O.SizingMeshProxy, O.TYPE_MESH)):
        p = cls.__new__(cls)           # as FreeCAD restores it: no __init__
        p.field = "transient"
        state = p.dumps()
        assert p.__getstate__() == state == {"Type": typ}
        json.dumps(state)
        q = cls.__new__(cls)
        q.__setstate__(state)
        assert q.Type == typ
        assert getattr(q, "field", None) is None
        r = cls.__new__(cls)
        r.loads(None)
        assert r.Type == typ


def test_save_and_reopen_in_process(doc, tmp_path):
    box = box_of(doc)
    f = O.make_sizing_field(doc, [(box, [])], global_size=4.0)
    O.make_boundary_layer(f, [(box, ["Edge1"])], first_size=0.5)
    m = O.make_sizing_mesh(f)
    saved = dict(tris=m.Triangles, facets=m.Mesh.CountFacets, bg=f.BackgroundVertices,
                 area=m.Mesh.Area)
    names = f.Name, m.Name
    path = str(tmp_path / "roundtrip.FCStd")
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)
    d2 = FreeCAD.openDocument(path)
    try:
        f2, m2 = (d2.getObject(n) for n in names)
        assert f2.Proxy.Type == O.TYPE_FIELD and f2.Proxy.field is None
        assert m2.Mesh.CountFacets == saved["facets"] == m2.Triangles
        assert m2.Mesh.Area == pytest.approx(saved["area"])
        assert m2.Proxy.report["n_triangles"] == saved["tris"] and m2.Proxy.result is None
        assert [lay.Proxy.Type for lay in f2.Layers] == [O.TYPE_LAYER]
        assert f2.Proxy.get_field(f2).summary()["background_vertices"] == saved["bg"]
        assert not d2.mustExecute()
    finally:
        FreeCAD.closeDocument(d2.Name)
