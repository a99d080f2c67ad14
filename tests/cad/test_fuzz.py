"""A seeded fuzz suite of generated CAD (issue 10): 60 shapes from
:func:`sizingwb.cad.fuzz.random_shape` (booleans of random primitives,
fillets, chamfers, trimmed BSpline patches, tiny edges, slivers), each sized
and meshed at h = diagonal / 10, min h / 100, phi = 30 degrees.

Every shape must build and mesh without an exception escaping, with no face
failed or skipped, and give a valid mesh (no non-manifold edge, no flipped or
zero-area triangle, checked against each face's own outward normal); a
closed solid must mesh watertight and consistently oriented.
``bench/fuzz.py`` runs 1000 of them with a report by reason.
"""

import numpy as np
import pytest

Part = pytest.importorskip("Part")

import sizingwb  # noqa: E402
from sizingwb.cad.fuzz import KINDS, mesh_problems, random_shape  # noqa: E402
from sizingwb.core import quality as q  # noqa: E402

SEEDS = list(range(60))


def test_generator_covers_every_kind():
    kinds = set()
    for seed in SEEDS:
        desc, shape = random_shape(np.random.default_rng(seed))
        assert shape.Faces and shape.isValid(), desc
        kinds.add(desc.split(":")[0])
    assert kinds == set(KINDS)


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_shape_meshes_validly(seed):
    desc, shape = random_shape(np.random.default_rng(seed))
    h = shape.BoundBox.DiagonalLength / 10.0
    field = sizingwb.SizingField(shape, h, min_size=h / 100.0, max_spanning_angle=30.0,
                                 face_budget=120.0).build()
    assert field.failed == [], (desc, field.failed)
    res = sizingwb.mesh(field)
    assert res.stats["skipped"] == [], (desc, res.stats["skipped"])
    assert mesh_problems(res) == [], desc
    if shape.Solids and sum(len(s.Faces) for s in shape.Solids) == len(shape.Faces):
        assert q.is_watertight(res.triangles), desc
        assert q.is_consistently_oriented(res.triangles), desc
