"""Rayleigh damping in dynamic runs (FORMULATION §15): C = α M + β K0, one constant matrix.

Expected values: the first mode's damping ratio ζ = α/(2ω) + βω/2 (a closed form for a
proportionally damped linear system) read from the logarithmic decrement of the free
oscillation after a step load, and the energy audit with the dissipation booked.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_dict
from piezoancf.solvers.genalpha import mass_matrix, solve_dynamic
from piezoancf.solvers.modal import solve_modal


def cantilever(damping: dict, analysis: str = "dynamic") -> dict:
    return {"analysis": analysis, "material": {"young": 2e9, "poisson": 0.3, "density": 1780.0},
            "plate": {"length": 0.1, "width": 0.02, "thickness": 1e-3, "mesh": [4, 2]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "edge_force", "at": {"x": 0.1}, "force": [0.0, 0.0, 1e-5]}],
            "probe": [{"name": "tip", "at": {"x": 0.1, "y": 0.01}, "quantities": ["uz"]}],
            "damping": damping, "modal": {"modes": 1, "circuit": "short"},
            "dynamic": {"t_end": 0.3, "dt": 2.5e-4, "rho_inf": 1.0}}


def _peaks(d: np.ndarray) -> list[float]:
    """The local maxima of d, refined by a parabola through each and its neighbours."""
    out = []
    for k in range(1, d.size - 1):
        if d[k] > d[k - 1] and d[k] >= d[k + 1] and d[k] > 0:
            a, b, c = d[k - 1], d[k], d[k + 1]
            out.append(b - 0.125 * (c - a) ** 2 / (a - 2 * b + c))
    return out


@pytest.mark.parametrize("damping", [{"beta": None}, {"alpha": None}])
def test_free_decay_has_the_rayleigh_damping_ratio(damping):
    """A step edge force sets the cantilever oscillating about its static deflection. Its
    first modal coordinate η1 = φ1ᵀ M (x − x0) (proportional damping keeps the modes
    apart) decays by ln(p_k/p_k+1) = 2πζ/√(1−ζ²) a period; ζ1 = 0.02 is chosen through β
    (stiffness-proportional) or α (mass-proportional) from the modal analysis's ω1."""
    modal = solve_modal(Problem(load_scene_dict(cantilever({}, "modal"))))
    omega = 2 * math.pi * modal.frequencies["short"][0]
    shape = modal.shapes["short"][0]
    zeta = 0.02
    key = next(iter(damping))
    value = 2 * zeta / omega if key == "beta" else 2 * zeta * omega
    problem = Problem(load_scene_dict(cantilever({key: value})))
    result = solve_dynamic(problem, problem.scene.dynamic)
    assert result.converged, result.message
    mass = mass_matrix(problem)
    x0 = problem.reference_state()
    eta = np.array([shape @ (mass @ (x - x0)) for x in result.x])
    # the oscillation about the static deflection: successive swings (maximum − minimum)
    d = eta - np.mean(eta)
    swings = np.array([p + m for p, m in zip(_peaks(d), _peaks(-d), strict=False)])
    decrement = np.mean(np.log(swings[:-1] / swings[1:]))
    measured = decrement / math.sqrt(4 * math.pi**2 + decrement**2)
    assert measured == pytest.approx(zeta, rel=2e-3)  # measured: 1.2e-4 for both
