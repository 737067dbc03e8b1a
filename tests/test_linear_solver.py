"""The linear-solver paths (banded, bordered, SuperLU, PARDISO) against scipy's spsolve on
real Newton matrices."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sps
import scipy.sparse.linalg as spla

import piezoancf as pz
from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.la import linear
from piezoancf.la.linear import RETRY_AFTER, LinearSolver, SingularMatrix, pardiso_available
from piezoancf.scene.schema import load_scene_file
from piezoancf.solvers.genalpha import alpha_parameters, iteration_matrix


def plate_problem(n: int, clamp: bool = True, joint: bool = False) -> Problem:
    model = pz.Model(name="linear-solver", analysis="dynamic" if joint else "static")
    plate = model.add_plate(size=(0.3, 0.3), thickness=0.01, mesh=(n, n), quadrature=5,
                            material=pz.Material(young=1e6, poisson=0.3, density=7810.0))
    if clamp:
        model.clamp(plate.edge(x=0.0))
    if joint:
        model.add_joint(plate.node(0.0, 0.0), kind="spherical")
    model.add_load(pz.loads.Gravity((0.0, 0.0, -9.81)))
    if joint:
        model.set_dynamic(t_end=0.01, dt=1e-3)
    return Problem(model.to_scene())


def static_matrix(problem: Problem) -> tuple[sps.csr_matrix, np.ndarray]:
    scales = problem.load_scales(1.0)
    x = problem.prescribed(problem.reference_state(), scales)
    x[problem.free] += 1e-6 * np.sin(np.arange(problem.free.size))  # slightly deformed
    r, jac = problem.residual_and_jacobian(x, np.zeros(problem.n_mult), scales)
    return jac.tocsr(), -r


def pendulum_matrix(n: int = 4) -> tuple[Problem, sps.csr_matrix, np.ndarray]:
    """The dynamic Newton matrix M/(βh²) + K with the spherical joint's three multipliers."""
    problem = plate_problem(n, clamp=False, joint=True)
    _, _, _, beta = alpha_parameters(0.9)
    bp = 1.0 / (beta * 1e-3 ** 2)  # the β' of a step h = 1 ms (order of magnitude)
    scales = problem.load_scales(1.0, 0.0)
    x = problem.prescribed(problem.reference_state(), scales)
    jac = iteration_matrix(problem, x, np.zeros(problem.n_mult), scales, bp)
    rhs = np.cos(np.arange(jac.shape[0]))
    return problem, jac.tocsr(), rhs


def reference(jac: sps.csr_matrix, rhs: np.ndarray) -> np.ndarray:
    """spsolve on the Jacobi-scaled matrix (unscaled, the electric rows are 13 orders
    smaller than the mechanical ones and spsolve loses digits)."""
    d = np.abs(jac.diagonal())
    s = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    scaled = sps.diags(s) @ jac @ sps.diags(s)
    return s * spla.spsolve(scaled.tocsc(), s * rhs)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_banded_path_matches_spsolve() -> None:
    problem = plate_problem(8)
    jac, rhs = static_matrix(problem)
    solver = LinearSolver(choice="auto")
    x = solver.solve(jac, rhs, problem.ordering)
    assert solver.backend == "banded"
    assert rel(x, reference(jac, rhs)) < 1e-10
    # the factorization is reused for another right-hand side
    rhs2 = np.sin(np.arange(rhs.size) * 0.37)
    assert rel(solver.last.solve(rhs2), reference(jac, rhs2)) < 1e-10


def test_bordered_path_on_a_pendulum_matches_spsolve() -> None:
    problem, jac, rhs = pendulum_matrix(4)
    assert problem.n_mult == 3
    solver = LinearSolver(choice="auto")
    x = solver.solve(jac, rhs, problem.ordering)
    assert solver.backend == "bordered"
    assert rel(x, reference(jac, rhs)) < 1e-10
    superlu = LinearSolver(choice="superlu")
    assert rel(x, superlu.solve(jac, rhs, problem.ordering)) < 1e-10
    assert superlu.backend == "superlu"


def coupled_dynamic_matrix(n: int) -> tuple[Problem, sps.csr_matrix, np.ndarray]:
    """The coupled PVDF pendulum's dynamic Newton matrix (paper-4.4 at n×n, h = 1 ms):
    electric unknowns (negative diagonal) and the joint's three multipliers."""
    problem = Problem(load_scene_file("paper-4.4", [f"plate.mesh=[{n}, {n}]"]))
    _, _, _, beta = alpha_parameters(1.0)
    scales = problem.load_scales(0.0, 0.0)
    x = problem.prescribed(problem.reference_state(), scales)
    jac = iteration_matrix(problem, x, np.zeros(problem.n_mult), scales,
                           1.0 / (beta * 1e-3 ** 2)).tocsr()
    return problem, jac, np.cos(np.arange(jac.shape[0]))


def test_electric_matrix_without_the_c_helpers_goes_to_superlu(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the C helpers there is no quasi-definite LDLᵀ: a forced banded choice
    takes the coupled (indefinite) matrix to SuperLU."""
    from piezoancf.fem import kernels

    monkeypatch.setattr(kernels, "c_helpers", lambda: None)
    problem = Problem(load_scene_file("paper-4.1", ["plate.mesh=[4,4]"]))
    jac, rhs = static_matrix(problem)
    solver = LinearSolver(choice="banded")
    x = solver.solve(jac, rhs, problem.ordering)
    assert solver.backend == "superlu"
    assert rel(x, reference(jac, rhs)) < 1e-10


def c_helpers_or_skip() -> tuple:
    from piezoancf.fem import kernels

    helpers = kernels.c_helpers()
    if helpers is None:
        pytest.skip("the C helpers are not built: no quasi-definite LDLᵀ")
    return helpers


def test_quasi_definite_ldlt_reproduces_the_band_matrix() -> None:
    """pz_band_ldlt on a coupled static matrix's scaled band (paper-4.1 at 3×3): the factor
    G and the signs give back the matrix, G diag(sign) Gᵀ = A to round-off (a dense product,
    independent of the factorization), the signs are those of A's diagonal (the
    mechanical unknowns +1, the electric −1), and every solve of the factorization matches
    spsolve."""
    ffi, lib = c_helpers_or_skip()
    problem = Problem(load_scene_file("paper-4.1", ["plate.mesh=[3,3]"]))
    jac, rhs = static_matrix(problem)
    solver = LinearSolver(choice="banded")
    f = solver.factorize(jac, problem.ordering)
    assert f.backend == "banded_ldlt"
    x = f.solve(rhs)
    assert rel(x, reference(jac, rhs)) < 1e-10
    # A in band order, scaled, dense; and G from the factor's band storage
    order, scale = f.order, f.scale
    a = (sps.diags(scale) @ jac @ sps.diags(scale)).toarray()[np.ix_(order, order)]
    n, ld = order.size, f.chol.shape[0]
    g = np.zeros((n, n))
    for j in range(n):
        rows = np.arange(j, min(n, j + ld))
        g[rows, j] = f.chol[rows - j, j]
    assert np.array_equal(f.sign, np.where(np.diag(a) < 0, -1.0, 1.0))
    assert 0 < np.count_nonzero(f.sign < 0) < n
    assert np.max(np.abs(g @ np.diag(f.sign) @ g.T - a)) < 1e-12 * np.max(np.abs(a))
    # the same factorization, one C call for several right-hand sides at once
    b = np.stack([np.cos(np.arange(n)), np.sin(0.3 * np.arange(n))], axis=1)
    assert np.max(np.abs(a @ f._a_solve(b) - b)) < 1e-10


@pytest.mark.parametrize("choice", ["auto", "banded"])
def test_coupled_dynamic_matrix_takes_the_bordered_ldlt(choice: str) -> None:
    """paper-4.4's dynamic matrix (4×4, 6×6): the quasi-definite LDLᵀ of the block without
    the multipliers and the multipliers through the Schur complement, against spsolve;
    PARDISO's pivoting indefinite mode (when installed) gives the same answer."""
    c_helpers_or_skip()
    for n in (4, 6):
        problem, jac, rhs = coupled_dynamic_matrix(n)
        solver = LinearSolver(choice=choice)
        x = solver.solve(jac, rhs, problem.ordering)
        assert solver.backend == "bordered_ldlt" and problem.n_mult == 3
        assert rel(x, reference(jac, rhs)) < 1e-10
        for b in (np.sin(0.37 * np.arange(rhs.size)), np.ones(rhs.size)):
            assert rel(solver.last.solve(b), reference(jac, b)) < 1e-10
        with pytest.raises(SingularMatrix):
            solver.last.solve(np.full(rhs.size, np.nan))
        if pardiso_available():
            pardiso = LinearSolver(choice="pardiso")
            assert rel(pardiso.solve(jac, rhs, problem.ordering), x) < 1e-10
            assert pardiso.backend == "pardiso_bordered"


def test_a_coupled_matrix_that_is_not_quasi_definite_is_refused() -> None:
    """A coupled static matrix whose mechanical block is made indefinite (K_uu − 0.05
    diag(K_uu): its positive diagonal stays, but a pivot turns negative): the LDLᵀ sees the
    flipped sign and refuses it, PARDISO's pivoting mode (or SuperLU) solves it; the next
    RETRY_AFTER factorizations skip the LDLᵀ, then it takes the coupled matrix again."""
    c_helpers_or_skip()
    problem = Problem(load_scene_file("paper-4.1", ["plate.mesh=[4,4]"]))
    jac, rhs = static_matrix(problem)
    d = jac.diagonal()
    shifted = jac.copy()  # the same sparsity pattern: the retry rule is kept per pattern
    rows = np.repeat(np.arange(d.size), np.diff(jac.indptr))
    on_diagonal = (rows == jac.indices) & (jac.data > 0)
    shifted.data[on_diagonal] *= 0.95
    assert np.all(shifted.diagonal()[d > 0] > 0)
    assert_refused_then_retried(shifted, jac, rhs, problem.ordering, "banded_ldlt")


def test_indefinite_mechanical_matrix_falls_back_and_recovers() -> None:
    problem = plate_problem(6)
    jac, rhs = static_matrix(problem)
    # positive diagonal but indefinite: K - 0.05 diag(K) (the scaled K's smallest
    # eigenvalues are far below 0.05)
    shifted = (jac - 0.05 * sps.diags(jac.diagonal())).tocsr()
    assert np.all(shifted.diagonal() > 0)
    assert_refused_then_retried(shifted, jac, rhs, problem.ordering, "banded")


def assert_refused_then_retried(refused: sps.csr_matrix, jac: sps.csr_matrix, rhs: np.ndarray,
                                ordering: np.ndarray | None, path: str) -> None:
    """``refused`` (the same pattern as ``jac``) goes to the pivoting path (PARDISO or
    SuperLU) and is solved right; the next RETRY_AFTER factorizations skip the pivot-free
    ``path``, then it is tried again and takes ``jac``."""
    solver = LinearSolver(choice="auto")
    x = solver.solve(refused, rhs, ordering)
    pivoting = "pardiso" if pardiso_available() else "superlu"
    assert solver.backend == pivoting
    assert rel(x, reference(refused, rhs)) < 1e-10
    for _ in range(RETRY_AFTER):
        solver.factorize(jac, ordering)
        assert solver.backend == pivoting
    x = solver.solve(jac, rhs, ordering)
    assert solver.backend == path
    assert rel(x, reference(jac, rhs)) < 1e-10


def test_singular_plate_is_not_solved_by_the_cholesky() -> None:
    """A free plate's stiffness is singular (positive semidefinite): the Cholesky must not
    return a solution for it."""
    problem = plate_problem(4, clamp=False)
    jac, _ = static_matrix(problem)
    rhs = np.cos(np.arange(jac.shape[0]))  # not orthogonal to the rigid-body motions
    with pytest.raises(SingularMatrix):
        LinearSolver(choice="banded").solve(jac, rhs, problem.ordering)


def test_env_var_forces_the_solver(monkeypatch: pytest.MonkeyPatch) -> None:
    problem = plate_problem(6)
    jac, rhs = static_matrix(problem)
    monkeypatch.setenv("PIEZOANCF_SOLVER", "superlu")
    solver = LinearSolver()
    assert solver.choice == "superlu"
    x = solver.solve(jac, rhs, problem.ordering)
    assert solver.backend == "superlu"
    assert rel(x, reference(jac, rhs)) < 1e-10
    monkeypatch.setenv("PIEZOANCF_SOLVER", "banded")
    solver = LinearSolver()
    x = solver.solve(jac, rhs, problem.ordering)
    assert solver.backend == "banded"
    assert rel(x, reference(jac, rhs)) < 1e-10


def test_bad_env_value_names_the_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PIEZOANCF_SOLVER", "cholmod")
    with pytest.raises(SceneError, match="PIEZOANCF_SOLVER.*auto, superlu, banded, pardiso"):
        LinearSolver()


def test_pardiso_needs_pypardiso(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(linear, "pardiso_available", lambda: False)
    monkeypatch.setenv("PIEZOANCF_SOLVER", "pardiso")
    with pytest.raises(SceneError, match="pypardiso"):
        LinearSolver()


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_path_matches_spsolve() -> None:
    problem = Problem(load_scene_file("paper-4.1", ["plate.mesh=[4,4]"]))
    jac, rhs = static_matrix(problem)
    solver = LinearSolver(choice="pardiso")
    first = solver.factorize(jac, problem.ordering)
    assert solver.backend == "pardiso"
    assert rel(first.solve(rhs), reference(jac, rhs)) < 1e-10
    # a second matrix in the same handle; the first factorization still solves its own
    other = (jac + sps.diags(0.5 * jac.diagonal())).tocsr()
    second = solver.factorize(other, problem.ordering)
    assert rel(second.solve(rhs), reference(other, rhs)) < 1e-10
    assert rel(first.solve(rhs), reference(jac, rhs)) < 1e-10
    # and the bordered pendulum system (multipliers with a zero diagonal)
    problem, jac, rhs = pendulum_matrix(4)
    assert rel(LinearSolver(choice="pardiso").solve(jac, rhs, problem.ordering),
               reference(jac, rhs)) < 1e-10


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_cholesky_path_matches_spsolve() -> None:
    """From PARDISO_MIN_SIZE unknowns a positive definite matrix goes to PARDISO's Cholesky;
    an indefinite one it rejects goes to PARDISO's indefinite mode, and the Cholesky is
    tried again RETRY_AFTER factorizations later."""
    problem = plate_problem(12)
    jac, rhs = static_matrix(problem)
    assert jac.shape[0] >= linear.PARDISO_MIN_SIZE
    solver = LinearSolver(choice="auto")
    first = solver.factorize(jac, problem.ordering)
    assert solver.backend == "pardiso_spd"
    assert rel(first.solve(rhs), reference(jac, rhs)) < 1e-10
    shifted = (jac - 0.05 * sps.diags(jac.diagonal())).tocsr()  # as in the banded test
    x = solver.solve(shifted, rhs, problem.ordering)
    assert solver.backend == "pardiso"
    assert rel(x, reference(shifted, rhs)) < 1e-10
    # the rejected Cholesky overwrote the handle's numbers: the first factorization must
    # still solve its own matrix (it factorizes again)
    assert rel(first.solve(rhs), reference(jac, rhs)) < 1e-10
    for _ in range(RETRY_AFTER):
        solver.factorize(jac, problem.ordering)
        assert solver.backend == "pardiso"
    solver.factorize(jac, problem.ordering)
    assert solver.backend == "pardiso_spd"
    assert solver.backend_counts == {"pardiso_spd": 2, "pardiso": RETRY_AFTER + 1}


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_does_not_solve_the_singular_plate() -> None:
    problem = plate_problem(12, clamp=False)
    jac, _ = static_matrix(problem)
    rhs = np.cos(np.arange(jac.shape[0]))
    with pytest.raises(SingularMatrix):
        LinearSolver(choice="pardiso").solve(jac, rhs, problem.ordering)


def test_scaled_upper_triangle_in_c_and_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """The scaled upper triangle and the asymmetry the Cholesky/PARDISO paths read, from the
    C helper and from its numpy route, against scipy's triu of D A D."""
    from piezoancf.fem import kernels

    problem, jac, _ = pendulum_matrix(4)  # multiplier rows: diagonals the CSR lacks
    jac.sort_indices()
    pattern = linear._pattern(jac, np.arange(jac.shape[0]))
    upper = linear._upper_maps(jac, pattern)
    scale = np.linspace(0.5, 2.0, jac.shape[0])
    expected = sps.triu(sps.diags(scale) @ jac @ sps.diags(scale)).toarray()
    c_route = kernels.c_helpers() is not None
    routes = [False, True] if c_route else [False]
    for use_c in routes:
        if not use_c:
            monkeypatch.setattr(kernels, "c_helpers", lambda: None)
        else:
            monkeypatch.undo()
        values, asym = kernels.scale_upper(jac, upper, scale, pattern.transpose)
        got = sps.csr_matrix((values, upper[1], upper[2]), shape=jac.shape).toarray()
        np.testing.assert_allclose(got, expected, rtol=1e-15, atol=1e-300)
        assert asym <= linear.SYMMETRY_TOL
        # one off-diagonal entry changed: the asymmetry is exactly its scaled change
        k = int(np.flatnonzero(pattern.rows < jac.indices)[7])
        bumped = jac.copy()
        bumped.data[k] += 1e-3 / (scale[pattern.rows[k]] * scale[jac.indices[k]])
        assert kernels.scale_upper(bumped, upper, scale, pattern.transpose)[1] == \
            pytest.approx(1e-3, rel=1e-9)
        assert kernels.scale_upper(bumped, upper, scale, None)[1] == 0.0
    if not c_route:
        pytest.skip("the C kernels are not built: numpy route only")


@pytest.mark.parametrize("bordered", [False, True], ids=["banded", "bordered"])
def test_band_solve_in_c_and_through_lapack(monkeypatch: pytest.MonkeyPatch,
                                            bordered: bool) -> None:
    """A banded (8×8 clamped plate) and a bordered (4×4 pendulum, three multipliers)
    factorization solve several right-hand sides by the C helper's one call and by dpbtrs
    and numpy: each against spsolve on the scaled matrix, and the two routes agree to
    round-off. A non-finite right-hand side is a SingularMatrix on both."""
    from piezoancf.fem import kernels

    if bordered:
        problem, jac, _ = pendulum_matrix(4)
    else:
        problem = plate_problem(8)
        jac, _ = static_matrix(problem)
    n = jac.shape[0]
    rhs = [np.cos(np.arange(n)), np.sin(0.37 * np.arange(n)), np.ones(n)]
    routes = [True, False] if kernels.c_helpers() is not None else [False]
    answers = []
    for use_c in routes:
        if not use_c:
            monkeypatch.setattr(kernels, "c_helpers", lambda: None)
        f = LinearSolver(choice="banded").factorize(jac, problem.ordering)
        assert f.backend == ("bordered" if bordered else "banded")
        assert (getattr(f, "_c_solve", None) is not None) == use_c
        answers.append([f.solve(b) for b in rhs])
        for b, x in zip(rhs, answers[-1], strict=True):
            assert rel(x, reference(jac, b)) < 1e-10
        with pytest.raises(SingularMatrix):
            f.solve(np.full(n, np.nan))
    if len(answers) == 1:
        pytest.skip("the C kernels are not built: the LAPACK route only")
    for x_c, x_lapack in zip(*answers, strict=True):
        assert rel(x_c, x_lapack) < 1e-13


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_cholesky_with_joint_multipliers_matches_spsolve() -> None:
    """A 12×12 pendulum's dynamic matrix (1524 unknowns, three multipliers): PARDISO's
    Cholesky of the positive block and the multipliers through the Schur complement."""
    problem, jac, rhs = pendulum_matrix(12)
    assert jac.shape[0] >= linear.PARDISO_MIN_SIZE and problem.n_mult == 3
    solver = LinearSolver(choice="auto")
    x = solver.solve(jac, rhs, problem.ordering)
    assert solver.backend == "pardiso_spd_bordered"
    assert rel(x, reference(jac, rhs)) < 1e-10
    banded = LinearSolver(choice="banded")
    assert rel(banded.solve(jac, rhs, problem.ordering), x) < 1e-10
    assert banded.backend == "bordered"
    # an indefinite block (the scaled block's smallest eigenvalue is 0.088): rejected by the
    # Cholesky, solved by PARDISO's indefinite mode
    d = jac.diagonal()
    shifted = (jac - 0.2 * sps.diags(np.where(d > 0, d, 0.0))).tocsr()
    x = solver.solve(shifted, rhs, problem.ordering)
    assert solver.backend == "pardiso"
    assert rel(x, reference(shifted, rhs)) < 1e-10


@pytest.mark.skipif(not pardiso_available(), reason="pypardiso is not installed")
def test_pardiso_indefinite_with_joint_multipliers_matches_spsolve() -> None:
    """The coupled PVDF pendulum's dynamic matrix (paper-4.4 at 4×4: electric unknowns make
    it indefinite, three multipliers): PARDISO's indefinite mode on the block without the
    multipliers, the multipliers through the Schur complement (positive: the mechanical
    block of A⁻¹ is positive). Independent route: spsolve; and PARDISO on the whole matrix
    (the path it replaces), whose multipliers' zero pivots it perturbs and refines."""
    problem, jac, rhs = coupled_dynamic_matrix(4)
    solver = LinearSolver(choice="pardiso")
    x = solver.solve(jac, rhs, problem.ordering)
    assert solver.backend == "pardiso_bordered" and problem.n_mult == 3
    assert rel(x, reference(jac, rhs)) < 1e-10
    whole = LinearSolver(choice="pardiso")
    whole._pardiso_bordered = lambda *args: None  # type: ignore[method-assign]
    assert rel(whole.solve(jac, rhs, problem.ordering), x) < 1e-10
    assert whole.backend == "pardiso"


def test_jacobians_on_the_same_index_arrays_are_recognised() -> None:
    """scipy's CSR constructor hands back a new view of the index arrays it is given: two
    matrices built on the same arrays still count as one pattern (``same_array``), a copy
    of the arrays does not (its memory differs), nor does a shorter view."""
    problem = plate_problem(2)
    jac, _ = static_matrix(problem)
    indices, indptr = jac.indices, jac.indptr
    a = sps.csr_matrix((jac.data.copy(), indices, indptr), shape=jac.shape)
    b = sps.csr_matrix((jac.data.copy(), indices, indptr), shape=jac.shape)
    assert linear.same_array(a.indices, b.indices) and linear.same_array(a.indptr, b.indptr)
    assert not linear.same_array(a.indices, indices.copy())
    assert not linear.same_array(a.indices[:-1], b.indices)
