"""Timing of the GUI's display meshes and sizing-function overlay on as1-oc-214.

Moved here from the tests (issue 11: no timed unit tests; the checks these
runs make are tests/cad/test_display.py::test_every_display_node_of_as1_gets_a_size
and tests/gui/test_overlay.py::test_overlay_draws_every_face_of_as1).

Run with Debian's interpreter (FreeCAD and pivy, no GUI needed)::

    /usr/bin/python3 bench/display_overlay.py [--model PATH] [--size 8]

Prints CPU times (this process): the field build, the display meshes of
every face (deflection 1e-3 x diagonal, edges <= diagonal / 40, at most
4000 triangles per face), one batched ``sizes_at`` per face on all display
nodes, and ``gui.overlay.build_overlay`` (meshes + sizes, Coin nodes).
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.append("/usr/lib/freecad-python3/lib")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default=os.path.join(os.path.dirname(ROOT), "shared", "models",
                                                   "as1-oc-214.stp"))
    p.add_argument("--size", type=float, default=8.0, help="global size (model units)")
    args = p.parse_args(argv)
    if not os.path.exists(args.model):
        print("model %s is absent: nothing to measure" % args.model)
        return 0
    import importlib
    importlib.import_module("FreeCAD")  # before Part
    import Part
    import sizingwb
    from sizingwb.cad.display import display_mesh
    clock = time.process_time
    shape = Part.read(args.model)
    diag = shape.BoundBox.DiagonalLength
    t0 = clock()
    field = sizingwb.SizingField(shape, global_size=args.size).build()
    t1 = clock()
    nodes = tris = 0
    t_mesh = t_sizes = 0.0
    for fs in field:
        if not fs.ok:
            continue
        a = clock()
        m = display_mesh(fs.face, 1e-3 * diag, domain=fs.domain, max_edge=diag / 40,
                         max_triangles=4000)
        b = clock()
        fs.sizes_at(m.uv)
        t_sizes += clock() - b
        t_mesh += b - a
        nodes += len(m.xyz)
        tris += len(m.triangles)
    name = os.path.basename(args.model)
    print("%s: %d faces; field %.2f s; display meshes %.2f s, sizes_at %.2f s; "
          "%d nodes, %d triangles" % (name, len(field.faces), t1 - t0, t_mesh, t_sizes,
                                     nodes, tris))
    try:
        from sizingwb.gui.overlay import build_overlay
    except ImportError as exc:
        print("overlay: skipped (%s; needs pivy, Debian's python3-pivy)" % exc)
        return 0
    root, info = build_overlay(list(field), modes=("Contours",))
    print("overlay %.2f s (meshes+sizes %.2f s, coin %.2f s), %d nodes, %d triangles, "
          "%d sizes_at calls, %d iso segments"
          % (info["time_total_s"], info["time_mesh_s"], info["time_coin_s"], info["nodes"],
             info["triangles"], info["sizes_at_calls"], info["iso_segments"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
