"""The dynamic iteration's C helpers (the residual in one call, the move to a new iterate
with its units and the stopping test, the bordered band solve, the element forces with the
inertia, Newton's increment measures) against their numpy routes, on the peer pendulum
(bench/peers), runs interleaved in one process so the machine's drift falls on both:

    .venv/bin/python bench/newton_helpers.py [mesh n] [t_end s] [repeats]   # 4 1.0 3

Prints each route's wall times and iterations (the cost rule measures its costs per run,
so the iteration counts differ slightly) and the corner's position at t_end.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent / "peers"))

import piezoancf_cases as cases  # noqa: E402

from piezoancf.fem import kernels  # noqa: E402
from piezoancf.solvers import checks, newton  # noqa: E402

HELPERS, FORCES = kernels.c_helpers, kernels.Backend.element_forces
NUMPY = kernels.Backend("python", "the numpy route")


def _numpy_forces(self: kernels.Backend, *args: Any, **kwargs: Any):
    return FORCES(NUMPY, *args, **kwargs)


def use_c(on: bool) -> None:
    """The C helpers (``on``) or their numpy routes, for the next runs."""
    kernels.c_helpers = newton.c_helpers = checks.c_helpers = HELPERS if on else (lambda: None)
    kernels.Backend.element_forces = FORCES if on else _numpy_forces  # type: ignore[method-assign]


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 4
    t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
    repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    if HELPERS() is None:
        raise SystemExit("the C kernels are not built (make build)")
    common = {"size": 0.3, "thickness": 0.01, "n": n, "young": 1e6, "poisson": 0.3,
              "density": 7810.0, "t_end": t_end, "dt": 1e-3, "rho_inf": 0.9}
    runs: dict[bool, list[dict]] = {True: [], False: []}
    for _ in range(repeats):
        for on in (True, False):
            use_c(on)
            newton._MEASURED.clear()  # each run measures its own costs
            runs[on].append(cases.pendulum(**common))
    use_c(True)
    for on, rs in runs.items():
        times = " ".join(f"{r['wall_s']:.2f} s / {r['newton_iterations']}" for r in rs)
        print(f"{'C helpers' if on else 'numpy routes':12s} {times}   corner {rs[-1]['positions'][-1]}")


if __name__ == "__main__":
    main()
