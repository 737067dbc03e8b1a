"""Checks of a state or a set-up that turn a would-be garbage result into a clear error:
inverted (collapsed or folded) elements, rigid-body motion no bc holds."""

from __future__ import annotations

import numpy as np

from .problem import Problem

#: a converged state whose area stretch sqrt(det a_ab) (= |r_x × r_y|) falls below this at a
#: Gauss point is a collapsed (inverted) element, not a result
MIN_AREA_STRETCH = 1e-3


def gauss_normals(problem: Problem, x: np.ndarray) -> np.ndarray:
    """``n = r_x × r_y`` at every element's Gauss points: shape (elements, points, 3)."""
    e = x[problem.mech_dofs].reshape(-1, 12, 3)
    tab = problem.rule.tab
    rx = tab[:, 1, :] @ e  # (points, 12) @ (elements, 12, 3): batched BLAS, not einsum
    ry = tab[:, 2, :] @ e
    return np.cross(rx, ry)


def inverted_element(problem: Problem, x: np.ndarray, x_prev: np.ndarray) -> str | None:
    """What is wrong, naming the element, when the state ``x`` is collapsed or folded.

    Collapsed: |n| = sqrt(det a_ab) ≤ MIN_AREA_STRETCH at a Gauss point (stretch → 0; a
    Green–Lagrange material does not resist that). Folded: n turned against its direction
    in the previous converged state ``x_prev`` (n·n_prev ≤ 0; a load step cannot
    legitimately turn a material element by 90° or more).
    """
    n = gauss_normals(problem, x)
    n_prev = gauss_normals(problem, x_prev)
    area = np.linalg.norm(n, axis=2)
    turn = (n * n_prev).sum(axis=2)
    bad = ~np.isfinite(area) | (area <= MIN_AREA_STRETCH) | (turn <= 0.0)
    if not bad.any():
        return None
    elem = int(np.flatnonzero(bad.any(axis=1))[0])
    count = int(bad.any(axis=1).sum())
    cx, cy = problem.mesh.nodes[problem.mesh.elements[elem]].mean(axis=0)
    collapsed = bool((area[elem] <= MIN_AREA_STRETCH).any()) or not np.isfinite(area[elem]).all()
    why = (f"collapsed: area stretch sqrt(det a) = {np.nanmin(area[elem]):.3g} at a Gauss point "
           "(stretch → 0: the Green–Lagrange material does not resist it)" if collapsed else
           "folded: its normal turned against the previous load step's (if the plate really "
           "turns that far in one load step, use more steps)")
    return (f"element {elem} (centre x = {cx:.4g} m, y = {cy:.4g} m; {count} element(s) in "
            f"all) inverted, {why}; not a result")



def rigid_body_modes(problem: Problem, tol: float = 1e-8) -> list[str]:
    """The rigid-body motions no bc or joint holds (a plate that is not held), by name.

    The six infinitesimal rigid motions (δr = t; δr = ω×r, δr_α = ω×r_α), restricted to the
    free unknowns, are applied to the tangent at the reference state in the symmetrically
    scaled unknowns (‖D K v‖∞ / ‖v/D‖∞) and to the joints (‖Φ_q v‖∞ / ‖v‖∞); the
    combinations with a zero singular value are free. Measured: ≤ 1e-13 for a free motion,
    ≥ 1e-4 for a held one (clamped h/L = 1e-4 strips and 40×40 meshes included). A
    combination (a rotation about a pinned point) is found too.
    """
    p = problem
    free_mech = np.zeros((p.mesh.n_nodes, p.ndpn), dtype=bool)
    free_mech.reshape(-1)[p.free] = True
    if (~free_mech[:, :9]).all(axis=1).any():
        # a node whose position and both slopes are all prescribed holds every rigid motion
        # (ω × r_x = ω × r_y = 0 gives ω = 0): no need for the assembly below
        return []
    scales = p.load_scales(0.0, 0.0)
    x = p.prescribed(p.reference_state(), scales)
    _, jac = p.residual_and_jacobian(x, np.zeros(p.n_mult), scales)
    n_free = p.free.size
    k = jac[:n_free, :n_free].tocsr()
    d = np.abs(k.diagonal())
    s = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    q = x.reshape(p.mesh.n_nodes, p.ndpn)[:, :9].reshape(-1, 3, 3)  # r, r_x, r_y per node
    size = max(p.mesh.length, p.mesh.width)
    columns, basis, norms = [], [], []
    for j in range(6):
        e = np.eye(3)[j % 3]
        mode = np.zeros((p.mesh.n_nodes, p.ndpn))
        mode[:, :9] = (np.concatenate([e, 0 * e, 0 * e]) if j < 3
                       else np.cross(e, q).reshape(-1, 9) / size)
        v = mode.ravel()
        vf = v[p.free]
        if np.abs(vf).max() <= 1e-12 * np.abs(v).max():
            continue  # every coordinate it moves is fixed (or dropped by the model)
        held = v[p.joint_dofs] / np.abs(v).max() if p.n_mult else np.zeros(0)
        norms.append(np.abs(vf / s).max())
        columns.append(np.concatenate([s * (k @ vf) / norms[-1], held]))
        basis.append(j)
    if not columns:
        return []
    _, sv, vt = np.linalg.svd(np.array(columns).T, full_matrices=False)
    null = vt[sv <= tol].T / np.array(norms)[:, None]  # back to the motions' coefficients
    if not null.size:
        return []
    null, _ = np.linalg.qr(null)  # orthonormal basis of the free combinations
    names = ("translation along x", "translation along y", "translation along z",
             "rotation about x", "rotation about y", "rotation about z")
    free = [names[j] for i, j in enumerate(basis)
            if np.linalg.norm(null @ (null.T @ np.eye(len(basis))[i]) - np.eye(len(basis))[i])
            <= 1e-6]
    if len(free) < null.shape[1]:
        extra = null.shape[1] - len(free)
        free.append(f"{extra} {'more ' if free else ''}rotation{'s' if extra > 1 else ''} "
                    "about a held point")
    return free



def load_value(problem: Problem, i: int, factor: float) -> str:
    """The i-th load's magnitude at a load factor, for messages (``q = 2.3 C/m^2``)."""
    load = problem.scene.loads[i]
    for name, unit in (("value", ""), ("moment", " N m"), ("force", " N"),
                       ("traction", " Pa"), ("g", " m/s^2")):
        v = getattr(load, name, None)
        if v is not None:
            v = np.asarray(v, dtype=float) * factor
            shown = f"{float(v):.6g}" if v.ndim == 0 else "[" + ", ".join(f"{c:.6g}" for c in v) + "]"
            return f"{load.kind} {name} = {shown}{unit}"
    return f"{load.kind} × {factor:.6g}"
