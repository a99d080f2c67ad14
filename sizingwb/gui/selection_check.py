"""Turn a GUI selection into the inputs of the sizing commands, or a message.

No Qt here: each function takes selection items (anything with ``.Object``
and ``.SubElementNames``, as ``Gui.Selection.getSelectionEx()`` gives) and
either returns what the command needs or raises :class:`SelectionError`
with a sentence for the user.  The ``is_*``/``has_*`` predicates are cheap
(no geometry), so commands can call them from ``IsActive``.
"""

__all__ = ["SelectionError", "FIELD_TYPE", "LAYER_TYPE", "MESH_TYPE", "sizing_type",
           "is_field", "is_layer", "is_sizing_mesh", "is_sizing_object", "field_links",
           "selected_field", "selected_mesh", "layer_target", "field_faces",
           "has_edges", "has_non_sizing_object"]

FIELD_TYPE = "Sizing::Field"
LAYER_TYPE = "Sizing::BoundaryLayer"
MESH_TYPE = "Sizing::Mesh"


class SelectionError(ValueError):
    """The selection does not fit the command; the message says why."""


def sizing_type(obj):
    """The ``Proxy.Type`` of a sizing document object, or None."""
    return getattr(getattr(obj, "Proxy", None), "Type", None)


def is_field(obj):
    return sizing_type(obj) == FIELD_TYPE


def is_layer(obj):
    return sizing_type(obj) == LAYER_TYPE


def is_sizing_mesh(obj):
    return sizing_type(obj) == MESH_TYPE


def is_sizing_object(obj):
    return sizing_type(obj) in (FIELD_TYPE, LAYER_TYPE, MESH_TYPE)


def _label(obj):
    return getattr(obj, "Label", None) or getattr(obj, "Name", "object")


def _kind(sub):
    for k in ("Face", "Edge", "Vertex"):
        if sub.startswith(k):
            return k
    return None


def has_non_sizing_object(selection):
    """True when some selected item is not a sizing object (cheap)."""
    return any(not is_sizing_object(s.Object) for s in selection)


def has_edges(selection):
    """True when an edge sub-element is selected (cheap)."""
    return any(_kind(sub) == "Edge" for s in selection for sub in s.SubElementNames)


def _faces_of(obj):
    shape = getattr(obj, "Shape", None)
    faces = getattr(shape, "Faces", None)
    return faces or []


def field_links(selection):
    """Links ``[(object, ["Face1", ...])]`` for a new sizing field (an empty
    list means all faces of the object).

    Raises SelectionError for an empty selection, a vertex or edge, a mesh or
    other object without faces, or a sizing object."""
    if not selection:
        raise SelectionError("Nothing is selected. Select faces of a Part object, "
                             "or whole Part objects (all their faces).")
    links = []
    for s in selection:
        obj, subs = s.Object, list(s.SubElementNames)
        if is_sizing_object(obj):
            raise SelectionError("%s is a sizing object; select the faces of a Part "
                                 "object (or the object itself)." % _label(obj))
        if not _faces_of(obj):
            what = "a mesh" if getattr(obj, "TypeId", "").startswith("Mesh::") else "an object"
            raise SelectionError("%s is %s without faces: a sizing field needs faces of "
                                 "a Part shape." % (_label(obj), what))
        bad = [sub for sub in subs if _kind(sub) != "Face"]
        if bad:
            kind = (_kind(bad[0]) or "element").lower()
            raise SelectionError("%s of %s is %s %s, not a face. Select faces (or the "
                                 "whole object)." % (bad[0], _label(obj),
                                                     "an" if kind[0] in "aeiou" else "a",
                                                     kind))
        links.append((obj, subs))
    return links


def selected_field(selection, what="this command"):
    """The one sizing field in the selection (`what` names the command in
    the message)."""
    fields = [s.Object for s in selection if is_field(s.Object)]
    if not fields:
        raise SelectionError("Select a sizing field for %s." % what)
    uniq = []
    for f in fields:
        if all(f is not g for g in uniq):
            uniq.append(f)
    if len(uniq) > 1:
        raise SelectionError("Select exactly one sizing field for %s (%d are selected)."
                             % (what, len(uniq)))
    return uniq[0]


def selected_mesh(selection):
    """The one sizing mesh in the selection."""
    meshes = [s.Object for s in selection if is_sizing_mesh(s.Object)]
    if len(meshes) != 1:
        raise SelectionError("Select one sizing mesh (made by the Mesh command) for the "
                             "quality report." if not meshes else
                             "Select exactly one sizing mesh (%d are selected)." % len(meshes))
    return meshes[0]


def field_faces(field_obj):
    """The Part faces a sizing field links to (its ``Faces`` property; an
    empty sub-list means all faces of the object)."""
    out = []
    for obj, subs in getattr(field_obj, "Faces", []) or []:
        subs = [subs] if isinstance(subs, str) else list(subs)
        subs = [s for s in subs if s]
        faces = _faces_of(obj)
        if not subs:
            out.extend(faces)
            continue
        for sub in subs:
            try:
                out.append(faces[int(sub[4:]) - 1])
            except (ValueError, IndexError):
                pass
    return out


def _edge_links(selection):
    links, other = [], []
    for s in selection:
        if is_sizing_object(s.Object):
            continue
        edges = [sub for sub in s.SubElementNames if _kind(sub) == "Edge"]
        other += ["%s of %s" % (sub, _label(s.Object)) for sub in s.SubElementNames
                  if _kind(sub) != "Edge"]
        if edges:
            links.append((s.Object, edges))
    return links, other


def _edges_on(links, faces):
    """[(label, ok)] for every linked edge: does it lie on one of `faces`?"""
    out = []
    for obj, subs in links:
        edges = obj.Shape.Edges
        for sub in subs:
            try:
                e = edges[int(sub[4:]) - 1]
            except (ValueError, IndexError):
                out.append(("%s of %s" % (sub, _label(obj)), False))
                continue
            ok = any(e.isSame(fe) for f in faces for fe in f.Edges)
            out.append(("%s of %s" % (sub, _label(obj)), ok))
    return out


def layer_target(selection, doc_objects=()):
    """(field object, edge links) for a new boundary layer.

    The field is the selected one, or else the only field among
    `doc_objects` whose faces hold every selected edge.  Raises
    SelectionError when no edge is selected, something else than edges is
    selected besides the field, or an edge is not on the field's faces."""
    links, other = _edge_links(selection)
    if not links:
        raise SelectionError("Select edges (on the faces of a sizing field) for the "
                             "boundary layer, with or without the field itself.")
    if other:
        raise SelectionError("%s is not an edge. A boundary layer needs edges on the "
                             "faces of a sizing field." % other[0])
    if any(is_field(s.Object) for s in selection):
        field = selected_field(selection, "the boundary layer")
        checks = _edges_on(links, field_faces(field))
        off = [name for name, ok in checks if not ok]
        if off:
            raise SelectionError("%s is not on the faces of %s. Select edges of the faces "
                                 "the field sizes." % (", ".join(off), _label(field)))
        return field, links
    fields = [o for o in doc_objects if is_field(o)]
    if not fields:
        raise SelectionError("There is no sizing field yet: make one from faces first "
                             "(Sizing field from selection).")
    holding = [f for f in fields if all(ok for _, ok in _edges_on(links, field_faces(f)))]
    if not holding:
        raise SelectionError("The selected edges are not on the faces of any sizing field.")
    if len(holding) > 1:
        raise SelectionError("The edges lie on the faces of several sizing fields (%s): "
                             "select the field as well." % ", ".join(_label(f) for f in holding))
    return holding[0], links
