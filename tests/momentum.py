"""The momentum balance of a whole plate, an oracle for the joint multipliers.

Summed over all position coordinates the internal forces cancel (translation invariance),
so for a plate held only by a spherical joint m a_cm = F_ext − λ (the residual carries
+λ at the joint's coordinates: λ is minus the joint's force on the plate). The centre of
mass is integrated here from the position field by quadrature, independent of the mass
matrix, and differenced in time.
"""

from __future__ import annotations

import numpy as np

from piezoancf.fem.assembly import Problem
from piezoancf.fem.quadrature import area_rule


def centre_of_mass(problem: Problem, x: np.ndarray) -> np.ndarray:
    """∫ r dA / A by 4×4 Gauss quadrature of the interpolated position field (exact for the
    element's cubic field; uniform ρ h)."""
    mesh = problem.mesh
    rule = area_rule(4, mesh.dx, mesh.dy)
    q, _ = problem.nodal(x)
    coeffs = q[mesh.elements].reshape(mesh.n_elements, 12, 3)  # value rows of the 12 functions
    return np.einsum("q,qk,ekc->c", rule.wq, rule.tab[:, 0], coeffs) / (mesh.length * mesh.width)


def plate_mass(problem: Problem) -> float:
    plate = problem.scene.plate
    return problem.material.density * plate.thickness * plate.length * plate.width


def centre_accelerations(problem: Problem, t, xs) -> tuple[np.ndarray, np.ndarray]:
    """Centre-of-mass positions at every output time and their central second differences
    (at the interior times; uniform output steps)."""
    t = np.asarray(t)
    h = t[1] - t[0]
    assert np.allclose(np.diff(t), h, rtol=1e-9), "output times must be uniform"
    xc = np.array([centre_of_mass(problem, x) for x in xs])
    return xc, (xc[2:] - 2.0 * xc[1:-1] + xc[:-2]) / h**2


def impulse_balance_error(problem: Problem, t, vs, lams, gravity) -> tuple[float, float]:
    """Largest |P(t) − P(0) − (F_ext t − ∫ λ dt)| (trapezoidal ∫) and max |P|, P = m v_cm the
    plate's momentum (the velocity field integrated by the same quadrature)."""
    t = np.asarray(t)
    mass = plate_mass(problem)
    p = mass * np.array([centre_of_mass(problem, v) for v in vs])
    lam = np.asarray(lams)
    impulse = np.concatenate([np.zeros((1, 3)),
                              np.cumsum(0.5 * np.diff(t)[:, None] * (lam[1:] + lam[:-1]), axis=0)])
    expected = mass * np.asarray(gravity)[None, :] * (t - t[0])[:, None] - impulse
    return float(np.max(np.abs(p - p[0] - expected))), float(np.max(np.abs(p)))
