"""The sizing field drives Gmsh (issue 13): the background view, Gmsh's
surface meshes from both routes (gmsh module, FEM's Gmsh mesher) against our
field, tet10 CalculiX analyses from both routes, and tetrahedra inside our
own surface mesh."""

import os
import shutil

import numpy as np
import pytest

import FreeCAD
import Part

import sizingwb
from sizingwb.core import quality as q

gmsh_module = pytest.importorskip("gmsh", reason="needs python3-gmsh (apt-get install "
                                  "python3-gmsh)")
from sizingwb import gmsh as G  # noqa: E402

SIZE_OK = 0.90


def sample_field():
    from sizingwb.cad.sample import sample_part
    return sizingwb.SizingField(sample_part(), global_size=4.0,
                                max_spanning_angle=20).build()


def as1_field(models):
    path = os.path.join(str(models), "as1-oc-214.stp")
    if not os.path.exists(path):
        pytest.skip("as1-oc-214.stp not in the shared models")
    shape = Part.read(path)
    size = shape.BoundBox.DiagonalLength / 40.0
    return sizingwb.SizingField(shape, global_size=size, max_spanning_angle=20).build()


def fig5_field():
    from sizingwb.figures import figure5_field
    return figure5_field()


def _field(name, models):
    return {"sample": sample_field, "fig5": fig5_field}[name]() if name != "as1" \
        else as1_field(models)


def _random_face_points(field, n, seed=1):
    """(xyz, sizes) at n random points on the faces (area-weighted)."""
    rng = np.random.default_rng(seed)
    faces = [fs for fs in field.faces if fs.ok]
    area = np.array([fs.face.Area for fs in faces])
    counts = rng.multinomial(n, area / area.sum())
    xyz, h = [], []
    for fs, k in zip(faces, counts):
        if k == 0:
            continue
        uv = fs.domain.sample_interior(int(k), rng)
        xyz.append(fs.domain.xyz(uv))
        h.append(fs.sizes_at(uv))
    return np.vstack(xyz), np.concatenate(h)


# ------------------------------------------------------------------ .pos view
@pytest.mark.parametrize("name", ["sample", "fig5"])
def test_background_view_matches_the_field(name, tmp_path, shared_models_dir):
    """The .pos ends with a newline; Gmsh merges it with no 'element not
    found' / scanner message, and the sizes Gmsh reads from the view at 1000
    random face points are within 5 % of the sizing function there."""
    field = _field(name, shared_models_dir)
    path = str(tmp_path / "field.pos")
    G.write_background(field, path)
    with open(path, "rb") as f:
        data = f.read()
    assert data.endswith(b"\n") and data.startswith(b"View")
    # every world triangle once, none degenerate, as written (Gmsh's octree
    # subdivided without end on the sample part's repeated triangles)
    import re
    corners = np.array([[float(x) for x in m.split(b",")]
                        for m in re.findall(rb"ST\(([^)]*)\)", data)]).reshape(-1, 3, 3)
    keys = {tuple(sorted(map(tuple, t))) for t in corners.tolist()}
    assert len(keys) == len(corners), "%d repeated triangles" % (len(corners) - len(keys))
    cross = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                    corners[:, 2] - corners[:, 0]), axis=1)
    assert (cross > 0).all()
    xyz, h = _random_face_points(field, 1000)
    got, log = G.sample_view(path, xyz)
    text = "\n".join(log).lower()
    assert "element not found" not in text and "scanner" not in text, log[-5:]
    assert np.isfinite(got).all(), "%d points not found in the view" % (~np.isfinite(got)).sum()
    err = np.abs(got - h) / h
    print("%s: view error max %.4f, mean %.5f" % (name, err.max(), err.mean()))
    assert err.max() <= 0.05


# ------------------------------------------------------------------ conformance
_OURS = {}


def _ours(name, field):
    """Our triangulator's conformance on the same case (printed beside
    Gmsh's; computed once per case)."""
    if name not in _OURS:
        _OURS[name] = sizingwb.mesh(field).quality()["frac_size_ok"]
    return _OURS[name]

def _conformance(result):
    rep = result.quality()
    assert rep["watertight"] or result.field.faces[0].face.ShapeType == "Face"
    return rep["frac_size_ok"], rep


@pytest.mark.parametrize("name", ["sample", "as1", "fig5"])
def test_gmsh_module_surface_follows_the_field(name, shared_models_dir):
    field = _field(name, shared_models_dir)
    res = sizingwb.mesh(field, mesher="gmsh")
    assert len(res.face_uv) == len(field.faces) and res.face_ids.max() < len(field.faces)
    frac, rep = _conformance(res)
    if name != "fig5":
        assert rep["watertight"] and rep["consistently_oriented"]
    # the uv Gmsh's parametrization gives map back onto the nodes
    for fi, uv in enumerate(res.face_uv):
        if len(uv):
            d = np.linalg.norm(field.faces[fi].domain.xyz(uv) - res.points[res.face_nodes[fi]],
                               axis=1)
            assert d.max() < 1e-4 * field.faces[fi].domain.scale + 1e-6
    ours = _ours(name, field)
    print("%s: gmsh module %.3f of edges in [0.7, 1.4] x target (ours %.3f), %d triangles"
          % (name, frac, ours, len(res.triangles)))
    assert frac >= SIZE_OK


def _fem_doc(shape_or_face, field_kwargs, layers=None):
    from sizingwb.app.objects import make_boundary_layer, make_sizing_field
    doc = FreeCAD.newDocument("GmshFem")
    part = doc.addObject("Part::Feature", "Part")
    part.Shape = shape_or_face
    doc.recompute()
    fobj = make_sizing_field(doc, [(part, [])], **field_kwargs)
    if layers:
        names, kw = layers
        make_boundary_layer(fobj, [(part, names)], **kw)
    return doc, part, fobj


def _fem_setup(name, models):
    if name == "sample":
        from sizingwb.cad.sample import sample_part
        return _fem_doc(sample_part(), dict(global_size=4.0, use_curvature=True,
                                            max_spanning_angle=20))
    if name == "as1":
        path = os.path.join(str(models), "as1-oc-214.stp")
        if not os.path.exists(path):
            pytest.skip("as1-oc-214.stp not in the shared models")
        shape = Part.read(path)
        return _fem_doc(shape, dict(global_size=shape.BoundBox.DiagonalLength / 40.0,
                                    use_curvature=True, max_spanning_angle=20))
    from sizingwb.figures import FIG5_GLOBAL, FIG5_RATIO, figure5_model
    face, layer_edges = figure5_model()
    names = ["Edge%d" % (i + 1) for i, e in enumerate(face.Edges)
             if any(e.isSame(le) for le in layer_edges)]
    return _fem_doc(face, dict(global_size=FIG5_GLOBAL),
                    (names, dict(first_size=FIG5_GLOBAL / FIG5_RATIO, layers=5, growth=2.0)))


@pytest.mark.parametrize("name", ["sample", "as1", "fig5"])
def test_fem_gmsh_mesher_surface_follows_the_field(name, shared_models_dir):
    from sizingwb.app.gmshmesh import make_gmsh_mesh
    doc, part, fobj = _fem_setup(name, shared_models_dir)
    try:
        mobj = make_gmsh_mesh(fobj, dim=2, order=1)
        field = fobj.Proxy.get_field(fobj)
        res = G.result_from_femmesh(field, mobj.FemMesh)
        assert len(res.triangles) > 0
        frac, rep = _conformance(res)
        ours = _ours(name, field)
        print("%s: FEM Gmsh mesher %.3f of edges in [0.7, 1.4] x target (ours %.3f), "
              "%d triangles" % (name, frac, ours, len(res.triangles)))
        assert frac >= SIZE_OK
    finally:
        FreeCAD.closeDocument(doc.Name)


def test_fem_geo_has_the_field_and_no_clamp(tmp_path):
    """The .geo FEM's mesher runs: the field merged and made the background
    before 'Mesh 3;', surfaces sized by the field alone, no min / max clamp
    below the field's largest size."""
    import re
    from sizingwb.app import gmshmesh
    doc, part, fobj = _fem_setup("sample", None)
    try:
        mobj = gmshmesh.make_gmsh_mesh(fobj, dim=3, order=1)
        tools = gmshmesh.SizedGmshTools(mobj, fobj.Proxy.get_field(fobj), 3)
        tools.update_mesh_data()
        tools.get_tmp_file_paths()
        tools.get_gmsh_command()
        tools.write_gmsh_input_files()
        with open(tools.temp_file_geo) as f:
            geo = f.read()
        pos = re.search(r'Merge "([^"]*sizingwb_field\.pos)";', geo).group(1)
        assert open(pos).read().endswith("\n")
        i_bg = re.search(r"(?m)^Background Field = %d;" % gmshmesh.FIELD_NUMBER, geo).start()
        assert re.search(r"(?m)^Field\[%d\] = PostView;" % gmshmesh.FIELD_NUMBER,
                         geo).start() < i_bg
        assert re.search(r"(?m)^Field\[%d\]\.ViewIndex = 0;" % gmshmesh.FIELD_NUMBER, geo)
        assert i_bg < geo.index("Mesh 2;") < re.search(r"(?m)^Mesh\s+3;", geo).start()
        assert "Mesh.MeshSizeExtendFromBoundary = 0;" in geo[:geo.index("Mesh 2;")]
        assert "Mesh.MeshSizeExtendFromBoundary = 1;" in geo[geo.index("Mesh 2;"):]
        gsize = fobj.Proxy.get_field(fobj).global_size
        for m in re.finditer(r"(?m)^Mesh\.(?:CharacteristicLength|MeshSize)Max\s*=\s*([^;]+);",
                             geo):
            assert float(m.group(1)) >= gsize
        for m in re.finditer(r"(?m)^Mesh\.(?:CharacteristicLength|MeshSize)Min\s*=\s*([^;]+);",
                             geo):
            assert float(m.group(1)) == 0.0
        assert mobj.FemMesh.VolumeCount > 0
    finally:
        FreeCAD.closeDocument(doc.Name)


# ------------------------------------------------------------------ CalculiX
def _ccx_max_displacement(doc, part, femmesh, workdir):
    from sizingwb.app.gmshmesh import import_objects_fem
    ObjectsFem = import_objects_fem()
    from femtools import ccxtools
    analysis = ObjectsFem.makeAnalysis(doc, "Analysis")
    make_solver = (getattr(ObjectsFem, "makeSolverCalculixCcxTools", None)      # 0.20
                   or getattr(ObjectsFem, "makeSolverCalculiXCcxTools"))         # 1.0
    solver = make_solver(doc, "Solver")
    analysis.addObject(solver)
    mat = ObjectsFem.makeMaterialSolid(doc, "Steel")
    m = mat.Material
    m.update({"Name": "Steel", "YoungsModulus": "210000 MPa", "PoissonRatio": "0.30",
              "Density": "7900 kg/m^3"})
    mat.Material = m
    analysis.addObject(mat)
    fixed = ObjectsFem.makeConstraintFixed(doc, "Fixed")
    fixed.References = [(part, "Face1")]          # the x = 0 end
    analysis.addObject(fixed)
    force = ObjectsFem.makeConstraintForce(doc, "Force")
    force.References = [(part, "Face10")]         # the x = 80 end
    force.Force = 1000.0
    force.Direction = (part, ["Edge%d" % next(i + 1 for i, e in enumerate(part.Shape.Edges)
                                              if abs(e.Vertexes[0].Point.z
                                                     - e.Vertexes[-1].Point.z) > 1
                                              and e.Vertexes[0].Point.x > 79.9)])
    analysis.addObject(force)
    mobj = doc.addObject("Fem::FemMeshObjectPython", "TetMesh")
    mobj.addProperty("App::PropertyLink", "Shape")
    mobj.Shape = part
    mobj.FemMesh = femmesh
    analysis.addObject(mobj)
    doc.recompute()
    fea = ccxtools.FemToolsCcx(analysis, solver)
    fea.setup_working_dir(str(workdir))
    fea.update_objects()
    fea.setup_ccx()
    msg = fea.check_prerequisites()
    assert not msg, msg
    fea.write_inp_file()
    fea.ccx_run()
    fea.load_results()
    res = [o for o in doc.Objects if o.isDerivedFrom("Fem::FemResultObject")]
    assert res, "CalculiX gave no result"
    disp = np.array([tuple(v) for v in res[-1].DisplacementVectors])
    return float(np.linalg.norm(disp, axis=1).max())


@pytest.mark.skipif(shutil.which("ccx") is None, reason="needs calculix-ccx")
def test_calculix_tet10_from_both_routes_agree(tmp_path):
    """The sample part, fixed at one end face, loaded by 1 kN on the other,
    on tet10 from the gmsh module route and from FEM's Gmsh mesher with the
    field: both run and their max displacements agree within 3 %."""
    from sizingwb.app.gmshmesh import make_gmsh_mesh
    doc, part, fobj = _fem_setup("sample", None)
    try:
        field = fobj.Proxy.get_field(fobj)
        res = sizingwb.mesh(field, mesher="gmsh", volume=True, order=2)
        assert res.tetrahedra.shape[1] == 10
        p = res.points[res.tetrahedra[:, :4]]
        vol = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]),
                        p[:, 3] - p[:, 0]) / 6.0
        assert (vol > 0).all()
        assert vol.sum() == pytest.approx(part.Shape.Volume, rel=0.01)
        d_module = _ccx_max_displacement(doc, part, G.tetra_femmesh(res), tmp_path / "a")
        fem = make_gmsh_mesh(fobj, dim=3, order=2)
        doc2, part2, _ = _fem_setup("sample", None)
        try:
            d_fem = _ccx_max_displacement(doc2, part2, fem.FemMesh, tmp_path / "b")
        finally:
            FreeCAD.closeDocument(doc2.Name)
        print("max displacement: gmsh module %.6f mm, FEM Gmsh %.6f mm (%d / %d tets)"
              % (d_module, d_fem, len(res.tetrahedra), fem.FemMesh.VolumeCount))
        assert d_module > 0 and d_fem > 0
        assert abs(d_module / d_fem - 1.0) <= 0.03
    finally:
        FreeCAD.closeDocument(doc.Name)


# ------------------------------------------------------------------ our surface
def _tet_boundary(tets):
    f = np.concatenate([tets[:, [0, 2, 1]], tets[:, [0, 1, 3]], tets[:, [1, 2, 3]],
                        tets[:, [0, 3, 2]]])
    key = np.sort(f, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return f[cnt[inv.ravel()] == 1]


def _solids(models):
    if models is None or not os.path.isdir(str(models)):
        return []
    out = []
    for fn in sorted(os.listdir(str(models))):
        if fn.lower().rsplit(".", 1)[-1] not in ("step", "stp", "iges", "igs", "brep"):
            continue
        try:
            shape = Part.read(os.path.join(str(models), fn))
        except Exception:
            continue
        for k, s in enumerate(shape.Solids):
            if s.isClosed() and s.Volume > 0 and len(s.Faces) <= 120:
                out.append(("%s#%d" % (fn, k), s))
    return out


def test_volume_from_our_surface_on_the_shared_models(shared_models_dir):
    """Every closed solid of the shared models that our mesher meshes
    watertight today: Gmsh's tetrahedra inside our surface mesh have exactly
    our surface as boundary (same nodes, same triangles, same orientation)
    and positive volumes."""
    solids = _solids(shared_models_dir)
    if not solids:
        pytest.skip("no shared models")
    done, skipped, refused = [], [], []
    for name, solid in solids:
        size = solid.BoundBox.DiagonalLength / 12.0
        try:
            surf = sizingwb.mesh(sizingwb.SizingField(solid, global_size=size,
                                                      max_spanning_angle=30))
        except Exception as exc:
            skipped.append((name, str(exc)[:60]))
            continue
        if not q.is_watertight(surf.triangles) or surf.stats["skipped"]:
            skipped.append((name, "not watertight"))
            continue
        try:
            vol = G.volume_from_surface(surf)
        except G.GmshMeshError as exc:
            # Gmsh's own check of our surface: a watertight but
            # self-intersecting surface bounds no volume (its faces named)
            assert "overlapping facets" in str(exc) or "intersect" in str(exc), (name, exc)
            refused.append((name, str(exc)[-60:]))
            continue
        n = len(surf.points)
        assert np.array_equal(vol.points[:n], surf.points), name
        tets = vol.tetrahedra
        p = vol.points[tets]
        v = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]),
                      p[:, 3] - p[:, 0]) / 6.0
        assert (v > 0).all(), name
        b = _tet_boundary(tets)
        # same triangles with the same orientation: compare rotated to the smallest node
        def canon(t):
            r = np.argmin(t, axis=1)
            return np.unique(np.stack([t[np.arange(len(t)), (r + k) % 3] for k in range(3)],
                                      axis=1), axis=0)
        assert np.array_equal(canon(b), canon(surf.triangles)), name
        assert v.sum() == pytest.approx(solid.Volume, rel=0.05), name
        done.append((name, len(tets)))
    print("volume from our surface: %d solids ok %s; skipped (our mesher) %s; our surface "
          "self-intersecting by Gmsh's check %s" % (len(done), done, skipped, refused))
    # Since the optimiser's chord guard Gmsh takes the M6 screw (its thread
    # crest, a 0.125 mm strip, had folded triangles).  bug24595 (NX's sloppy
    # export) stays refused: its small BSpline faces 9 and 17 overlap the
    # sphere Face3 within the model's own edge tolerances (0.03 mm; our
    # crossing vertices lie within 0.02 mm of the other face): a known limit.
    # bug22869_Spring.igs (invalid, unhealed here) is watertight since its
    # edges that run together within tolerance share nodes; at this size
    # (diagonal / 12) the chords of its two tube faces pass through each
    # other where the end coils touch (Face1 with Face6, normals ~170
    # degrees apart) and through the ground planes the tube leaves
    # tangentially (Face1 with Face3, Face5 with Face6): Gmsh refuses it
    # with those faces named, as it should.
    assert "M6-1x12-countersunk-screw.step#0" in dict(done)
    assert [n for n, _ in refused
            if not n.startswith(("bug24595_281390", "bug22869_Spring"))] == [], refused


def test_tetra_femmesh_orders_nodes_like_fem():
    """tet10 from the gmsh module as a FemMesh: every element's midside
    nodes are the midpoints of its SMDS edges 12, 23, 31, 14, 24, 34 and its
    corners are in SMDS order (the one FEM reads from Gmsh's UNV)."""
    field = sizingwb.SizingField(Part.makeBox(10, 10, 10), global_size=5.0).build()
    res = sizingwb.mesh(field, mesher="gmsh", volume=True, order=2)
    fm = G.tetra_femmesh(res)
    assert fm.VolumeCount == len(res.tetrahedra)
    # MeshResult.to_femmesh gives the same tet10 mesh for a volume result
    via = res.to_femmesh()
    assert via.VolumeCount == fm.VolumeCount and via.NodeCount == fm.NodeCount
    assert res.tetrahedra.shape[1] == 10
    for eid in list(fm.Volumes)[:200]:
        c = np.array([tuple(fm.getNodeById(i)) for i in fm.getElementNodes(eid)])
        for k, (a, b) in enumerate([(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]):
            assert np.allclose(c[4 + k], 0.5 * (c[a] + c[b]), atol=1e-9)
        assert np.dot(np.cross(c[1] - c[0], c[2] - c[0]), c[3] - c[0]) < 0


def test_missing_gmsh_says_how_to_install(monkeypatch):
    import builtins
    real = builtins.__import__

    def fake(name, *a, **kw):
        if name == "gmsh":
            raise ImportError("No module named 'gmsh'")
        return real(name, *a, **kw)
    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(ImportError, match="apt-get install python3-gmsh"):
        G.import_gmsh()



@pytest.mark.parametrize("mesher", ["gmsh", "sizingwb"])
def test_cli_volume_writes_the_tetrahedra(mesher, tmp_path):
    """``sizingwb mesh --volume`` (Gmsh's volume, or Gmsh's tets inside our
    surface): the .inp has C3D4 elements, as many as the report's
    tetrahedra, their volumes adding up to the box's; the .msh has them as
    a tetra block (meshio reads it back)."""
    import re
    from sizingwb.cli import main
    step = tmp_path / "box.step"
    Part.makeBox(10, 8, 6).exportStep(str(step))
    out = tmp_path / "o" / "box.inp"
    assert main(["mesh", str(step), "-o", str(out), "--size", "3", "--mesher", mesher,
                 "--volume"]) == 0
    rep = __import__("json").load(open(tmp_path / "o" / "box.json"))
    text = out.read_text()
    heads = re.findall(r"(?im)^\*element,\s*type=(\w+)", text)
    assert heads and set(heads) == {"C3D4"}, heads
    nodes = {}
    block = re.split(r"(?im)^\*node\b", text, maxsplit=1)[1].split("\n", 1)[1]
    for line in block.split("*", 1)[0].strip().splitlines():
        k, x, y, z = line.split(",")
        nodes[int(k)] = np.array([float(x), float(y), float(z)])
    elems = text.split(heads[0], 1)[1].split("\n", 1)[1].split("*", 1)[0]
    vol, count = 0.0, 0
    for line in elems.strip().splitlines():
        ids = [int(v) for v in line.split(",")[1:5]]
        a, b, c, d = (nodes[i] for i in ids)
        vol += abs(np.dot(np.cross(b - a, c - a), d - a)) / 6.0
        count += 1
    assert count == rep["n_tetrahedra"] > 0
    assert vol == pytest.approx(480.0, rel=1e-6)
    meshio = pytest.importorskip("meshio")
    msh = tmp_path / "o" / "box.msh"
    assert main(["mesh", str(step), "-o", str(msh), "--size", "3", "--mesher", mesher,
                 "--volume"]) == 0
    back = meshio.read(str(msh))
    assert sum(len(c.data) for c in back.cells if c.type == "tetra") == count
    # --order 2: tet10, C3D10, the same volume
    out2 = tmp_path / "o2" / "box.inp"
    assert main(["mesh", str(step), "-o", str(out2), "--size", "3", "--mesher", mesher,
                 "--volume", "--order", "2"]) == 0
    heads2 = re.findall(r"(?im)^\*element,\s*type=(\w+)", out2.read_text())
    assert set(heads2) == {"C3D10"}, heads2
