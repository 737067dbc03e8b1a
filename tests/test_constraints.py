"""The constraint layer's master–slave maps (ties): nodal potentials that follow global
unknowns (conductor potentials) with weights ±1, eliminated through Tᵀ R and Tᵀ K T.

Expected values come from independent routes: the same potentials prescribed directly
(a voltage load), two Dirichlet solves interpolated for the zero-charge potential, and
central finite differences of the reduced residual.
"""

from __future__ import annotations

import numpy as np

from piezoancf.fem.assembly import Problem
from piezoancf.fem.constraints import Tie
from piezoancf.scene.schema import load_scene_dict
from piezoancf.solvers.static import solve_static

L, H = 0.1, 1e-3


def patch(extra_loads=()) -> dict:
    """PVDF patch clamped on x = 0, pulled on x = L (the potential is an unknown)."""
    return {"material": "pvdf",
            "plate": {"length": L, "width": L, "thickness": H, "mesh": [3, 3]},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "edge_traction", "at": {"x": L}, "traction": [2.0e4, 5.0e3, 0.0]},
                     *extra_loads]}


def electrode_tie(problem_dofs, terms) -> Tie:
    """Every node's φ tied to ``terms``, its slopes held at 0 (an electrode on the whole
    plate)."""
    nodes = np.arange(problem_dofs.n_nodes)
    slopes = np.concatenate([problem_dofs.dofs(nodes, c) for c in ("phi_x", "phi_y")])
    return Tie(problem_dofs.dofs(nodes, "phi"), tuple(terms), slopes)


def tied_problem(terms, prescribed, scene=None) -> Problem:
    scene = load_scene_dict(scene or patch())
    plain = Problem(scene)  # for the numbering of the nodal unknowns only
    globals_ = (("top", "electric"), ("bottom", "electric"))
    return Problem(scene, globals_=globals_, ties=(electrode_tie(plain.dofs, terms),),
                   prescribed_globals=prescribed)


def phi_value_dofs(problem: Problem) -> np.ndarray:
    return problem.dofs.dofs(np.arange(problem.mesh.n_nodes), "phi")


def test_tie_to_prescribed_conductors_equals_the_voltage_load():
    """φ = P_top − P_bottom with P_top = 0.7 V, P_bottom = −0.3 V is the voltage load
    V = 1 V on every node (same state to round-off), and the conductors' reactions are
    the sum of the prescribed potentials' reactions, equal and opposite."""
    volts = 1.0
    direct = Problem(load_scene_dict(patch([{"kind": "voltage", "value": volts,
                                             "region": "all"}])))
    x_direct = solve_static(direct).steps[-1].x
    tied = tied_problem((("top", 1.0), ("bottom", -1.0)),
                        {"top": 0.7 * volts, "bottom": -0.3 * volts})
    assert tied.unknown_counts()["electrical"] == 0
    x_tied = solve_static(tied).steps[-1].x
    nodal = direct.dofs.nodal_size
    assert np.max(np.abs(x_tied[:nodal] - x_direct)) <= 1e-12 * np.max(np.abs(x_direct))
    # the reactions at the solution: Σ ∂Π/∂φ_i over the electrode's potentials
    direct.residual_and_jacobian(x_direct, np.zeros(0), direct.load_scales(1.0), want_k=False)
    expected = direct._last_full_force[phi_value_dofs(direct)].sum()
    tied.residual_and_jacobian(x_tied, np.zeros(0), tied.load_scales(1.0), want_k=False)
    forces = tied.global_forces()
    scale = np.max(np.abs(direct._last_full_force[phi_value_dofs(direct)]))
    assert abs(forces["top"] - expected) <= 1e-9 * scale * direct.mesh.n_nodes
    assert abs(forces["bottom"] + expected) <= 1e-9 * scale * direct.mesh.n_nodes
    assert abs(expected) > 1e3 * 1e-9 * scale  # a real charge, not round-off


def test_a_floating_conductor_carries_no_charge():
    """φ = P_top − P_bottom, the bottom grounded and the top floating: the solve finds the
    electrode potential whose net charge is zero. Independent route: the charge is affine
    in a prescribed electrode voltage (to the strain, 1e-5 here), so two voltage-load solves
    give the zero-charge voltage by interpolation."""
    def charge(volts: float) -> float:
        problem = Problem(load_scene_dict(patch([{"kind": "voltage", "value": volts,
                                                  "region": "all"}])))
        x = solve_static(problem).steps[-1].x
        problem.residual_and_jacobian(x, np.zeros(0), problem.load_scales(1.0), want_k=False)
        return float(problem._last_full_force[phi_value_dofs(problem)].sum())

    q0, q1 = charge(0.0), charge(1.0)
    v_star = -q0 / (q1 - q0)
    floating = tied_problem((("top", 1.0), ("bottom", -1.0)), {"bottom": 0.0})
    assert floating.unknown_counts()["electrical"] == 1  # the floating conductor
    x = solve_static(floating).steps[-1].x
    p_top = x[floating.dofs.global_dof("top")]
    assert abs(p_top - v_star) <= 1e-4 * abs(v_star), (p_top, v_star)
    assert np.allclose(x[phi_value_dofs(floating)], p_top, rtol=0, atol=1e-14)
    floating.residual_and_jacobian(x, np.zeros(0), floating.load_scales(1.0), want_k=False)
    assert abs(floating.global_forces()["top"]) <= 1e-6 * abs(q1 - q0) * max(abs(v_star), 1)


def test_tied_jacobian_is_the_derivative_of_the_tied_residual():
    """Tᵀ K T against central differences of Tᵀ R in every unknown, the floating master's
    column included, at a strained state off the reference."""
    problem = tied_problem((("top", 1.0), ("bottom", -1.0)), {"bottom": 0.3})
    rng = np.random.default_rng(7)
    x = problem.prescribed(problem.reference_state(), problem.load_scales(1.0))
    d0 = np.zeros(problem.n_unknowns)
    mech = ~problem.free_is_electric
    d0[:problem.free.size][mech] = 1e-4 * rng.standard_normal(int(mech.sum()))
    d0[:problem.free.size][~mech] = 5.0
    x = problem.constraints.expand(x, d0)
    scales = problem.load_scales(1.0)
    r0, jac = problem.residual_and_jacobian(x, np.zeros(0), scales)
    jac = jac.toarray()
    master = problem.full_to_free[problem.dofs.global_dof("top")]
    columns = [master, *rng.choice(problem.free.size, 12, replace=False)]
    for j in columns:
        step = 1e-3 if problem.free_is_electric[j] else 1e-7
        e = np.zeros(problem.n_unknowns)
        e[j] = step
        rp, _ = problem.residual_and_jacobian(problem.constraints.expand(x, e), np.zeros(0),
                                              scales, want_k=False)
        rm, _ = problem.residual_and_jacobian(problem.constraints.expand(x, -e), np.zeros(0),
                                              scales, want_k=False)
        fd = (rp - rm) / (2 * step)
        assert np.max(np.abs(fd - jac[:, j])) <= 1e-6 * np.max(np.abs(jac[:, j])), j
    assert np.max(np.abs(jac[:, master])) > 0.0
