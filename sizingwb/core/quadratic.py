"""Second-order (6-node) triangles: shape functions and the scaled Jacobian.

Node order (FreeCAD's, Gmsh's and CalculiX's S6): the corners n1, n2, n3,
then the midside nodes n12, n23, n31.  Reference triangle (xi, eta):
n1 = (0, 0), n2 = (1, 0), n3 = (0, 1).

Pure numpy (no FreeCAD); world coordinates in, dimensionless ratios out.
"""

import numpy as np

__all__ = ["shape_derivatives", "sample_points", "jacobians", "scaled_jacobian"]


def shape_derivatives(xi, eta):
    """dN/dxi and dN/deta of the six quadratic shape functions at the
    reference points (xi, eta) (arrays of shape (k,)); returns two (k, 6)
    arrays in the node order n1, n2, n3, n12, n23, n31."""
    xi = np.asarray(xi, dtype=float)
    eta = np.asarray(eta, dtype=float)
    l1 = 1.0 - xi - eta
    zero = np.zeros_like(xi)
    dxi = np.stack([1.0 - 4.0 * l1, 4.0 * xi - 1.0, zero,
                    4.0 * (l1 - xi), 4.0 * eta, -4.0 * eta], axis=1)
    deta = np.stack([1.0 - 4.0 * l1, zero, 4.0 * eta - 1.0,
                     -4.0 * xi, 4.0 * xi, 4.0 * (l1 - eta)], axis=1)
    return dxi, deta


def sample_points(order=4):
    """The (k, 2) reference points of the triangular lattice of ``order``
    (order 4: 15 points, the corners, midsides and interior points)."""
    pts = [(i / order, j / order) for j in range(order + 1) for i in range(order + 1 - j)]
    return np.array(pts, dtype=float)


def jacobians(p6, samples=None):
    """Jacobian determinants (m, k) of 6-node triangles ``p6`` (m, 6, 3)
    (world) at the reference ``samples`` (k, 2) (default: the order-4
    lattice): (x_xi x x_eta) . n, n the unit normal of the straight
    triangle of the corners, so a curved element folded over itself gives
    a negative value.  Units: world area per reference area."""
    p6 = np.asarray(p6, dtype=float)
    s = sample_points() if samples is None else np.asarray(samples, dtype=float)
    dxi, deta = shape_derivatives(s[:, 0], s[:, 1])
    gx = np.einsum("kn,mnd->mkd", dxi, p6)
    ge = np.einsum("kn,mnd->mkd", deta, p6)
    c = p6[:, :3]
    n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    ln = np.linalg.norm(n, axis=1)
    n = n / np.where(ln > 0, ln, 1.0)[:, None]
    return np.einsum("mkd,md->mk", np.cross(gx, ge), n)


def scaled_jacobian(p6, samples=None):
    """(m,) minimum over the element of the Jacobian determinant divided by
    its maximum (see :func:`jacobians`): 1 for a straight-sided element,
    smaller as its midside nodes distort it, <= 0 when it is inverted
    (a curved element folded over).  Zero-area corner triangles give NaN."""
    j = jacobians(p6, samples)
    jmax = j.max(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(jmax > 0, j.min(axis=1) / jmax, np.where(j.min(axis=1) < 0, -1.0, np.nan))
    return out
