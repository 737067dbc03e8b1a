"""Make the figure of docs/layers.md: the bimorph's deflection line against beam theory.

    python -m piezoancf.tools.layer_figures [--out docs/layers-bimorph.png]

Solves the packaged ``bimorph-actuator`` scene and draws u_z along the centre line
(evaluated with the element's shape functions) next to the closed form
``3 d31 V x² / (2 H²)`` of beam theory, with their difference below.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..fem.assembly import Problem
from ..scene.schema import load_scene_file
from ..solvers.static import solve_static


def bimorph_line(samples: int = 101) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, the computed u_z(x, W/2) and beam theory's, for the packaged bimorph."""
    scene = load_scene_file("bimorph-actuator")
    problem = Problem(scene)
    x = solve_static(problem).steps[-1].x
    q, _ = problem.nodal(x)
    ref = problem.mesh.reference_coordinates()
    width, total = scene.plate.width, scene.plate.thickness
    d31 = scene.layers[0].material.d31 or 0.0
    volts = sum(load.value or 0.0 for load in scene.loads)  # V/2 on each layer, in series
    xs = np.linspace(0.0, scene.plate.length, samples)
    uz = []
    for xi in xs:
        elem, s, t = problem.mesh.locate(xi, width / 2, key="line")
        uz.append(problem.mesh.evaluate(q, elem, s, t)[2] - problem.mesh.evaluate(ref, elem, s, t)[2])
    beam = -3 * d31 * volts * xs**2 / (2 * total**2)
    return xs, np.array(uz), beam


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m piezoancf.tools.layer_figures",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/layers-bimorph.png"))
    args = parser.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs, uz, beam = bimorph_line()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.5, 5.5), sharex=True,
                                      gridspec_kw={"height_ratios": [2, 1]})
    top.plot(xs * 1e3, beam * 1e9, "k-", lw=3, alpha=0.3, label="beam theory 3 d31 V x²/(2H²)")
    top.plot(xs * 1e3, uz * 1e9, "C0-", lw=1.2, label="piezoancf, centre line, 10×2")
    top.set_ylabel("u_z (nm)")
    top.legend()
    top.grid(alpha=0.3)
    top.set_title("PVDF bimorph cantilever, 1 V in series (bimorph-actuator)")
    # the clamp holds the transverse curvature (d32 = d31) at x = 0: a boundary layer of
    # the width's size moves the centre line by a nearly constant amount beyond it
    bottom.plot(xs * 1e3, (uz - beam) * 1e9, "C1-")
    bottom.set_ylabel("difference (nm)")
    bottom.set_xlabel("x (mm)")
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}; tip {uz[-1]:.6g} m, beam theory {beam[-1]:.6g} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
