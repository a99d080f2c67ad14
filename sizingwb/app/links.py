"""Face and edge links of the document objects: from user selections to
``App::PropertyLinkSubList`` values and back to sizingwb's selection pairs.

A whole object is stored as ``(obj, "")``: FreeCAD drops ``(obj, [])`` from a
LinkSubList, and reads ``(obj, "")`` back as ``(obj, ("",))``.
"""

__all__ = ["normalize_links", "links_of"]


def normalize_links(doc, links, kind):
    """``links`` as PropertyLinkSubList values ``[(obj, ("Face1", ...)) or
    (obj, "")]`` ("" = the whole object).  Accepts (obj, "Face3"), (obj,
    [..]), a selection object (``.Object``, ``.SubElementNames``), a bare
    document object, or a list of these."""
    if links is None:
        raise ValueError("no %ss selected" % kind.lower())
    if is_link_pair(links):
        items = [links]
    elif isinstance(links, (list, tuple)):
        items = list(links)
    else:
        items = [links]
    if not items:
        raise ValueError("no %ss selected" % kind.lower())
    out = []
    for it in items:
        if hasattr(it, "Object") and hasattr(it, "SubElementNames"):
            obj, subs = it.Object, it.SubElementNames
        elif is_link_pair(it):
            obj, subs = it
        elif hasattr(it, "Document") and hasattr(it, "Name"):
            obj, subs = it, ()
        else:
            raise TypeError("cannot link %ss from %r: give (object, [\"%s1\", ...]) pairs"
                            % (kind.lower(), it, kind))
        if getattr(getattr(obj, "Shape", None), "ShapeType", None) is None:
            raise TypeError("%s (%s) has no Part shape to take %ss from"
                            % (obj.Label, obj.TypeId, kind.lower()))
        if obj.Document.Name != doc.Name:
            raise ValueError("%s is in document %s, not %s"
                             % (obj.Label, obj.Document.Name, doc.Name))
        if isinstance(subs, str):
            subs = (subs,) if subs else ()
        subs = tuple(s for s in subs if s)
        for s in subs:
            if not isinstance(s, str):
                raise TypeError("sub-element names must be strings, got %r" % (s,))
        out.append((obj, subs if subs else ""))
    return out


def is_link_pair(x):
    return (isinstance(x, (tuple, list)) and len(x) == 2 and hasattr(x[0], "Document")
            and isinstance(x[1], (str, list, tuple)))


def links_of(prop_value):
    """PropertyLinkSubList value -> selection pairs for sizingwb.api
    (an empty sub-element list means the whole object)."""
    return [(obj, [s for s in subs if s]) for obj, subs in prop_value]

