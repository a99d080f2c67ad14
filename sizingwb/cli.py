"""The batch command line: mesh a CAD file with neighborhood-based sizing.

::

    sizingwb mesh [INPUT.(step|stp|iges|igs|brep|brp|FCStd)]
                  [-o OUT.(stl|obj|ply|inp|unv|vtu|vtk|med|msh)] [--order 1|2]
                  [--size H] [--min-size H] [--angle DEG]
                  [--layer EDGE_NAMES:first=..,layers=..,growth=..]
                  [--report report.json] [--png preview.png]
                  [--mesher sizingwb|gmsh] [--volume] [--workers N]

Without INPUT it meshes the bundled sample part (planes, cylinders, fillets
and a BSpline face, built by :mod:`sizingwb.cad.sample`).  It prints progress
per face and writes the mesh, a JSON quality report and a PNG of the mesh
coloured by target size.  Outputs are written only after everything
succeeded, through temporary files, so a failure leaves nothing half-written.

Exit codes: 0 success, 2 bad input (message on stderr), 1 unexpected error.
Runs under Debian's python3 with FreeCAD's lib folder on sys.path
(``bin/sizingwb`` sets it) or under ``freecadcmd``.
"""

import argparse
import json
import math
import os
import re
import sys
import time

__all__ = ["main", "parse_layer", "load_shape", "CliError"]

INPUT_TYPES = (".step", ".stp", ".iges", ".igs", ".brep", ".brp", ".fcstd")
MESH_TYPES = (".stl", ".obj", ".ply")
#: Finite-element formats (sizingwb.fem.write): 3-node or, with --order 2,
#: 6-node shell triangles with a group per face and edge.
FE_TYPES = (".inp", ".unv", ".vtu", ".vtk", ".med", ".msh")


class CliError(ValueError):
    """Bad command-line input: reported as one line, exit code 2."""


def parse_layer(text):
    """``"Edge1,Edge5:first=0.1,layers=5,growth=1.5"`` -> (names, kwargs).

    Keys: first (required), layers or thickness, growth or transition.
    """
    if ":" not in text:
        raise CliError("--layer %r: expected EDGE_NAMES:first=..,layers=..,growth=.." % text)
    names_part, params_part = text.split(":", 1)
    names = [n.strip() for n in re.split(r"[,+;]", names_part) if n.strip()]
    if not names or not all(re.fullmatch(r"Edge\d+", n) for n in names):
        raise CliError("--layer %r: edge names must look like Edge3 or Edge3,Edge7" % text)
    allowed = {"first": "first_size", "layers": "layers", "thickness": "thickness",
               "growth": "growth", "transition": "transition"}
    kwargs = {}
    for item in params_part.split(","):
        if not item.strip():
            continue
        if "=" not in item:
            raise CliError("--layer %r: %r is not key=value" % (text, item))
        key, value = (s.strip() for s in item.split("=", 1))
        if key not in allowed:
            raise CliError("--layer %r: unknown key %r (use %s)"
                           % (text, key, ", ".join(allowed)))
        try:
            num = float(value)
        except ValueError:
            raise CliError("--layer %r: %s=%r is not a number" % (text, key, value))
        if key == "layers":
            if num != int(num):
                raise CliError("--layer %r: layers must be a whole number" % text)
            num = int(num)
        kwargs[allowed[key]] = num
    if "first_size" not in kwargs:
        raise CliError("--layer %r: first=.. is required" % text)
    if ("layers" in kwargs) == ("thickness" in kwargs):
        raise CliError("--layer %r: give exactly one of layers=.. and thickness=.." % text)
    if ("growth" in kwargs) == ("transition" in kwargs):
        raise CliError("--layer %r: give exactly one of growth=.. and transition=.." % text)
    return names, kwargs


def load_shape(path):
    """The shape in a STEP, IGES, BREP or FCStd file (a Part.Shape)."""
    import FreeCAD
    import Part
    if not os.path.isfile(path):
        raise CliError("input file not found: %s" % path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in INPUT_TYPES:
        raise CliError("unsupported input type %r (use %s)" % (ext, ", ".join(INPUT_TYPES)))
    if ext == ".fcstd":
        doc = FreeCAD.openDocument(path)
        try:
            shapes = [o.Shape for o in doc.Objects
                      if hasattr(o, "Shape") and not o.Shape.isNull() and o.Shape.Faces
                      and not o.InList]
        finally:
            FreeCAD.closeDocument(doc.Name)
        if not shapes:
            raise CliError("%s has no object with faces" % path)
        return shapes[0] if len(shapes) == 1 else Part.Compound(shapes)
    try:
        shape = Part.read(path)
    except Exception as exc:
        raise CliError("cannot read %s: %s" % (path, exc))
    if shape.isNull() or not shape.Faces:
        raise CliError("%s contains no faces" % path)
    if ext in (".iges", ".igs"):
        # IGES carries faces without shared edges: sew them, or adjacent
        # faces would be meshed apart (no conforming, no closed mesh). A
        # compound sews only partly (a cylinder kept its BSpline rims apart
        # from the disks' circles); the faces as one shell sew whole.
        for make in (lambda: Part.Shell(shape.Faces), shape.copy):
            try:
                sewn = make()
                sewn.sewShape()
            except Exception:
                continue
            if len(sewn.Faces) == len(shape.Faces):
                return sewn
    return shape


def _default_size(shape):
    return shape.BoundBox.DiagonalLength / 40.0


def _write_all(writers):
    """Run each (path, writer(tmp_path)) into a temporary file, then rename
    them all: either every output appears or none does."""
    done = []
    made = []
    try:
        for path, writer in writers:
            folder = os.path.dirname(os.path.abspath(path))
            missing = []
            while not os.path.isdir(folder):
                missing.append(folder)
                folder = os.path.dirname(folder)
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            made.extend(missing)
            root, ext = os.path.splitext(path)
            tmp = root + ".part" + ext
            done.append((tmp, path))
            writer(tmp)
    except BaseException:
        for tmp, _ in done:
            if os.path.exists(tmp):
                os.remove(tmp)
        for folder in made:  # deepest first; only the ones made here
            try:
                os.rmdir(folder)
            except OSError:
                pass
        raise
    for tmp, path in done:
        os.replace(tmp, path)


def run_mesh(args, out=None):
    """The ``mesh`` sub-command; returns the report dict.  Progress goes to
    ``out`` (default: the current sys.stdout)."""
    out = sys.stdout if out is None else out
    import sizingwb
    from sizingwb.preview import render_mesh_png

    if args.input:
        shape = load_shape(args.input)
        name = os.path.splitext(os.path.basename(args.input))[0]
    else:
        from sizingwb.cad.sample import SAMPLE_NAME, sample_part
        shape = sample_part()
        name = SAMPLE_NAME
    mesh_path = args.output or os.path.join("out", name + ".stl")
    mesh_ext = os.path.splitext(mesh_path)[1].lower()
    if mesh_ext not in MESH_TYPES + FE_TYPES:
        raise CliError("output must end in %s, got %s"
                       % (", ".join(MESH_TYPES + FE_TYPES), mesh_path))
    if args.order == 2 and mesh_ext not in FE_TYPES:
        raise CliError("--order 2 needs a finite-element output (%s), got %s"
                       % (", ".join(FE_TYPES), mesh_path))
    stem = os.path.splitext(mesh_path)[0]
    report_path = args.report or stem + ".json"
    png_path = args.png or stem + ".png"
    size = args.size if args.size is not None else _default_size(shape)
    layers = [parse_layer(t) for t in (args.layer or [])]
    t0 = time.perf_counter()
    print("sizingwb: %s, %d faces, global size %g%s" % (
        args.input or "bundled sample part", len(shape.Faces), size,
        "" if args.angle is None else ", spanning angle %g deg" % args.angle), file=out)
    healed = None
    if not args.no_heal:
        # healed here, not by SizingField(heal=True), so that --layer's edge
        # names refer to the shape that is meshed
        from sizingwb.cad.heal import heal_shape
        shape, healed = heal_shape(shape)
    field = sizingwb.SizingField(shape, global_size=size, min_size=args.min_size,
                                 max_spanning_angle=args.angle,
                                 face_budget=args.face_budget or None,
                                 proximity=not args.no_proximity)
    field.heal_report = healed
    if healed and healed["changed"]:
        print("  healed (%s): valid %s -> %s; faces %d -> %d, edges %d -> %d"
              % (", ".join(healed["steps"]), healed["valid_before"], healed["valid_after"],
                 healed["faces"][0], healed["faces"][1], healed["edges"][0],
                 healed["edges"][1]), file=out)
    for names, kwargs in layers:
        edges = []
        for n in names:
            k = int(n[4:])
            if not 1 <= k <= len(shape.Edges):
                raise CliError("--layer: %s does not exist (the shape has %d edges)"
                               % (n, len(shape.Edges)))
            edges.append(shape.Edges[k - 1])
        field.add_boundary_layer(edges, **kwargs)

    def progress(stage):
        def report(done, total, face):
            print("  %s face %d/%d (%s)" % (stage, done, total, face), file=out, flush=True)
        return report

    workers = getattr(args, "workers", None) or None
    field.build(progress=progress("sizing"), workers=workers)
    if field.parallel_note:
        print("  %s" % field.parallel_note, file=out)
    if field.failed and not args.skip_broken:
        raise CliError("%d of %d faces cannot be meshed, nothing written: %s "
                       "(--skip-broken meshes the others)"
                       % (len(field.failed), len(field.faces), field.failures_message()))
    for fname, why in field.failed:
        print("  skipped %s: %s" % (fname, why), file=out)
    result = _run_mesher(sizingwb, field, args, progress("meshing"))
    late = [fw for fw in result.stats.get("skipped", []) if fw[0] not in dict(field.failed)]
    if late and not args.skip_broken:
        raise CliError("%d of %d faces cannot be meshed, nothing written: %s "
                       "(--skip-broken meshes the others)"
                       % (len(late), len(field.faces),
                          "; ".join(why for _, why in late)))
    for fname, why in late:
        print("  skipped %s: %s" % (fname, why), file=out)
    for fname, why in field.warnings:
        print("  warning %s: %s" % (fname, why), file=out)
    rep = result.quality(order=args.order)
    if getattr(result, "tetrahedra", None) is not None:
        rep["n_tetrahedra"] = int(len(result.tetrahedra))
        rep["mesher"] = args.mesher
    rep["input"] = args.input or "bundled sample part"
    rep["parameters"] = {"global_size": size, "min_size": args.min_size,
                         "max_spanning_angle": args.angle,
                         "proximity": field.proximity,
                         "layers": [{"edges": n, **k} for n, k in layers]}
    rep["field"] = field.summary()
    rep["workers"] = {"build": field.workers, "mesh": result.stats.get("workers", 1)}
    rep["time_s"] = time.perf_counter() - t0
    rep["outputs"] = {"mesh": mesh_path, "report": report_path, "png": png_path}
    node_sizes = result.node_sizes()
    title = ("%s: %d triangles, min angle %.1f deg, mean gamma %.3f"
             % (name, len(result.triangles), rep["min_angle"]["min"], rep["gamma"]["mean"]))

    def write_report(tmp):
        with open(tmp, "w") as f:
            json.dump(_jsonable(rep), f, indent=2)

    if mesh_ext in FE_TYPES:
        from sizingwb import fem

        def write_mesh(tmp):
            fem.write(result, tmp, order=args.order, shape=shape,
                      final_name=os.path.basename(mesh_path))
    else:
        write_mesh = result.write
    _write_all([
        (mesh_path, write_mesh),
        (png_path, lambda tmp: render_mesh_png(tmp, result.points, result.triangles,
                                               node_sizes, title=title)),
        (report_path, write_report),
    ])
    print("  %d nodes, %d triangles; min angle %.1f deg (%.2f %% >= 20), mean gamma %.3f, "
          "%.1f %% of edges within [0.7, 1.4] x target; watertight %s"
          % (rep["n_nodes"], rep["n_triangles"], rep["min_angle"]["min"],
             100 * rep["frac_min_angle_ok"], rep["gamma"]["mean"], 100 * rep["frac_size_ok"],
             rep["watertight"]), file=out)
    print("  wrote %s, %s, %s (%.1f s)" % (mesh_path, report_path, png_path, rep["time_s"]),
          file=out)
    return rep


def _run_mesher(sizingwb, field, args, progress):
    """Our triangulator or Gmsh (``--mesher``); ``--volume`` adds Gmsh's
    tetrahedra (with our mesher: bounded by our surface mesh)."""
    mesher = getattr(args, "mesher", "sizingwb")
    volume = getattr(args, "volume", False)
    workers = getattr(args, "workers", None) or None
    # --order 2 with --volume: tet10 (Gmsh's midside nodes)
    order = getattr(args, "order", 1) if volume else 1
    try:
        if mesher == "gmsh":
            return sizingwb.mesh(field, mesher="gmsh", volume=volume, order=order)
        result = sizingwb.mesh(field, progress=progress, workers=workers)
        if result.stats.get("parallel_note"):
            print("  %s" % result.stats["parallel_note"], file=sys.stdout)
        if volume:
            from sizingwb.gmsh import GmshMeshError, volume_from_surface
            try:
                result = volume_from_surface(result, order=order)
            except GmshMeshError as exc:
                raise CliError("--volume: %s" % exc)
        return result
    except ImportError as exc:
        raise CliError(str(exc))


def _jsonable(x):
    import numpy as np
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _workers(text):
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError("expected a whole number of processes, got %r"
                                         % text)
    if n < 0:
        raise argparse.ArgumentTypeError("must be 0 (every core) or more, got %d" % n)
    return n


def build_parser():
    p = argparse.ArgumentParser(prog="sizingwb", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("mesh", help="mesh a CAD file (or the bundled sample)")
    m.add_argument("input", nargs="?", help="STEP, IGES, BREP or FCStd file")
    m.add_argument("-o", "--output", help="mesh file (.stl, .obj, .ply, or finite-element "
                   ".inp, .unv, .vtu, .vtk, .med, .msh); default out/NAME.stl")
    m.add_argument("--order", type=int, choices=(1, 2), default=1,
                   help="finite-element outputs: 1 = 3-node (S3), 2 = 6-node (S6) "
                        "triangles with midside nodes on the CAD geometry")
    m.add_argument("--size", type=float, help="global element size (model units)")
    m.add_argument("--min-size", type=float, help="smallest size for curvature")
    m.add_argument("--angle", type=float, help="maximum spanning angle in degrees")
    m.add_argument("--layer", action="append",
                   help="boundary layer: EDGE_NAMES:first=..,layers=..,growth=..")
    m.add_argument("--report", help="JSON quality report; default next to the mesh")
    m.add_argument("--png", help="PNG preview; default next to the mesh")
    m.add_argument("--face-budget", type=float, default=600.0, metavar="SECONDS",
                   help="time each face may take to build and to mesh; a face that "
                        "runs out is a named failure (default 600, 0 = no limit)")
    m.add_argument("--no-heal", action="store_true",
                   help="do not repair an invalid shape first (default: Shape.fix, "
                        "sewShape, removeSplitter where safe)")
    m.add_argument("--no-proximity", action="store_true",
                   help="do not refine the edges of faces narrower than the size "
                        "(fewer triangles; slivers on chamfer rings and fillet strips)")
    m.add_argument("--mesher", choices=("sizingwb", "gmsh"), default="sizingwb",
                   help="surface mesher: ours (default) or Gmsh sized by our field")
    m.add_argument("--volume", action="store_true",
                   help="also tetrahedra by Gmsh (with our mesher: inside our surface)")
    m.add_argument("--workers", type=_workers, default=0, metavar="N",
                   help="processes meshing faces at once (default 0: every core when "
                        "the model is big enough; 1: one process; also "
                        "SIZINGWB_WORKERS)")
    m.add_argument("--skip-broken", action="store_true",
                   help="mesh the other faces when some cannot be (the mesh is then "
                        "not closed); default: refuse")
    return p


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "mesh":
            run_mesh(args)
        return 0
    except (CliError, ValueError, TypeError) as exc:
        print("sizingwb: error: %s" % exc, file=sys.stderr)
        return 2
    except ImportError as exc:  # an optional writer (FEM, meshio) is missing
        print("sizingwb: error: %s; nothing written" % exc, file=sys.stderr)
        return 2
    except OSError as exc:
        print("sizingwb: error: cannot write the outputs, nothing written: %s" % exc,
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
