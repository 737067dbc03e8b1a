"""The global Newton matrix against independent routes: a dense element-by-element
assembly, the numpy scatter, and central finite differences of the global residual."""

from __future__ import annotations

import numpy as np
import pytest

import piezoancf as pz
from piezoancf.fem import assembly as problem_module
from piezoancf.fem.assembly import Problem
from piezoancf.fem.kernels import Backend
from piezoancf.scene.schema import load_scene_file


def coupled_problem() -> Problem:
    """paper-4.1 (coupled, in-plane: z coordinates and clamps drop entries) at 3×3."""
    return Problem(load_scene_file("paper-4.1", ["plate.mesh=[3,3]"]))


def joint_problem() -> Problem:
    """A plate on a spherical joint (multiplier rows) with a clamped edge node set."""
    model = pz.Model(name="assembly", analysis="dynamic")
    plate = model.add_plate(size=(0.3, 0.2), thickness=0.01, mesh=(3, 2), quadrature=3,
                            material=pz.Material(young=1e6, poisson=0.3, density=7810.0))
    model.add_joint(plate.node(0.0, 0.0), kind="spherical")
    model.add_load(pz.loads.Gravity((0.0, 0.0, -9.81)))
    model.set_dynamic(t_end=0.01, dt=1e-3)
    return Problem(model.to_scene())


def edge_moment_problem() -> Problem:
    """A clamped strip with an edge moment (its own 36×36 kernel, scattered on the edge's
    elements only), 7 elements so the assembly runs in more than one chunk of 4."""
    model = pz.Model(name="assembly-moment")
    plate = model.add_plate(size=(0.7, 0.1), thickness=0.01, mesh=(7, 1), quadrature=3,
                            material=pz.Material(young=1e6, poisson=0.3, density=1.0))
    model.clamp(plate.edge(x=0.0))
    model.add_load(pz.loads.EdgeMoment(plate.edge(x=0.7), 1e-3, (0.0, 1.0, 0.0)))
    return Problem(model.to_scene())


def deformed_state(problem: Problem) -> tuple[np.ndarray, np.ndarray, dict[int, float]]:
    scales = problem.load_scales(1.0)
    x = problem.prescribed(problem.reference_state(), scales)
    rng = np.random.default_rng(3)
    x[problem.free] += 1e-3 * rng.standard_normal(problem.free.size)
    lam = rng.standard_normal(problem.n_mult)
    return x, lam, scales


@pytest.mark.parametrize("make", [coupled_problem, joint_problem])
def test_scatter_matches_a_dense_element_by_element_assembly(make, monkeypatch) -> None:
    monkeypatch.setattr(problem_module, "ASSEMBLY_CHUNK", 4)  # several chunks, a short last
    problem = make()
    x, lam, scales = deformed_state(problem)
    _, jac = problem.residual_and_jacobian(x, lam, scales)
    f_el, k_el = problem.element_arrays(x)
    k_el = k_el.copy()
    n = problem.n_unknowns
    dense = np.zeros((n, n))
    loc = problem.full_to_free[problem.elem_dofs]
    for e in range(loc.shape[0]):
        kept = np.flatnonzero(loc[e] >= 0)
        dense[np.ix_(loc[e, kept], loc[e, kept])] += k_el[e][np.ix_(kept, kept)]
    for m, dof in enumerate(problem.full_to_free[problem.joint_dofs]):  # Φ_q and Φ_qᵀ
        dense[problem.free.size + m, dof] += 1.0
        dense[dof, problem.free.size + m] += 1.0
    scale = np.max(np.abs(dense))
    assert np.max(np.abs(jac.toarray() - dense)) <= 1e-13 * scale
    # the numpy route of the scatter (the python backend's) gives the same data
    data = np.zeros(jac.nnz)
    numpy_route = Backend("python", "test")
    numpy_route.scatter_upper(problem._scatter, k_el, data)
    numpy_route.copy_entries(*problem._mirror, data)
    data[problem._joint_positions] += problem._joint_values
    assert np.max(np.abs(data - jac.data)) <= 1e-13 * scale


# measured max |fd − exact|: coupled 3.5e-10 (round-off, ~10× margin), edge moment 2.0e-7
# (truncation of the strip's stretch, ~3×)
@pytest.mark.parametrize("make, bound", [(coupled_problem, 3.5e-9), (edge_moment_problem, 6e-7)])
def test_newton_matrix_is_the_derivative_of_the_residual(make, bound, monkeypatch) -> None:
    """Central differences of R, compared in the Jacobi-scaled unknowns (d = 1/sqrt|K_ii|:
    mechanical and electric entries of one size, ≤ 1): step h = 2e-5 in those units, so
    truncation (∝ h²; 5e-6 measured at h = 1e-4 on the clamped strip's free stretch r_x,x)
    and round-off (∝ 1e-16/h) both stay below the bound."""
    monkeypatch.setattr(problem_module, "ASSEMBLY_CHUNK", 4)
    problem = make()
    x, lam, scales = deformed_state(problem)
    _, jac = problem.residual_and_jacobian(x, lam, scales)
    jac = jac.toarray()
    d = 1.0 / np.sqrt(np.abs(np.diag(jac)[:problem.free.size]))
    rng = np.random.default_rng(5)
    h = 2e-5
    for col in rng.choice(problem.free.size, size=min(12, problem.free.size), replace=False):
        xp, xm = x.copy(), x.copy()
        xp[problem.free[col]] += h * d[col]
        xm[problem.free[col]] -= h * d[col]
        rp, _ = problem.residual_and_jacobian(xp, lam, scales, want_k=False)
        rm, _ = problem.residual_and_jacobian(xm, lam, scales, want_k=False)
        fd = (rp - rm)[:problem.free.size] / (2 * h) * d
        exact = d * jac[:problem.free.size, col] * d[col]
        assert np.max(np.abs(fd - exact)) <= bound
