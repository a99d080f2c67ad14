"""FreeCAD FEM's Gmsh mesher sized by a SizingField (issue 13).

:func:`make_gmsh_mesh` creates a FEM Gmsh mesh object (``ObjectsFem.
makeMeshGmsh``) on the field's Part object and meshes it with
:class:`SizedGmshTools`, FEM's own ``femmesh.gmshtools.GmshTools`` whose
``.geo`` gets the field as a background mesh (a merged ``.pos`` view, see
:func:`sizingwb.gmsh.write_background`) before its ``Mesh <dim>;`` line, with
the global min / max clamps lifted so they cannot cut the field.  The Gmsh
run is guarded by a timeout and Gmsh's own errors are raised.

The FEM object keeps FEM's usual properties; re-meshing it from FEM's own
task panel uses FEM's plain sizes (the field is applied by this module).
"""

import os
import re
import subprocess
import sys
import tempfile

import FreeCAD

__all__ = ["make_gmsh_mesh", "SizedGmshTools", "import_objects_fem", "GMSH_TIMEOUT"]

#: Seconds a Gmsh run may take before it is stopped.
GMSH_TIMEOUT = 600.0

FIELD_NUMBER = 1000          # above the fields FEM writes (boundary layers)


def import_objects_fem():
    """``ObjectsFem``, with FEM's folders on sys.path (needed headless)."""
    res = FreeCAD.getResourceDir()
    for sub in ("Mod/Fem", "Ext"):
        p = os.path.join(res, sub)
        if os.path.isdir(p) and p not in sys.path:
            sys.path.append(p)
    import ObjectsFem
    return ObjectsFem


def _part_link(mesh_obj):
    """The name of the FEM mesh object's geometry link: ``Shape`` (1.0) or
    ``Part`` (0.20)."""
    props = mesh_obj.PropertiesList
    return "Shape" if "Shape" in props else "Part"


def _tools_class():
    import_objects_fem()
    from femmesh.gmshtools import GmshError, GmshTools

    class SizedGmshTools(GmshTools):
        """FEM's GmshTools whose ``.geo`` takes the sizing field."""

        def __init__(self, mesh_obj, field, dim, timeout=GMSH_TIMEOUT):
            self.sizing_field = field
            self.sizing_dim = int(dim)
            self.timeout = float(timeout)
            GmshTools.__init__(self, mesh_obj)

        def get_tmp_file_paths(self, param_working_dir=None, create=False):
            # a folder of its own for each run: FEM's default is one per
            # document and object name, which two runs at once would share
            if param_working_dir is None:
                param_working_dir = tempfile.mkdtemp(prefix="sizingwb_gmshtools_")
            return GmshTools.get_tmp_file_paths(self, param_working_dir, create)

        def write_geo(self):
            from ..gmsh import field_geo_lines, write_background
            GmshTools.write_geo(self)
            pos = os.path.join(os.path.dirname(self.temp_file_geo), "sizingwb_field.pos")
            write_background(self.sizing_field, pos)
            with open(self.temp_file_geo) as f:
                text = f.read()
            # FEM's global clamps and curvature sizes would cut the field
            text = re.sub(r"(?m)^Mesh\.(CharacteristicLength|MeshSize)(Min|Max)\s*=.*$",
                          "", text)
            text = re.sub(r"(?m)^Mesh\.MeshSizeFromCurvature\s*=.*$", "", text)
            lines = field_geo_lines(pos.replace("\\", "/"), self.sizing_dim, FIELD_NUMBER,
                                    size_max=1.001 * self.sizing_field.global_size)
            m = re.search(r"(?m)^Mesh\s+\d\s*;", text)
            if m is None:
                raise GmshError("FEM's .geo has no 'Mesh <dim>;' line")
            text = text[:m.start()] + "\n".join(lines) + "\n" + text[m.start():]
            with open(self.temp_file_geo, "w") as f:
                f.write(text)

        def run_gmsh_with_geo(self):
            cmd = [self.gmsh_bin, "-", self.temp_file_geo]
            try:
                p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   timeout=self.timeout)
            except subprocess.TimeoutExpired:
                self.error = True
                raise GmshError("Gmsh did not finish within %g s (stopped)" % self.timeout)
            except OSError as exc:
                self.error = True
                raise GmshError("cannot run Gmsh %r: %s" % (self.gmsh_bin, exc))
            text = (p.stdout + p.stderr).decode("utf-8", "replace")
            errors = [ln for ln in text.splitlines() if "Error" in ln]
            if p.returncode != 0 or errors or not os.path.exists(self.temp_file_mesh):
                self.error = True
                raise GmshError("Gmsh failed (exit %d): %s"
                                % (p.returncode, "; ".join(errors[-5:]) or text[-500:]))
            return ""

    return SizedGmshTools, GmshError


def SizedGmshTools(mesh_obj, field, dim, timeout=GMSH_TIMEOUT):
    """A :class:`femmesh.gmshtools.GmshTools` for ``mesh_obj`` whose
    ``.geo`` takes ``field`` (a built sizing field) as background mesh."""
    cls, _ = _tools_class()
    return cls(mesh_obj, field, dim, timeout)


def _part_object(field_obj):
    objs = []
    for link in field_obj.Faces:
        obj = link[0]
        if obj not in objs:
            objs.append(obj)
    if len(objs) != 1:
        raise ValueError("%s: FEM's Gmsh mesher takes one Part object, the field has %d"
                         % (field_obj.Label, len(objs)))
    return objs[0]


def make_gmsh_mesh(field_obj, dim=3, order=2, name=None, timeout=GMSH_TIMEOUT):
    """A FEM Gmsh mesh object of the field's Part object, meshed by Gmsh with
    the field as its size (``dim`` 2: triangles on the faces, 3: tetrahedra;
    ``order`` 1 or 2), in one undo transaction.  Raises ValueError for bad
    arguments and RuntimeError with Gmsh's message when Gmsh fails (the
    document is then left as it was)."""
    from .objects import is_field
    if not is_field(field_obj):
        raise TypeError("%r is not a SizingField" % (getattr(field_obj, "Label", field_obj),))
    if int(dim) not in (2, 3) or int(order) not in (1, 2):
        raise ValueError("dim must be 2 or 3 and order 1 or 2, got %r, %r" % (dim, order))
    doc = field_obj.Document
    part = _part_object(field_obj)
    field = field_obj.Proxy.get_field(field_obj)
    if field is None:
        raise RuntimeError("%s: the sizing field could not be built" % field_obj.Label)
    ObjectsFem = import_objects_fem()
    _, GmshError = _tools_class()
    doc.openTransaction("Create Gmsh mesh with sizing field")
    created = None
    try:
        created = ObjectsFem.makeMeshGmsh(doc, name or (part.Name + "_GmshSized"))
        setattr(created, _part_link(created), part)
        created.ElementDimension = "%dD" % int(dim)
        created.ElementOrder = "1st" if int(order) == 1 else "2nd"
        created.CharacteristicLengthMax = field.global_size
        created.CharacteristicLengthMin = 0.0
        tools = SizedGmshTools(created, field, dim, timeout)
        try:
            err = tools.create_mesh()
        except GmshError as exc:
            err = str(exc)
        if tools.error or err:
            raise RuntimeError("Gmsh: %s" % (err or "no mesh was created"))
        fm = created.FemMesh
        if (fm.VolumeCount if int(dim) == 3 else fm.FaceCount) == 0:
            raise RuntimeError("Gmsh made no %s" % ("tetrahedra" if int(dim) == 3
                                                    else "triangles"))
        doc.recompute()
    except BaseException:
        obj_name = created.Name if created is not None else None
        doc.abortTransaction()
        if obj_name and doc.getObject(obj_name) is not None:
            doc.removeObject(obj_name)
        raise
    doc.commitTransaction()
    return created
