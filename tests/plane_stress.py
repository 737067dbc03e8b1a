"""An independent oracle for in-plane clamped patches: 2D plane-stress finite elements.

Biquadratic (9-node Lagrange) elements with 3×3 Gauss points, written from the textbook
(no code shared with piezoancf). For an open-circuit piezoelectric layer the in-plane
dielectric terms are of relative size (h/L)², so Gauss's law is local, φ = h ē·ε/χ̄33,
and the stiffness is the open-circuit one, c̄ + ēēᵀ/χ̄33.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

_GAUSS = np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 9.0


def _shape(t: float) -> np.ndarray:
    return np.array([t * (t - 1) / 2, 1 - t * t, t * (t + 1) / 2])


def _dshape(t: float) -> np.ndarray:
    return np.array([t - 0.5, -2 * t, t + 0.5])


def clamped_patch_under_traction(stiffness: np.ndarray, length: float, width: float,
                                 traction: float, n: int):
    """u = v = 0 on x = 0, a uniform stress ``traction`` (Pa) along x on the edge x = L;
    n × n elements (a unit thickness: ``stiffness`` is per unit volume).

    Returns ``strain(x, y)``: the Voigt strain [ε_xx, ε_yy, γ_xy] at a point (taken from
    the element to the upper right of element boundaries).
    """
    nn = 2 * n + 1
    dx, dy = length / n, width / n

    def node(i: int, j: int) -> int:
        return i * nn + j

    def b_matrix(a: float, b: float) -> np.ndarray:
        nx = np.outer(_dshape(a) * 2 / dx, _shape(b)).ravel()
        ny = np.outer(_shape(a), _dshape(b) * 2 / dy).ravel()
        out = np.zeros((3, 18))
        out[0, 0::2], out[1, 1::2] = nx, ny
        out[2, 0::2], out[2, 1::2] = ny, nx
        return out

    k_el = sum(b_matrix(a, b).T @ stiffness @ b_matrix(a, b) * wa * wb * dx * dy / 4
               for a, wa in zip(_GAUSS, _WEIGHTS, strict=True)
               for b, wb in zip(_GAUSS, _WEIGHTS, strict=True))

    def element_dofs(ei: int, ej: int) -> np.ndarray:
        nodes = [node(2 * ei + p, 2 * ej + q) for p in range(3) for q in range(3)]
        return np.array([[2 * k, 2 * k + 1] for k in nodes]).ravel()

    rows, cols = [], []
    for ei in range(n):
        for ej in range(n):
            dofs = element_dofs(ei, ej)
            rows.append(np.repeat(dofs, 18))
            cols.append(np.tile(dofs, 18))
    size = 2 * nn * nn
    k = sps.csr_matrix((np.tile(k_el.ravel(), n * n), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(size, size))
    force = np.zeros(size)
    for ej in range(n):  # consistent loads of a quadratic edge: 1/6, 4/6, 1/6
        for q, w in enumerate((1 / 6, 4 / 6, 1 / 6)):
            force[2 * node(nn - 1, 2 * ej + q)] += w * dy * traction
    free = np.ones(size, dtype=bool)
    for j in range(nn):
        free[2 * node(0, j)] = free[2 * node(0, j) + 1] = False
    u = np.zeros(size)
    u[free] = spla.spsolve(k[free][:, free].tocsc(), force[free])

    def strain(x: float, y: float) -> np.ndarray:
        ei, ej = min(int(x / dx), n - 1), min(int(y / dy), n - 1)
        a, b = 2 * (x - ei * dx) / dx - 1, 2 * (y - ej * dy) / dy - 1
        return b_matrix(a, b) @ u[element_dofs(ei, ej)]

    return strain
