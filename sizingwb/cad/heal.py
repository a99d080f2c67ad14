"""Optional repair of imported shapes with FreeCAD's own tools (issue 10).

`heal_shape(shape)` returns ``(healed, report)``.  It never modifies the
shape it is given and leaves a shape alone when it is already valid (the
face list, hence the face names, stays as the user sees it).  On an invalid
shape it tries, on a copy and in this order:

1. ``Shape.fix(tolerance, tolerance, tolerance)`` (ShapeFix_Shape: wires,
   edges, pcurves, SameParameter, tolerances), with the tolerance set to
   the shape's own largest vertex/edge tolerance, so nothing moves by more
   than the model already allows;
2. ``sewShape()`` when the faces do not form closed shells (IGES face sets);
3. ``removeSplitter()`` on solids only when the result stays valid and keeps
   its area and volume within 1e-6 (it merges coplanar faces: the geometry
   is the same, the face list is not, so it is used only when it makes an
   invalid solid valid).

A step is kept only when the result is a shape with at least one face,
its area stays within 1e-6 (relative) of the original's, and it does not
turn a valid shape invalid.  ``report`` is a dict: ``valid_before``,
``valid_after``, ``steps`` (names of the steps kept), ``faces``, ``edges``,
``vertices`` as (before, after) pairs, ``max_tolerance`` (before, after), and
``changed`` (True when the returned shape is not the input).

Every name here is present in FreeCAD 0.20 and 1.0 (OCCT 7.6 to 7.8).
"""

__all__ = ["heal_shape"]


def _counts(s):
    return {"faces": len(s.Faces), "edges": len(s.Edges), "vertices": len(s.Vertexes)}


def _max_tolerance(s):
    tol = 0.0
    for v in s.Vertexes:
        tol = max(tol, float(v.Tolerance))
    for e in s.Edges:
        tol = max(tol, float(e.Tolerance))
    return tol


def _valid(s):
    try:
        return bool(s.isValid())
    except Exception:
        return False


def _same_area(a, b, rel=1e-6):
    try:
        aa, ab = float(a.Area), float(b.Area)
    except Exception:
        return False
    return abs(aa - ab) <= rel * max(abs(aa), 1e-300)


def heal_shape(shape):
    """(healed shape, report dict) for a Part.Shape; see the module docstring."""
    before = _counts(shape)
    tol0 = _max_tolerance(shape)
    report = {"valid_before": _valid(shape), "steps": [], "changed": False}
    current = shape
    if not report["valid_before"] and shape.Faces:
        tol = max(tol0, 1e-7 * max(shape.BoundBox.DiagonalLength, 1e-300))
        # 1. ShapeFix_Shape
        try:
            fixed = current.copy()
            fixed.fix(tol, tol, tol)
            if fixed.Faces and _same_area(shape, fixed):
                current = fixed
                report["steps"].append("fix")
        except Exception as exc:
            report.setdefault("errors", []).append("fix: %s" % exc)
        # 2. sewing, when the faces are not closed shells
        if not _valid(current) and not current.Solids:
            try:
                sewn = current.copy()
                sewn.sewShape()
                if len(sewn.Faces) == len(current.Faces) and _same_area(shape, sewn):
                    current = sewn
                    report["steps"].append("sewShape")
            except Exception as exc:
                report.setdefault("errors", []).append("sewShape: %s" % exc)
        # 3. removeSplitter, only on solids it makes valid
        if not _valid(current) and current.Solids:
            try:
                merged = current.removeSplitter()
                if (merged.Faces and _valid(merged) and _same_area(shape, merged)
                        and abs(merged.Volume - current.Volume)
                        <= 1e-6 * max(abs(current.Volume), 1e-300)):
                    current = merged
                    report["steps"].append("removeSplitter")
            except Exception as exc:
                report.setdefault("errors", []).append("removeSplitter: %s" % exc)
    after = _counts(current)
    report.update({k: (before[k], after[k]) for k in before})
    report["max_tolerance"] = (tol0, _max_tolerance(current))
    report["valid_after"] = _valid(current)
    report["changed"] = current is not shape
    return current, report
