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


@pytest.mark.parametrize("make", [coupled_problem, joint_problem])
def test_force_gather_matches_an_element_by_element_sum(make) -> None:
    """The full force vector from element forces (and the inertia M v̇_e on each element's
    mechanical coordinates) against a loop over elements with np.add.at, on the backend in
    use (C when built) and on the numpy route."""
    problem = make()
    rng = np.random.default_rng(11)
    ne, nd = problem.elem_dofs.shape
    f = rng.standard_normal((ne, nd))
    vdot = rng.standard_normal(problem.n_full)
    mass = problem._mass_matrix()  # the plate's element mass (also where inertia is off)
    expected = {False: np.zeros(problem.n_full), True: np.zeros(problem.n_full)}
    for e in range(ne):
        dofs = problem.elem_dofs[e]
        np.add.at(expected[False], dofs, f[e])
        inertia = np.zeros(nd)
        inertia[:problem.n_mech] = mass @ vdot[dofs[:problem.n_mech]]
        np.add.at(expected[True], dofs, f[e] + inertia)
    before = f.copy()
    for backend in (problem.backend, Backend("python", "test")):
        for with_inertia in (False, True):
            got = backend.element_forces(problem._elem_dofs32, f, problem.n_full, mass,
                                         vdot if with_inertia else None)
            scale = np.max(np.abs(expected[with_inertia]))
            assert np.max(np.abs(got - expected[with_inertia])) <= 1e-13 * scale
        assert np.array_equal(f, before)  # the element forces are left as they are


def test_kinetic_energy_element_by_element_is_the_global_mass_form() -> None:
    """½ vᵀ M v from the element masses (what the energy audit evaluates every step)
    against the assembled sparse mass matrix, for a random velocity on a plate on a joint."""
    from piezoancf.solvers.genalpha import mass_matrix

    problem = joint_problem()
    v = np.random.default_rng(4).standard_normal(problem.n_full)
    expected = 0.5 * float(v @ (mass_matrix(problem) @ v))
    assert problem.kinetic_energy(v) == pytest.approx(expected, rel=1e-13)


def test_increment_size_in_c_and_numpy(monkeypatch) -> None:
    """Newton's increment measures (largest share, 2-norm in the fields' units, all below
    the tolerance) from the C helper and from numpy, against their definitions."""
    from piezoancf.solvers import newton

    rng = np.random.default_rng(2)
    units = rng.uniform(0.1, 2.0, 50)
    d = 1e-9 * rng.standard_normal(50)
    tol = float(np.max(np.abs(d) / units)) * 1.0000001  # every increment just below
    cases = [(d, True)]
    over = d.copy()
    over[17] = 2 * tol * units[17]  # one increment above
    cases.append((over, False))
    nan = d.copy()
    nan[3] = np.nan  # a NaN is never below
    cases.append((nan, False))
    routes = [True, False] if newton.c_helpers() is not None else [False]
    for use_c in routes:
        if not use_c:
            monkeypatch.setattr(newton, "c_helpers", lambda: None)
        for inc, below in cases:
            largest, norm, ok = newton.increment_size(inc, units, tol)
            assert ok is below
            if np.all(np.isfinite(inc)):
                assert largest == pytest.approx(np.max(np.abs(inc) / units), rel=1e-15)
                assert norm == pytest.approx(np.linalg.norm(inc / units), rel=1e-14)
    if len(routes) == 1:
        pytest.skip("the C kernels are not built: the numpy route only")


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
