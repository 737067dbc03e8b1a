"""The peer problems in piezoancf (public API), mechanical only, 5×5 Gauss.

Times: ``wall_s`` is the whole solve (set-up of the Problem excluded, reported as
``setup_s``); ``iteration_ms`` is one full Newton iteration at the converged state —
residual + exact Jacobian assembly and one scaled factorization + solve
(``LinearSolver``: banded Cholesky for these positive definite plates) — timed best-of-N the
way ``piezoancf.tools.bench.newton_records`` does.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

import piezoancf as pz
from piezoancf.fem.assembly import Problem
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.static import LinearSolver, solve_static
from piezoancf.tools.bench import best_time


def cantilever_model(length: float, width: float, thickness: float, nx: int, ny: int,
                     young: float, poisson: float, force: float, load_steps: int = 1,
                     tolerance: float = 1e-10, quadrature: int = 5) -> pz.Model:
    model = pz.Model(name="peer-cantilever")
    plate = model.add_plate(size=(length, width), thickness=thickness, mesh=(nx, ny),
                            quadrature=quadrature,
                            material=pz.Material(young=young, poisson=poisson, density=1.0))
    model.fix_all(plate.edge(x=0.0))  # all 9 coordinates per node, as the Exudyn case holds
    model.add_load(pz.loads.EdgeForce(plate.edge(x=length), (0.0, 0.0, force)))
    model.add_probe("tip", length, width / 2.0, quantities=("ux", "uy", "uz"))
    model.add_probe("corner", length, width, quantities=("ux", "uy", "uz"))
    model.set_static(steps=load_steps, tolerance=tolerance)
    return model


def iteration_times(problem: Problem, x: np.ndarray, lam: np.ndarray,
                    min_time: float = 0.3) -> dict[str, float]:
    scales = problem.load_scales(1.0)
    assembly = best_time(lambda: problem.residual_and_jacobian(x, lam, scales), min_time, 3)
    r, jac = problem.residual_and_jacobian(x, lam, scales)
    linear = LinearSolver()
    solve = best_time(lambda: linear.solve(jac, -r, problem.ordering), min_time, 3)
    return {"assembly_ms": assembly * 1e3, "factor_solve_ms": solve * 1e3,
            "iteration_ms": (assembly + solve) * 1e3}


def cantilever(length: float, width: float, thickness: float, nx: int, ny: int, young: float,
               poisson: float, force: float, load_steps: int = 1, tolerance: float = 1e-10,
               time_iteration: bool = True, backend: str | None = None) -> dict[str, Any]:
    model = cantilever_model(length, width, thickness, nx, ny, young, poisson, force,
                             load_steps, tolerance)
    t0 = time.perf_counter()
    problem = Problem(model.to_scene(), backend)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    result = solve_static(problem)
    wall = time.perf_counter() - t0
    last = result.steps[-1]
    probes = problem.probe_values(last.x)
    out: dict[str, Any] = {
        "converged": result.converged, "wall_s": wall, "setup_s": setup,
        "newton_iterations": result.newton_iterations, "load_steps": load_steps,
        "cuts": result.cuts, "unknowns": problem.n_unknowns, "backend": problem.backend.name,
        "linear_solver": result.linear_backends,
        "effects": list(problem.plan.effects),
        "tip": [probes["tip"][q] for q in ("ux", "uy", "uz")],
        "corner": [probes["corner"][q] for q in ("ux", "uy", "uz")],
    }
    if time_iteration:
        out.update(iteration_times(problem, last.x, last.lam))
    return out


def pendulum(size: float, thickness: float, n: int, young: float, poisson: float,
             density: float, t_end: float, dt: float, rho_inf: float,
             sample_every: float = 0.1, newton: str = "modified",
             backend: str | None = None, tolerance: float | None = None) -> dict[str, Any]:
    model = pz.Model(name="peer-pendulum", analysis="dynamic")
    plate = model.add_plate(size=(size, size), thickness=thickness, mesh=(n, n), quadrature=5,
                            material=pz.Material(young=young, poisson=poisson, density=density))
    model.add_joint(plate.node(0.0, 0.0), kind="spherical")
    model.add_load(pz.loads.Gravity((0.0, 0.0, -9.81)))
    model.add_probe("C", size, size, quantities=("ux", "uy", "uz"))
    model.set_dynamic(t_end=t_end, dt=dt, rho_inf=rho_inf, output_every=1)
    scene = model.to_scene()
    t0 = time.perf_counter()
    problem = Problem(scene, backend)
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    extra = {} if tolerance is None else {"tolerance": tolerance}
    dyn = solve_dynamic(problem, scene.dynamic, progress=False, newton=newton, **extra)
    wall = time.perf_counter() - t0
    times = np.asarray(dyn.t)
    samples = int(round(t_end / sample_every))
    out_t, out_p = [], []
    for k in range(samples + 1):
        row = int(np.argmin(np.abs(times - k * sample_every)))
        p = dyn.probes[row]["C"]
        out_t.append(float(times[row]))
        out_p.append([size + p["ux"], size + p["uy"], p["uz"]])  # position = reference + u
    return {"converged": dyn.converged, "wall_s": wall, "setup_s": setup, "steps": dyn.steps,
            "newton_iterations": dyn.newton_iterations, "unknowns": problem.n_unknowns,
            "linear_solver": dyn.linear_backends,
            "newton_costs": None if dyn.newton_costs is None else dyn.newton_costs.to_dict(),
            "backend": problem.backend.name, "effects": list(problem.plan.effects),
            "newton": newton, "times": out_t, "positions": out_p}
