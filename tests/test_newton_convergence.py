"""Newton's stopping test: per field, each in its own scale (positions against the plate
size, slopes against 1, potentials against their scale)."""

from __future__ import annotations

import numpy as np

from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_file

TOL = 1e-10


def strip_problem() -> Problem:
    """hard-rollup: a 1 m × 0.1 m strip; scaled to 10 m so that metres and slopes differ."""
    return Problem(load_scene_file("hard-rollup", ["plate.length=10.0", "plate.width=1.0",
                                                  "load.0.at={x=10.0}"]))


def test_slopes_are_judged_against_one_and_positions_against_the_size():
    problem = strip_problem()
    x = problem.reference_state()
    size = 10.0
    slope, position = problem.free_is_slope, ~problem.free_is_slope & ~problem.free_is_electric
    assert slope.any() and position.any()
    d = np.zeros(problem.free.size)
    d[position] = 0.5 * TOL * size  # 5e-10 m: converged against the 10 m plate
    assert problem.increment_converged(d, x, TOL)
    # a slope increment of 5e-10 is 5 times the tolerance of a dimensionless slope, though
    # below tol × size (the old test, one scale for every mechanical unknown, accepted it)
    d[np.flatnonzero(slope)[0]] = 0.5 * TOL * size
    assert not problem.increment_converged(d, x, TOL)
    d[np.flatnonzero(slope)[0]] = 0.5 * TOL
    assert problem.increment_converged(d, x, TOL)
    d[np.flatnonzero(position)[0]] = 2.0 * TOL * size
    assert not problem.increment_converged(d, x, TOL)


def test_potentials_are_judged_against_their_own_scale():
    problem = Problem(load_scene_file("paper-4.2", ["plate.mesh=[2,2]"]))
    x = problem.reference_state()
    elec = problem.free_is_electric
    scale = problem.potential_per_strain  # h ē31/χ̄33, V per unit strain
    d = np.zeros(problem.free.size)
    d[np.flatnonzero(elec)[0]] = 0.5 * TOL * scale
    assert problem.increment_converged(d, x, TOL)
    d[np.flatnonzero(elec)[0]] = 2.0 * TOL * scale
    assert not problem.increment_converged(d, x, TOL)
    # at a large potential the scale is |φ|
    x[problem.free[elec]] = 1e3 * scale
    assert problem.increment_converged(d, x, TOL)
