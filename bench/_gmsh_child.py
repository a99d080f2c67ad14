"""Child process of the Gmsh anchor runs (bench/models.py, bench/spanning_angle.py).

Runs under the Gmsh venv's interpreter (``bench/_venv.ensure_gmsh_venv``),
never under FreeCAD's: it imports only ``gmsh`` and ``numpy``.  Usage::

    python _gmsh_child.py IN_FILE OUT.npz SIZE_MAX SIZE_MIN CURVATURE THREADS [--sew]

Loads ``IN_FILE`` (STEP, IGES or BREP) with Gmsh's OpenCASCADE kernel, meshes
it in 2D with Frontal-Delaunay (``Mesh.Algorithm`` 6), ``Mesh.MeshSizeMax`` /
``Mesh.MeshSizeMin`` (world lengths), ``Mesh.MeshSizeFromCurvature`` =
CURVATURE elements per 2 pi (360 / phi), ``General.NumThreads`` and
``Mesh.MaxNumThreads2D`` = THREADS.  ``--sew`` sets ``Geometry.OCCSewFaces``
(IGES: FreeCAD's reader as used by the CLI sews the faces into one shell).

Writes ``points`` (n, 3), ``triangles`` (m, 3) indices into points,
``tri_surface`` (m,) the Gmsh surface tag of each triangle, ``surfaces`` (k,)
tags, ``bbox`` (k, 6) xmin ymin zmin xmax ymax zmax and ``area`` (k,) of
each surface to OUT.npz, and prints one ``RESULT {json}`` line with the Gmsh
version and the wall seconds of the import and of ``generate(2)``.
"""

import json
import sys
import time

import numpy as np


def main(argv):
    import gmsh
    path, out = argv[0], argv[1]
    hmax, hmin, curv, threads = float(argv[2]), float(argv[3]), float(argv[4]), int(argv[5])
    sew = "--sew" in argv
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("General.NumThreads", threads)
    gmsh.option.setNumber("Mesh.MaxNumThreads2D", threads)
    if sew:
        gmsh.option.setNumber("Geometry.OCCSewFaces", 1)
    gmsh.model.add("bench")
    t0 = time.perf_counter()
    gmsh.model.occ.importShapes(path)
    gmsh.model.occ.synchronize()
    t_import = time.perf_counter() - t0
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.MeshSizeMax", hmax)
    gmsh.option.setNumber("Mesh.MeshSizeMin", hmin)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", curv)
    t0 = time.perf_counter()
    gmsh.model.mesh.generate(2)
    t_mesh = time.perf_counter() - t0
    tags, coords, _ = gmsh.model.mesh.getNodes()
    tags = np.asarray(tags, dtype=np.int64)
    pts = np.asarray(coords, dtype=float).reshape(-1, 3)
    index = np.full(int(tags.max()) + 1 if len(tags) else 1, -1, dtype=np.int64)
    index[tags] = np.arange(len(tags))
    surfaces = [t for _, t in gmsh.model.getEntities(2)]
    tris, tri_tag, bbox, area = [], [], [], []
    for s in surfaces:
        bbox.append(gmsh.model.getBoundingBox(2, s))
        try:
            area.append(gmsh.model.occ.getMass(2, s))
        except Exception:  # a surface OCC cannot integrate: leave it unknown
            area.append(float("nan"))
        etypes, _, enodes = gmsh.model.mesh.getElements(2, s)
        for et, en in zip(etypes, enodes):
            if et != 2:  # 3-node triangles only (2D, first order)
                continue
            t = index[np.asarray(en, dtype=np.int64).reshape(-1, 3)]
            tris.append(t)
            tri_tag.append(np.full(len(t), s, dtype=np.int64))
    tri = np.concatenate(tris) if tris else np.zeros((0, 3), dtype=np.int64)
    tag = np.concatenate(tri_tag) if tri_tag else np.zeros(0, dtype=np.int64)
    # drop the nodes no triangle uses (Gmsh keeps the 0D/1D ones)
    used = np.unique(tri)
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    np.savez(out, points=pts[used], triangles=remap[tri], tri_surface=tag,
             surfaces=np.asarray(surfaces, dtype=np.int64),
             bbox=np.asarray(bbox, dtype=float).reshape(-1, 6),
             area=np.asarray(area, dtype=float))
    res = {"version": gmsh.option.getString("General.Version"), "import_s": t_import,
           "mesh_s": t_mesh, "triangles": int(len(tri)), "threads": threads}
    gmsh.finalize()
    print("RESULT " + json.dumps(res), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
