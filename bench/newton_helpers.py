"""The dynamic iteration's C helpers (the kept factorization's iterations in one call, the
residual in one call, the move to a new iterate with its units and the stopping test, the
bordered band solve, the element forces with the inertia, Newton's increment measures)
against their numpy routes, and the helpers with Newton's own Python loop (the kept loop
alone off), on the peer pendulum (bench/peers), runs interleaved in one process so the
machine's drift falls on all three:

    .venv/bin/python bench/newton_helpers.py [mesh n] [t_end s] [repeats]   # 4 1.0 3

Prints each route's wall times and iterations (the cost rule measures its costs per run,
so the iteration counts differ slightly) and the corner's position at t_end. With a
packaged scene's name first, that scene's dynamic run (``solve_dynamic`` alone) instead,
every route deciding by the same given costs (a refresh 12 iterations), so all three do
the same iterations and differ only in what an iteration costs:

    .venv/bin/python bench/newton_helpers.py harvester-bimorph [t_end s] [repeats]
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent / "peers"))

import piezoancf_cases as cases  # noqa: E402

from piezoancf.fem import kernels  # noqa: E402
from piezoancf.solvers import checks, genalpha, newton  # noqa: E402

HELPERS, FORCES = kernels.c_helpers, kernels.Backend.element_forces
KEPT = genalpha._Integrator._make_fast_kept
NUMPY = kernels.Backend("python", "the numpy route")
ROUTES = {"C helpers": (True, True), "C, Python loop": (True, False),
          "numpy routes": (False, False)}


def _numpy_forces(self: kernels.Backend, *args: Any, **kwargs: Any):
    return FORCES(NUMPY, *args, **kwargs)


def use_c(on: bool, kept: bool = True) -> None:
    """The C helpers (``on``) or their numpy routes, for the next runs; ``kept``: with the
    kept factorization's iterations in one C call (else Newton's own loop)."""
    kernels.c_helpers = newton.c_helpers = checks.c_helpers = HELPERS if on else (lambda: None)
    kernels.Backend.element_forces = FORCES if on else _numpy_forces  # type: ignore[method-assign]
    genalpha._Integrator._make_fast_kept = KEPT if kept else (  # type: ignore[method-assign]
        lambda self: None)


def scene_run(name: str, t_end: float) -> dict:
    """``name``'s dynamic run to ``t_end`` by the current routes, with given costs."""
    import time

    from piezoancf.fem.assembly import Problem
    from piezoancf.scene.schema import load_scene_file

    problem = Problem(load_scene_file(name, [f"dynamic.t_end={t_end}"]))
    measure, newton.measure_costs = newton.measure_costs, (
        lambda system: newton.NewtonCosts(1.0, 12.0))
    try:
        start = time.perf_counter()
        result = genalpha.solve_dynamic(problem, progress=False)
        wall = time.perf_counter() - start
    finally:
        newton.measure_costs = measure
    return {"wall_s": wall, "newton_iterations": result.newton_iterations,
            "positions": [problem.probe_values(result.x[-1])]}


def main() -> None:
    if len(sys.argv) > 1 and not sys.argv[1].isdigit():
        name = sys.argv[1]
        t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 0.4
        repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 2
        runs_of: dict[str, list[dict]] = {route: [] for route in ROUTES}
        for _ in range(repeats):
            for route, (on, kept) in ROUTES.items():
                use_c(on, kept)
                runs_of[route].append(scene_run(name, t_end))
        use_c(True)
        for route, rs in runs_of.items():
            times = " ".join(f"{r['wall_s']:.2f} s / {r['newton_iterations']}" for r in rs)
            print(f"{route:14s} {times}   probes {rs[-1]['positions'][-1]}")
        return
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 4
    t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
    repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    if HELPERS() is None:
        raise SystemExit("the C kernels are not built (make build)")
    common = {"size": 0.3, "thickness": 0.01, "n": n, "young": 1e6, "poisson": 0.3,
              "density": 7810.0, "t_end": t_end, "dt": 1e-3, "rho_inf": 0.9}
    runs: dict[str, list[dict]] = {name: [] for name in ROUTES}
    for _ in range(repeats):
        for name, (on, kept) in ROUTES.items():
            use_c(on, kept)
            newton._MEASURED.clear()  # each run measures its own costs
            runs[name].append(cases.pendulum(**common))
    use_c(True)
    for name, rs in runs.items():
        times = " ".join(f"{r['wall_s']:.2f} s / {r['newton_iterations']}" for r in rs)
        print(f"{name:14s} {times}   corner {rs[-1]['positions'][-1]}")


if __name__ == "__main__":
    main()
