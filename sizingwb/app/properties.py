"""The FreeCAD properties of the sizingwb document objects: name, type,
group and tooltip of each, and the enumerations' values.

Lengths are ``App::PropertyLength`` (world, mm), angles ``App::PropertyAngle``
(degrees); outputs are read-only in the property editor.
"""

__all__ = ["INTERPOLATIONS", "LAYER_MODES", "FIELD_PROPERTIES", "FIELD_OUTPUTS",
           "FIELD_DEFAULTS", "LAYER_PROPERTIES", "LAYER_DEFAULTS", "MESH_PROPERTIES",
           "MESH_OUTPUTS", "READ_ONLY", "HIDDEN", "add_properties"]

#: Interpolation property value -> sizingwb.api method name.
INTERPOLATIONS = {"Natural neighbor": "natural", "Linear": "linear"}

#: BoundaryLayer.Mode values: how beta and chi are given.
LAYER_MODES = ("Layers and growth", "Thickness and transition",
               "Layers and transition", "Thickness and growth")

READ_ONLY = 1
HIDDEN = 2

# (type, name, group, tooltip); the make_* functions set the values of a new
# object; *_DEFAULTS are what add_properties gives a property it adds (the
# enumerations' value lists, and values for files saved without the property)
FIELD_PROPERTIES = (
    ("App::PropertyLinkSubList", "Faces", "Sizing",
     "Faces the sizing field covers (an object without sub-elements means all its faces)"),
    ("App::PropertyLength", "GlobalSize", "Sizing",
     "d_global: the largest element size, used away from every size source"),
    ("App::PropertyLength", "MinSize", "Sizing",
     "Lower bound of the sizing function (0 = automatic: GlobalSize / 1000 for curvature)"),
    ("App::PropertyFloatConstraint", "Epsilon", "Sizing",
     "Insertion filter: a sizing vertex is added only if it changes the interpolated "
     "size by more than this fraction (paper: 0.05)"),
    ("App::PropertyEnumeration", "Interpolation", "Sizing",
     "How sizes between sizing vertices are interpolated on the background mesh"),
    ("App::PropertyBool", "UseProximity", "Sizing",
     "Refine the edges of faces narrower than the size (chamfer rings, fillet strips) "
     "so their triangles keep angles above about 20 degrees"),
    ("App::PropertyBool", "UseCurvature", "Curvature",
     "Refine by surface curvature so no element spans more than MaxSpanningAngle"),
    ("App::PropertyAngle", "MaxSpanningAngle", "Curvature",
     "phi: the largest angle (degrees, 0 < phi < 180) an element may span on a curved surface"),
    ("App::PropertyIntegerList", "QuadtreeGrid", "Curvature",
     "Root grid [N, M] (2..10) of the curvature quadtree in each face's uv; [0, 0] = automatic"),
    ("App::PropertyLinkList", "Layers", "Boundary layers",
     "BoundaryLayer objects of this field"),
    ("App::PropertyInteger", "FaceCount", "Result", "Number of faces in the field"),
    ("App::PropertyInteger", "BackgroundVertices", "Result",
     "Sizing vertices of all faces' background meshes (the four corner nodes excluded)"),
    ("App::PropertyStringList", "FailedFaces", "Result",
     "Faces skipped because their boundary loops could not be built, with the reason"),
    ("App::PropertyFloat", "BuildTime", "Result", "Time of the last build (s)"),
)
FIELD_OUTPUTS = ("FaceCount", "BackgroundVertices", "FailedFaces", "BuildTime")
FIELD_DEFAULTS = {
    "Epsilon": (0.05, 0.0, 0.99, 0.01),
    "Interpolation": list(INTERPOLATIONS),
    "QuadtreeGrid": [0, 0],
    "GlobalSize": 5.0,
    "MaxSpanningAngle": 20.0,
    "UseProximity": True,
}

LAYER_PROPERTIES = (
    ("App::PropertyLinkSubList", "Edges", "Boundary layer",
     "Edges that carry the layer; they must bound faces of the field"),
    ("App::PropertyLength", "FirstSize", "Boundary layer",
     "alpha: element size at the edge"),
    ("App::PropertyEnumeration", "Mode", "Boundary layer",
     "Whether the layer thickness is given by Layers or Thickness, and the transition "
     "by GrowthRate or Transition"),
    ("App::PropertyInteger", "Layers", "Boundary layer",
     "Number of elements across the layer (beta = Layers * FirstSize)"),
    ("App::PropertyFloat", "GrowthRate", "Boundary layer",
     "Largest size ratio between neighbouring elements in the transition (> 1)"),
    ("App::PropertyLength", "Thickness", "Boundary layer",
     "beta: thickness of the layer of constant size FirstSize"),
    ("App::PropertyLength", "Transition", "Boundary layer",
     "chi: width over which the size grows from FirstSize to the interior size"),
)
LAYER_DEFAULTS = {"Mode": list(LAYER_MODES), "Layers": 5, "GrowthRate": 1.3}

MESH_PROPERTIES = (
    ("App::PropertyLink", "Field", "Sizing", "The SizingField this mesh follows"),
    ("App::PropertyInteger", "Triangles", "Quality", "Number of triangles"),
    ("App::PropertyInteger", "Nodes", "Quality", "Number of nodes"),
    ("App::PropertyFloat", "MinAngle", "Quality", "Smallest triangle angle (degrees)"),
    ("App::PropertyFloat", "MeanGamma", "Quality",
     "Mean radius ratio gamma = 2 r_in / R_circ (1 = equilateral)"),
    ("App::PropertyFloat", "FractionMinAngleOk", "Quality",
     "Fraction of triangles whose smallest angle is at least 20 degrees"),
    ("App::PropertyFloat", "FractionSizeOk", "Quality",
     "Fraction of edges whose length is within [0.7, 1.4] of the sizing function"),
    ("App::PropertyBool", "Watertight", "Quality", "Every edge has exactly two triangles"),
    ("App::PropertyFloat", "MeshTime", "Quality", "Time of the last meshing (s)"),
    ("App::PropertyString", "QualityReport", "Quality",
     "The full quality report (JSON), for the quality dialog"),
    ("App::PropertyFloatList", "NodeSizes", "Quality",
     "Target size (mm) of the sizing function at each point of Mesh, in the mesh's "
     "point order (colours the mesh by target size, also after a reload)"),
)
MESH_OUTPUTS = ("Triangles", "Nodes", "MinAngle", "MeanGamma", "FractionMinAngleOk",
                 "FractionSizeOk", "Watertight", "MeshTime")


def add_properties(obj, table, read_only=(), defaults=None):
    """Add the table's properties that ``obj`` lacks (so an older file gains
    new ones on restore), make the ``read_only`` ones read-only, then give
    each property just added its value in ``defaults`` (a mapping, set in
    its order; properties already there keep theirs).  Returns the names
    added."""
    added = []
    for ptype, name, group, tip in table:
        if name not in obj.PropertiesList:
            obj.addProperty(ptype, name, group, tip)
            added.append(name)
    for name in read_only:
        obj.setEditorMode(name, READ_ONLY)
    for name, value in (defaults or {}).items():
        if name in added:
            setattr(obj, name, value)
    return added

