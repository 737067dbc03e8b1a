"""Modified Newton by measured cost (issue 18): the refresh rules decide as the costs they
are given say, and the answers are full Newton's to within the Newton tolerance, far below
the integrator's own error."""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import DynamicSettings, load_scene_dict
from piezoancf.solvers import newton
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.newton import NewtonCosts, NewtonOptions, Reuse, _refresh_pays

SIZE = 0.3


def pendulum_scene(**dynamic: float) -> dict:
    """A 2×2 PVDF plate on a spherical joint under gravity (electric unknowns, a multiplier);
    ``dynamic``: [dynamic] keys over the defaults."""
    return {
        "analysis": "dynamic", "material": "pvdf",
        "plate": {"length": SIZE, "width": SIZE, "thickness": 1e-3, "mesh": [2, 2]},
        "joint": [{"kind": "spherical", "at": {"x": 0.0, "y": 0.0}}],
        "load": [{"kind": "gravity", "g": [0.0, 0.0, -9.81]}],
        "dynamic": {"t_end": 0.05, "dt": 1e-3, "rho_inf": 0.9, **dynamic}}


def pendulum(**dynamic: float) -> Problem:
    return Problem(load_scene_dict(pendulum_scene(**dynamic)))


def test_renewal_rule_refreshes_after_a_solve_dearer_than_the_cycle_mean() -> None:
    """A refresh costs 4 iterations; the solves after it take 2, 3, 4, 5: the cycle's mean
    cost per solve, the refresh included, is 6, 4.5, 4.33, 4.5, so the rule keeps the
    factorization until the fourth solve (5 > 4.5). At a constant cost per solve the mean
    stays above it: never renewed."""
    fac = object()
    reuse = Reuse(NewtonCosts(iteration=1e-3, refresh=4e-3))
    reuse.refreshed(fac)  # type: ignore[arg-type]
    decisions = []
    for its in (2, 3, 4, 5):
        reuse.solved(fac, its)  # type: ignore[arg-type]
        decisions.append(reuse.renew())
    assert decisions == [False, False, False, True]
    reuse.refreshed(fac)  # type: ignore[arg-type]
    for _ in range(200):
        reuse.solved(fac, 3)  # type: ignore[arg-type]
        assert not reuse.renew()


def test_refresh_within_a_solve_when_the_iterations_left_cost_more() -> None:
    """Six decades left at the rate 0.1 are six iterations: a refresh that costs 3.9
    iterations (and the 2 after it) pays, one of 4.1 does not; a diverging rate always
    refreshes, an unknown one (the first increment) never; the budget overrides the cost."""
    options = NewtonOptions(1e-10, 20)
    assert _refresh_pays(1e6, 0.1, NewtonCosts(1.0, 3.9), 1, options)
    assert not _refresh_pays(1e6, 0.1, NewtonCosts(1.0, 4.1), 1, options)
    assert _refresh_pays(1e6, 1.2, NewtonCosts(1.0, 1e9), 1, options)
    assert not _refresh_pays(1e6, np.inf, NewtonCosts(1.0, 0.0), 1, options)
    assert _refresh_pays(1e6, 0.1, NewtonCosts(1.0, 1e9), 15, options)


def test_injected_costs_decide_the_refreshes_and_not_the_answer(monkeypatch) -> None:
    """Free refreshes against prohibitive ones: the first refreshes more and iterates less,
    the second keeps its factorization; both end where full Newton does, to the Newton
    tolerance (increments ≤ 1e-10 of the plate size)."""
    problem = pendulum()
    settings = problem.scene.dynamic
    full = solve_dynamic(problem, settings, progress=False, newton="full")
    runs = {}
    for ratio in (0.0, 1e9):
        monkeypatch.setattr(newton, "measure_costs",
                            lambda system, r=ratio: NewtonCosts(1.0, r))
        runs[ratio] = solve_dynamic(problem, settings, progress=False, newton="modified")
    cheap, dear = runs[0.0], runs[1e9]
    factorizations = {r: sum(res.linear_backends.values()) for r, res in runs.items()}
    assert factorizations[0.0] > 2 * factorizations[1e9], factorizations
    assert cheap.newton_iterations < dear.newton_iterations
    for res in (cheap, dear):
        np.testing.assert_allclose(problem.nodal(res.x[-1])[0], problem.nodal(full.x[-1])[0],
                                   rtol=0, atol=1e-10 * SIZE)


def test_stopping_test_moves_the_answer_far_less_than_the_integrator_error() -> None:
    """The default Newton (the cost rule, per-field increments ≤ 1e-10) against the
    discrete solution (full Newton, whose error after its last increment is of the order of
    that increment squared) differs by far less than that solution differs from the one at
    dt/2 (the integrator's error)."""
    problem = pendulum()
    settings = DynamicSettings(t_end=0.05, dt=1e-3, rho_inf=0.9)
    ours = solve_dynamic(problem, settings, progress=False)
    exact = solve_dynamic(problem, settings, progress=False, newton="full")
    half = solve_dynamic(problem, DynamicSettings(t_end=0.05, dt=5e-4, rho_inf=0.9),
                         progress=False, newton="full")
    corner = [problem.nodal(x)[0][-1, :3] for x in (ours.x[-1], exact.x[-1], half.x[-1])]
    newton_error = np.max(np.abs(corner[0] - corner[1]))
    integrator_error = np.max(np.abs(corner[1] - corner[2]))
    # measured 1.3e-14 m against 2.7e-6 m (a ratio of 5e-9)
    assert newton_error < 1e-6 * integrator_error, (newton_error, integrator_error)


def test_costs_are_measured_once_per_run(monkeypatch) -> None:
    calls = []
    real = newton.measure_costs
    monkeypatch.setattr(newton, "measure_costs", lambda system: calls.append(1) or real(system))
    res = solve_dynamic(pendulum(), progress=False, newton="modified")
    assert res.converged and len(calls) == 1
    assert res.newton_costs is not None and res.newton_costs.refresh > 0.0


def test_dynamic_tolerance_sets_how_far_the_answer_may_be_from_the_discrete_one() -> None:
    """``dynamic.tolerance`` reaches each step's Newton: at 1e-6 the answer is further from
    the discrete solution (full Newton at the default 1e-10, whose error after its last
    increment is of the order of that increment squared) than at 1e-10, and still closer
    than the integrator's own error (the discrete solutions at dt and dt/2). A bad value is
    one error naming the key."""
    problem = pendulum()

    def corner(p: Problem, **options) -> np.ndarray:
        return p.nodal(solve_dynamic(p, progress=False, **options).x[-1])[0][-1, :3]

    exact = corner(problem, newton="full")
    integrator_error = np.max(np.abs(corner(pendulum(dt=5e-4), newton="full") - exact))
    errors = {}
    for tol in (1e-6, 1e-10):
        loose = pendulum(tolerance=tol)
        assert loose.scene.dynamic.tolerance == tol
        errors[tol] = np.max(np.abs(corner(loose) - exact))
    # measured 3.9e-14 and 5.8e-10 m against 2.7e-6 m
    assert errors[1e-10] < errors[1e-6] < integrator_error, (errors, integrator_error)
    with pytest.raises(SceneError, match="dynamic.tolerance"):
        load_scene_dict(pendulum_scene(tolerance=0.0))


def test_a_kept_iteration_is_timed_by_the_fastest_calls_not_one_difference(monkeypatch) -> None:
    """The C loop's iteration time from dry calls on a clock that only they advance: a
    call of no iterations takes 1.0 ms, one of one iteration 1.1 ms (of it 0.08 ms residual
    and solve, timed inside), and the first call of no iterations is held up by 0.09 ms (a
    pause). The measurement is 1.1 − 1.0 = 0.1 ms (a single difference would be 0.01 ms);
    and when the calls' difference falls below the residual and solve time, that time."""
    clock = {"t": 0.0}
    monkeypatch.setattr(newton.time, "perf_counter", lambda: clock["t"])

    def dry_calls(zero: float, one: float, inside: float):
        paused = {"first": True}

        def kept(factorization, loop, tol, costs, max_iterations, dry=False):
            assert dry and tol == 0.0
            if max_iterations == 0:
                clock["t"] += zero + (9e-5 if paused.pop("first", False) else 0.0)
            else:
                clock["t"] += one
                loop.residuals, loop.residual_seconds, loop.solve_seconds = \
                    1, 0.6 * inside, 0.4 * inside
            return False

        return kept

    d, units = np.ones(3), np.ones(3)
    seconds = newton._kept_iteration_seconds(dry_calls(1e-3, 1.1e-3, 8e-5), None, d, units, 1.0)
    assert seconds == pytest.approx(1e-4, rel=1e-9)
    seconds = newton._kept_iteration_seconds(dry_calls(1e-3, 1.02e-3, 8e-5), None, d, units, 1.0)
    assert seconds == pytest.approx(8e-5, rel=1e-9)
