"""Resolve user selections to named faces and edges.

Accepted selection items:

* a `Part.Face` (named "Face") or any `Part.Shape` with faces (its faces,
  named "Face1", "Face2", ... as FreeCAD names them);
* a document object with a `Shape` (all its faces, named "<Name>.FaceN");
* a pair `(document_object, "Face3")` or `(document_object, ["Face3", ...])`;
* a GUI selection object (anything with `.Object` and `.SubElementNames`);
* a list of any of these.

Errors: an empty selection raises ValueError; an item that is not a face
(an edge, a vertex, "Edge4", an object without a shape) raises TypeError;
a sub-element name that does not exist raises ValueError.
"""


def _shape_type(obj):
    return getattr(obj, "ShapeType", None)


def _obj_name(obj):
    return getattr(obj, "Name", None) or getattr(obj, "Label", None) or "Object"


def _sub_shape(obj, sub, kind):
    shape = getattr(obj, "Shape", None)
    if shape is None or _shape_type(shape) is None:
        raise TypeError("%s has no Part shape" % _obj_name(obj))
    if not isinstance(sub, str):
        raise TypeError("sub-element name must be a string, got %r" % (sub,))
    if not sub.startswith(kind):
        raise TypeError("%s.%s is not %s" % (_obj_name(obj), sub,
                                             "a face" if kind == "Face" else "an edge"))
    try:
        index = int(sub[len(kind):])
    except ValueError:
        raise ValueError("bad sub-element name %r" % sub)
    items = shape.Faces if kind == "Face" else shape.Edges
    if not 1 <= index <= len(items):
        raise ValueError("%s has no %s" % (_obj_name(obj), sub))
    return items[index - 1]


def _items(selection):
    if selection is None:
        raise ValueError("empty selection")
    if isinstance(selection, (list, tuple)) and not _is_pair(selection):
        items = list(selection)
    else:
        items = [selection]
    if not items:
        raise ValueError("empty selection")
    return items


def _is_pair(x):
    return (isinstance(x, tuple) and len(x) == 2 and hasattr(x[0], "Shape")
            and isinstance(x[1], (str, list, tuple)))


def _resolve(selection, kind):
    out = []
    for it in _items(selection):
        if _is_pair(it) or (hasattr(it, "Object") and hasattr(it, "SubElementNames")):
            obj, subs = it if _is_pair(it) else (it.Object, it.SubElementNames)
            if isinstance(subs, str):
                subs = [subs]
            if not subs:  # whole object
                out.extend(_from_shape(getattr(obj, "Shape", None), kind,
                                       _obj_name(obj) + "."))
            for sub in subs:
                out.append(("%s.%s" % (_obj_name(obj), sub), _sub_shape(obj, sub, kind)))
        elif _shape_type(it) is not None:
            out.extend(_from_shape(it, kind, ""))
        elif hasattr(it, "Shape"):
            out.extend(_from_shape(it.Shape, kind, _obj_name(it) + "."))
        else:
            raise TypeError("cannot select %ss from a %s" % (kind.lower(), type(it).__name__))
    if not out:
        raise ValueError("empty selection")
    # loose shapes have no document name: number repeated names by position
    # so that a report ("Face#2 skipped: ...") points at one input
    counts = {}
    for name, _ in out:
        counts[name] = counts.get(name, 0) + 1
    return [("%s#%d" % (name, k + 1) if counts[name] > 1 else name, shape)
            for k, (name, shape) in enumerate(out)]


def _from_shape(shape, kind, prefix):
    st = _shape_type(shape)
    if st is None:
        raise TypeError("not a Part shape: %r" % (shape,))
    if st == kind:
        # a shape read from a file is a generic Part.Shape even when it is
        # one face: .Faces[0] gives the Part.Face (same TShape)
        one = (shape.Faces if kind == "Face" else shape.Edges)[0]
        return [(prefix + kind if prefix else kind, one)]
    if kind == "Face" and st in ("Edge", "Vertex", "Wire"):
        raise TypeError("a %s is not a face" % st)
    if kind == "Edge" and st == "Vertex":
        raise TypeError("a Vertex is not an edge")
    items = shape.Faces if kind == "Face" else shape.Edges
    if not items:
        raise TypeError("the %s has no %ss" % (st, kind.lower()))
    return [("%s%s%d" % (prefix, kind, i + 1), s) for i, s in enumerate(items)]


def faces_from_selection(selection):
    """[(name, Part.Face)] for `selection` (see the module docstring)."""
    return _resolve(selection, "Face")


def edges_from_selection(selection, faces=None):
    """[(name, Part.Edge)] for `selection`.  With `faces` (a list of Part.Face
    or of (name, face)), every edge must lie on one of them, else ValueError
    naming the edge."""
    edges = _resolve(selection, "Edge")
    if faces is not None:
        face_list = [f[1] if isinstance(f, tuple) else f for f in faces]
        if not face_list:
            raise ValueError("no faces given to check the edges against")
        for name, e in edges:
            if not any(e.isSame(fe) for f in face_list for fe in f.Edges):
                raise ValueError("edge %s is not on the selected faces" % name)
    return edges
