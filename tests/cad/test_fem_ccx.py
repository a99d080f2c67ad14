"""End to end with a real solver: the plate with a hole in tension, solved
by CalculiX through FreeCAD FEM's own objects (``sizingwb.femcase``), and
the CLI's ``.inp`` read back by ``Fem.read`` and run by ``ccx``.

The oracle is Heywood's formula Kt_net = 2 + (1 - d/W)^3 = 2.512, not our
own output.  Small meshes only (each ccx run takes a few seconds); the full
graded-vs-uniform study is ``bench/fem_convergence.py``.
"""

import shutil
import subprocess

import numpy as np
import pytest

import sizingwb
from sizingwb import femcase

pytestmark = pytest.mark.skipif(shutil.which("ccx") is None,
                                reason="CalculiX's ccx is absent (apt-get install calculix-ccx)")


@pytest.fixture(scope="module")
def plate(fc):
    return femcase.plate_shape()


@pytest.fixture(scope="module")
def graded(plate):
    """Graded sizing: 2 mm on the hole (boundary layer, growth 1.3), 20 mm
    elsewhere."""
    return sizingwb.mesh(femcase.plate_field(plate, 20.0, hole_size=2.0))


def test_s6_plate_with_hole_matches_heywood_and_s3_is_stiffer(plate, graded, tmp_path):
    kt6, n6 = femcase.solve_plate(graded, 2, str(tmp_path / "s6"), shape=plate)
    kt3, n3 = femcase.solve_plate(graded, 1, str(tmp_path / "s3"), shape=plate)
    print("Kt_net S6 %.4f (%d nodes), S3 %.4f (%d nodes), Heywood %.4f"
          % (kt6, n6, kt3, n3, femcase.KT_HEYWOOD))
    assert abs(kt6 - femcase.KT_HEYWOOD) / femcase.KT_HEYWOOD < 0.05
    # the same triangles with straight, linear elements: too stiff, the
    # peak stress is underestimated
    assert kt3 < 0.95 * kt6
    assert n6 > 3 * n3


def test_graded_sizing_beats_uniform_at_several_times_the_nodes(plate, graded, tmp_path):
    """Graded (4 mm at the hole, 20 mm away) is within 2 % of Heywood; a
    uniform 5 mm mesh with several times the nodes is not (the full curve:
    bench/fem_convergence.py; uniform meshes converge unevenly, as the hole's
    nodes fall: 5 mm gives 4.3 %, 4.5 mm 1.0 %, 4 mm 1.7 % today)."""
    coarse = sizingwb.mesh(femcase.plate_field(plate, 20.0, hole_size=4.0))
    uniform = sizingwb.mesh(femcase.plate_field(plate, 5.0))
    kt_g, n_g = femcase.solve_plate(coarse, 2, str(tmp_path / "g"), shape=plate)
    kt_u, n_u = femcase.solve_plate(uniform, 2, str(tmp_path / "u"), shape=plate)
    err_g = abs(kt_g - femcase.KT_HEYWOOD) / femcase.KT_HEYWOOD
    err_u = abs(kt_u - femcase.KT_HEYWOOD) / femcase.KT_HEYWOOD
    print("graded %d nodes %.2f %%, uniform %d nodes %.2f %%" % (n_g, 100 * err_g, n_u,
                                                                  100 * err_u))
    assert err_g < 0.02 < err_u
    assert n_u > 3 * n_g


def test_cli_inp_reads_back_as_s6_and_ccx_runs_it(fc, plate, tmp_path):
    import json

    from sizingwb import fem
    from sizingwb.cli import main
    brep = str(tmp_path / "plate.brep")
    plate.exportBrep(brep)
    out = str(tmp_path / "plate.inp")
    assert main(["mesh", brep, "-o", out, "--order", "2", "--size", "8"]) == 0
    rep = json.load(open(str(tmp_path / "plate.json")))
    Fem = fem.import_fem()
    fm = Fem.read(out)
    assert fm.NodeCount == rep["n_nodes"] + rep["n_midside_nodes"]
    assert fm.FaceCount == rep["n_triangles"]
    assert fm.TriangleCount == fm.FaceCount and fm.EdgeCount == fm.VolumeCount == 0
    assert all(len(fm.getElementNodes(k)) == 6 for k in (1, fm.FaceCount))
    text = open(out).read()
    assert "TYPE=S6" in text and "*ELSET, ELSET=Face1" in text
    edges = femcase.plate_edges(plate)
    assert "*NSET, NSET=Edge%d" % edges["left"] in text
    # a complete CalculiX deck around the mesh file, using its node sets
    deck = tmp_path / "job.inp"
    deck.write_text(
        "*INCLUDE, INPUT=plate.inp\n"
        "*MATERIAL, NAME=STEEL\n*ELASTIC\n210000, 0.3\n"
        "*SHELL SECTION, ELSET=Eall, MATERIAL=STEEL\n1.0\n"
        "*BOUNDARY\nEdge{l}, 1, 1\nEdge{l}, 3, 3\nEdge{r}, 3, 3\nEdge{b}, 2, 2\n"
        "*STEP\n*STATIC\n*CLOAD\nEdge{r}, 1, 10.0\n"
        "*NODE FILE\nU\n*EL FILE\nS\n*END STEP\n".format(l=edges["left"], r=edges["right"],
                                                         b=edges["bottom"]))
    run = subprocess.run(["ccx", "-i", "job"], cwd=str(tmp_path), capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr
    assert "Job finished" in run.stdout
    frd = (tmp_path / "job.frd").read_text()
    assert "STRESS" in frd and "DISP" in frd
    # the displacements are finite and the plate stretches along +x
    disp = []
    block = frd.split("DISP", 1)[1].split(" -3", 1)[0]
    for line in block.splitlines():
        if line.startswith(" -1"):
            disp.append(float(line[13:25]))
    assert len(disp) > 0 and np.all(np.isfinite(disp)) and max(disp) > 0
