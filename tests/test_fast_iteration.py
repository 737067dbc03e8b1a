"""A dynamic step's single calls into the C helpers against the general numpy routes they
replace: a Newton iteration's residual and move (``pz_residual``, ``pz_newmark_move``: the
same residuals, states, units and stopping decisions, and the same dynamic runs) and the
per-step element check (``pz_gauss_normals``, ``pz_inverted_points``)."""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.fem import kernels
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_dict, load_scene_file
from piezoancf.solvers import genalpha, newton
from piezoancf.solvers.genalpha import solve_dynamic


def c_helpers_or_skip() -> None:
    if kernels.c_helpers() is None:
        pytest.skip("the C helpers are not built: the numpy routes only")


def pendulum(mesh: tuple[int, int] = (3, 3), t_end: float = 0.02) -> Problem:
    """A steel plate pendulum on a spherical joint (mechanical only)."""
    data = {
        "analysis": "dynamic",
        "material": {"young": 1e6, "poisson": 0.3, "density": 7810.0},
        "plate": {"length": 0.3, "width": 0.3, "thickness": 0.01, "mesh": list(mesh)},
        "load": [{"kind": "gravity", "g": [0.0, 0.0, -9.81]}],
        "joint": [{"kind": "spherical", "at": {"x": 0.0, "y": 0.0}}],
        "dynamic": {"t_end": t_end, "dt": 1e-3, "rho_inf": 0.9},
    }
    return Problem(load_scene_dict(data))


def coupled_pendulum(t_end: float = 0.02) -> Problem:
    """paper-4.4 at 3×3: the coupled kernel, the potentials as unknowns, a joint."""
    return Problem(load_scene_file("paper-4.4", ["plate.mesh=[3, 3]",
                                                 f"dynamic.t_end={t_end}"]))


def deformed_state(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A state away from the reference (every free coordinate moved, potentials of a few
    volts), multipliers and a v̇ that are not zero."""
    rng = np.random.default_rng(7)
    x = problem.reference_state()
    moved = rng.normal(size=problem.free.size)
    x[problem.free] += np.where(problem.free_is_electric, 3.0 * moved, 1e-3 * moved)
    lam = rng.normal(size=problem.n_mult)
    vdot = rng.normal(size=problem.n_full)
    return x, lam, vdot


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum], ids=["mechanical", "coupled"])
def test_residual_in_one_call_is_the_general_route(make) -> None:
    """R and the full force vector by ``pz_residual`` against the general route (numpy's
    gather, the kernel wrapper, the force sum, the loads in Python), with and without the
    inertia, at a deformed state: equal to round-off."""
    c_helpers_or_skip()
    problem = make()
    assert problem._fast_residual is not None
    x, lam, vdot = deformed_state(problem)
    scales = problem.load_scales(1.0, 0.0)
    for inertia in (None, vdot):
        fast, _ = problem.residual_and_jacobian(x, lam, scales, want_k=False, inertia=inertia)
        fast_full = problem._last_full_force
        kept, problem._fast_residual = problem._fast_residual, None
        general, _ = problem.residual_and_jacobian(x, lam, scales, want_k=False,
                                                   inertia=inertia)
        problem._fast_residual = kept
        size = np.max(np.abs(general))
        assert np.max(np.abs(fast - general)) <= 1e-13 * size
        assert np.max(np.abs(fast_full - problem._last_full_force)) <= 1e-13 * size


def bimorph() -> Problem:
    """The series PVDF bimorph: one laminate kernel over two potential fields (static)."""
    return Problem(load_scene_file("bimorph-actuator", []))


@pytest.mark.parametrize("make", [bimorph], ids=["laminate"])
def test_residual_in_one_call_on_a_laminate(make) -> None:
    """The same on a two-layer section's laminate kernel (e_E: both layers' potentials)."""
    test_residual_in_one_call_is_the_general_route(make)


def test_residual_in_one_call_only_where_it_applies() -> None:
    """Problems the helper does not cover keep the general route: the numpy kernels, and
    an edge moment (a kernel on the edge elements besides the plate's)."""
    c_helpers_or_skip()
    assert pendulum()._fast_residual is not None
    assert Problem(load_scene_file("hard-rollup", []))._fast_residual is None
    data = {
        "analysis": "dynamic",
        "material": {"young": 1e6, "poisson": 0.3, "density": 7810.0},
        "plate": {"length": 0.3, "width": 0.3, "thickness": 0.01, "mesh": [2, 2]},
        "load": [{"kind": "gravity", "g": [0.0, 0.0, -9.81]}],
        "dynamic": {"t_end": 0.01, "dt": 1e-3},
    }
    assert Problem(load_scene_dict(data), "python")._fast_residual is None


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum], ids=["mechanical", "coupled"])
def test_newmark_move_in_one_call_is_the_numpy_route(make) -> None:
    """A step's move by ``pz_newmark_move`` against the numpy route: x, v, v̇, λ and the
    fields' units at the new iterate (potentials by |φ|, multipliers by |λ|) to round-off,
    and the stopping test's decision the same on both sides of the tolerance."""
    c_helpers_or_skip()
    problem = make()
    integ = genalpha._Integrator(problem, 0.9, 1e-10, 20, genalpha.DynamicResult())
    assert integ.fast_move is not None
    x, lam, _ = deformed_state(problem)
    v = np.random.default_rng(3).normal(size=problem.n_full)
    h = 1e-3
    am, af, gamma, beta = integ.alpha_m, integ.alpha_f, integ.gamma, integ.beta
    bp, gp = (1.0 - am) / (h * h * beta * (1.0 - af)), gamma / (h * beta)
    y = np.random.default_rng(5).normal(size=problem.n_unknowns) * 1e-4
    fast = genalpha._Step(integ, x, v, lam, problem.load_scales(1.0, h), bp, gp)
    slow = genalpha._Step(integ, x, v, lam, problem.load_scales(1.0, h), bp, gp)
    slow._mover = None
    for alpha in (1.0, 0.25):
        fast.move(y, alpha)
        slow.move(y, alpha)
        for a, b in ((fast.x, slow.x), (fast.v, slow.v), (fast.vdot, slow.vdot),
                     (fast.lam, slow.lam), (fast.increment_scales(), slow.increment_scales())):
            assert np.max(np.abs(a - b)) <= 1e-14 * max(np.max(np.abs(b)), 1.0)
    slow.move(y, 1.0)  # the units where the full step leads
    tol = float(np.max(np.abs(y) / slow.increment_scales()))  # the largest share
    for t, expected in ((tol * (1 + 1e-9), True), (tol * (1 - 1e-9), False)):
        assert fast.move_and_test(y, t) is expected
        assert newton._move_and_test(slow, y, t) is expected  # moved, then numpy's test
    y[0] = np.nan
    assert fast.move_and_test(y, 1e300) is False


@pytest.mark.parametrize("make", [pendulum, coupled_pendulum], ids=["mechanical", "coupled"])
def test_a_run_with_the_single_calls_is_the_run_without(make, monkeypatch) -> None:
    """20 steps with both helpers against the same run on the general routes: the same
    states to the Newton tolerance (1e-10 per field; measured 4e-13; the helpers fuse multiply-adds the
    numpy route rounds twice, so an increment at the tolerance can take one iteration more
    on one side) and the same work within a tenth."""
    c_helpers_or_skip()
    runs = {}
    for fast in (True, False):
        problem = make()
        if not fast:
            problem._fast_residual = None
            monkeypatch.setattr(genalpha._Integrator, "_make_fast_move", lambda self: None)
        runs[fast] = solve_dynamic(problem, progress=False)
        monkeypatch.undo()
    a, b = runs[True], runs[False]
    assert abs(a.newton_iterations - b.newton_iterations) <= 0.1 * b.newton_iterations
    problem = make()
    units = problem.increment_scales(problem.reference_state(), np.zeros(problem.n_mult))
    for xa, xb in zip(a.x, b.x, strict=True):
        gap = np.abs(xa - xb)[problem.free] / units[:problem.free.size]
        assert gap.max() <= 1e-10  # the Newton tolerance, in the fields' units


def test_gauss_normals_and_the_inverted_test_in_c_and_numpy(monkeypatch) -> None:
    """The per-step element check's two C calls (``pz_gauss_normals``,
    ``pz_inverted_points``) against the numpy routes: the normals at a deformed state to
    round-off, no element inverted there, and a collapsed point (n scaled to 1e-4 of
    itself), a folded one (n against the previous n) and a NaN each named by both routes
    with the same message."""
    c_helpers_or_skip()
    from piezoancf.solvers import checks

    problem = pendulum((3, 3))
    x, _, _ = deformed_state(problem)
    fast = checks.gauss_normals(problem, x)
    monkeypatch.setattr(checks, "c_helpers", lambda: None)
    slow = checks.gauss_normals(problem, x)
    monkeypatch.undo()
    assert fast.shape == slow.shape == (9, problem.rule.tab.shape[0], 3)
    assert np.max(np.abs(fast - slow)) <= 1e-14 * np.max(np.abs(slow))
    cases = {"none": (fast, fast.copy())}
    collapsed = fast.copy()
    collapsed[4, 2] *= 1e-4
    folded_prev = fast.copy()
    folded_prev[7, 0] *= -1.0
    nan = fast.copy()
    nan[1, 3, 0] = np.nan
    cases.update(collapsed=(collapsed, fast), folded=(fast, folded_prev), nan=(nan, fast))
    for name, normals in cases.items():
        message = checks.inverted_element(problem, x, x, normals=normals)
        monkeypatch.setattr(checks, "c_helpers", lambda: None)
        assert checks.inverted_element(problem, x, x, normals=normals) == message
        monkeypatch.undo()
        assert (message is None) == (name == "none")
        if message is not None:
            element = {"collapsed": 4, "folded": 7, "nan": 1}[name]
            assert message.startswith(f"element {element} ")
