"""Modified Newton by measured cost (the default) against full Newton, on the scenes of
docs/performance.md's table: wall time of ``solve_dynamic`` (set-up and result files
excluded), one run each, printed as the table's Markdown rows.

    .venv/bin/python bench/newton_rules.py            # all four (about 2 minutes)
    .venv/bin/python bench/newton_rules.py "paper-4.4 (1 s)"
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np

import piezoancf as pz
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import Scene, load_scene_file
from piezoancf.solvers.genalpha import solve_dynamic


def peer_pendulum(n: int) -> Scene:
    """The plate pendulum of bench/peers (0.3 m square, 1 s, dt = 1 ms, ρ∞ = 0.9)."""
    model = pz.Model(name="peer-pendulum", analysis="dynamic")
    plate = model.add_plate(size=(0.3, 0.3), thickness=0.01, mesh=(n, n), quadrature=5,
                            material=pz.Material(young=1e6, poisson=0.3, density=7810))
    model.add_joint(plate.node(0.0, 0.0), kind="spherical")
    model.add_load(pz.loads.Gravity((0.0, 0.0, -9.81)))
    model.set_dynamic(t_end=1.0, dt=1e-3, rho_inf=0.9, output_every=1)
    return model.to_scene()


CASES: dict[str, Callable[[], Scene]] = {
    "peer pendulum 4×4 (bench/peers, 1 s)": lambda: peer_pendulum(4),
    "peer pendulum 8×8 (1 s)": lambda: peer_pendulum(8),
    "hard-cloth-pendulum (6×6, 0.3 s)": lambda: load_scene_file("hard-cloth-pendulum"),
    "paper-4.4 (6×6, PVDF, 1 s)": lambda: load_scene_file("paper-4.4"),
}


def main(names: list[str]) -> None:
    for name in names or list(CASES):
        scene = CASES[name]()
        problem = Problem(scene)
        runs = {}
        for variant in ("full", "modified"):
            start = time.perf_counter()
            result = solve_dynamic(problem, progress=False, newton=variant)
            runs[variant] = (time.perf_counter() - start, result.newton_iterations,
                             sum(result.linear_backends.values()),
                             problem.nodal(result.x[-1])[0])
        (t_full, it_full, f_full, x_full), (t_cost, it_cost, f_cost, x_cost) = \
            runs["full"], runs["modified"]
        diff = float(np.max(np.abs(x_full - x_cost)))
        assert scene.dynamic is not None
        print(f"| {name} | {scene.dynamic.n_steps} | {t_full:.2f} s | **{t_cost:.2f} s** | "
              f"{t_cost / t_full:.2f} | {it_full} / {it_cost} | {f_full} / {f_cost} | "
              f"{diff:.1e} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
