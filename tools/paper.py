"""The paper's static studies (examples 4.1 and 4.2, FORMULATION §11): tables and figures.

``run_paper(out_dir)`` reproduces, from the packaged scenes ``paper-4.1`` and ``paper-4.2``:

- ``table2_convergence.csv/.png``: on meshes 1×1 … 12×12 (16×16 and 24×24 unless quick),
  4.1 at q = 0.01 C/m²: u_x, u_y at A (0.1, 0.1) and B (0.1, 0.05) and their difference
  from the free-plate closed form (the corner clamp is statically determinate, so the
  patch deforms as a free one: round-off on every mesh), Newton iterations and wall time;
  and 4.2 at 10 kPa: the potential φ(0, W/2) in the middle of the clamped edge and its
  change from the previous mesh (shrinking under refinement);
- ``table3_charge_sweep.csv`` + ``fig5_charge_sweep.png``: q = 0.01 … 0.05 C/m² at 6×6,
  with u/q per q (constant: the response is linear in q at small strain);
- ``fig6_large_charge.csv/.png``: q = 1 C/m² at 6×6 (load-stepped), probe values and the
  nodal displacement field, with the deformed mesh over the reference;
- ``fig8_sensing.csv/.png``: 4.2 for σ = 10 … 50 kPa, the potential at A, B and C, and the
  potential distribution for 50 kPa (largest at the clamped edge's corners, where the
  stress concentrates).

Run as ``python -m piezoancf.tools.paper --out DIR [--quick]``.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..fem.assembly import Problem
from ..generated import shape
from ..scene.schema import load_scene_file
from ..solvers.static import StaticResult, solve_static

__all__ = ["run_paper", "main"]

TABLE2_MESHES = (1, 2, 3, 4, 6, 8, 12, 16, 24)
QUICK_MAX_MESH = 12
TABLE3_CHARGES = (0.01, 0.02, 0.03, 0.04, 0.05)  # C/m^2
LARGE_CHARGE = 1.0  # C/m^2
LARGE_CHARGE_STEPS = 10
SENSING_STRESSES = (1.0e4, 2.0e4, 3.0e4, 4.0e4, 5.0e4)  # Pa


# ------------------------------------------------------------------------- helpers
def _solve(name: str, overrides: Sequence[str]) -> tuple[Problem, StaticResult, np.ndarray, float]:
    """Problem + static solve of a packaged scene with overrides; wall time of both."""
    start = time.perf_counter()
    problem = Problem(load_scene_file(name, list(overrides)))
    result = solve_static(problem)
    seconds = time.perf_counter() - start
    return problem, result, result.steps[-1].x, seconds


def _probe_row(problem: Problem, x: np.ndarray, quantities: Sequence[str] = ("ux", "uy"),
               names: Sequence[str] = ("A", "B")) -> dict[str, float]:
    values = problem.probe_values(x)
    return {f"{q}_{n}": values[n][q] for n in names for q in quantities}


def _write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.12g}" if isinstance(v, float) else v) for k, v in row.items()})


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _sample(problem: Problem, field: np.ndarray, per_element: int = 8, row: int = 0):
    """Interpolated field (n_nodes, 3k) on a fine grid: X, Y (reference) and values (…, k)."""
    mesh = problem.mesh
    t = np.linspace(0.0, 1.0, per_element + 1)
    xi, eta = np.meshgrid(t, t, indexing="ij")
    tab = shape.table(xi.ravel(), eta.ravel(), mesh.dx, mesh.dy)[:, row]  # (p, 12)
    width = field.shape[1] // 3
    nx, ny = mesh.nx * per_element + 1, mesh.ny * per_element + 1
    out = np.zeros((nx, ny, width))
    for e, (i, j) in enumerate(mesh.element_grid):
        coeffs = field[mesh.elements[e]].reshape(12, width)
        vals = (tab @ coeffs).reshape(per_element + 1, per_element + 1, width)
        out[i * per_element:(i + 1) * per_element + 1, j * per_element:(j + 1) * per_element + 1] = vals
    gx = np.linspace(0.0, mesh.length, nx)
    gy = np.linspace(0.0, mesh.width, ny)
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    return X, Y, out


def _mesh_lines(problem: Problem, mech: np.ndarray, per_element: int = 8):
    """Element edges as polylines of the (deformed) position field."""
    X, Y, r = _sample(problem, mech, per_element)
    lines = []
    k = per_element
    for i in range(0, r.shape[0], k):
        lines.append(r[i, :, :2])
    for j in range(0, r.shape[1], k):
        lines.append(r[:, j, :2])
    return lines


# ------------------------------------------------------------------------- studies
def free_plate_displacement(problem: Problem, x: float, y: float) -> tuple[float, float]:
    """4.1's closed form (a free plate under uniform charge q, FORMULATION §10.1): the
    stress-free Green–Lagrange strain ε0_xx = d31 Ẽ_z, ε0_yy = d32 Ẽ_z with Ẽ_z = −q/χ^T,
    so r = (x √(1 + 2 ε0_xx), y √(1 + 2 ε0_yy)) about the clamped corner (0, 0), whose
    orientation the clamp holds."""
    material = problem.material
    q = next(load.value for load in problem.scene.loads if load.kind == "surface_charge")
    field = -q / material.chi_T
    stretch_x = np.sqrt(1.0 + 2.0 * material.d31 * field)
    stretch_y = np.sqrt(1.0 + 2.0 * material.d32 * field)
    return x * (stretch_x - 1.0), y * (stretch_y - 1.0)


def table2_convergence(out_dir: Path, quick: bool = False) -> list[dict]:
    meshes = [n for n in TABLE2_MESHES if not (quick and n > QUICK_MAX_MESH)]
    rows: list[dict] = []
    for n in meshes:
        problem, result, x, seconds = _solve("paper-4.1", [f"plate.mesh=[{n},{n}]"])
        row = {"mesh": f"{n}x{n}", "n": n, **_probe_row(problem, x),
               "unknowns": problem.n_unknowns, "iterations": result.newton_iterations,
               "wall_time_s": seconds}
        for probe in problem.scene.probes:
            ux, uy = free_plate_displacement(problem, *probe.at)
            row[f"err_{probe.name}"] = float(np.hypot(row[f"ux_{probe.name}"] - ux,
                                                      row[f"uy_{probe.name}"] - uy))
        sensing, _, x42, seconds42 = _solve("paper-4.2", [f"plate.mesh=[{n},{n}]"])
        row["phi_clamp_42"] = sensing.probe_values(x42)["C"]["phi"]
        row["dphi_clamp_42"] = row["phi_clamp_42"] - rows[-1]["phi_clamp_42"] if rows else \
            float("nan")
        row["wall_time_42_s"] = seconds42
        rows.append(row)
    _write_csv(out_dir / "table2_convergence.csv", rows)

    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ns = [r["n"] for r in rows]
    for p, style in (("A", "o-"), ("B", "s--")):
        # the difference is round-off: drawn at 1e-18 m when it is exactly zero
        ax1.semilogy(ns, [max(r[f"err_{p}"], 1e-18) for r in rows], style,
                     label=f"|u − u_closed form| at {p}")
    ax1.set_xlabel("elements per side")
    ax1.set_ylabel("difference from the closed form (m)")
    ax1.set_title(f"4.1, q = 0.01 C/m² (|u_A| = {np.hypot(rows[0]['ux_A'], rows[0]['uy_A']):.3g} m)")
    ax1.legend()
    ax2.plot(ns, [r["phi_clamp_42"] for r in rows], "o-")
    ax2.set_xlabel("elements per side")
    ax2.set_ylabel("φ(0, W/2) (V)")
    ax2.set_title("4.2, 10 kPa: potential in the middle of the clamped edge")
    fig.tight_layout()
    fig.savefig(out_dir / "table2_convergence.png", dpi=120)
    plt.close(fig)
    return rows


def table3_charge_sweep(out_dir: Path) -> list[dict]:
    rows = []
    for q in TABLE3_CHARGES:
        problem, result, x, seconds = _solve("paper-4.1", [f"load.0.value={q!r}"])
        row = {"q": q, **_probe_row(problem, x)}
        for key in list(row):
            if key != "q":
                row[f"{key}_per_q"] = row[key] / q
        row["iterations"] = result.newton_iterations
        row["wall_time_s"] = seconds
        rows.append(row)
    _write_csv(out_dir / "table3_charge_sweep.csv", rows)

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    qs = np.array([r["q"] for r in rows])
    for key, marker in (("ux_A", "o"), ("uy_A", "s"), ("ux_B", "^"), ("uy_B", "v")):
        u = np.array([r[key] for r in rows])
        slope = u[0] / qs[0]  # the straight line through the origin and the first point
        ax.plot(qs, u * 1e6, marker, label=key.replace("_", " at "))
        ax.plot([0.0, qs[-1]], [0.0, slope * qs[-1] * 1e6], "k:", lw=0.8)
    ax.set_xlabel("surface charge q (C/m²)")
    ax.set_ylabel("displacement (µm)")
    ax.set_title("4.1 at 6×6: linear in q (dotted: u(0.01)·q/0.01)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_charge_sweep.png", dpi=120)
    plt.close(fig)
    return rows


def fig6_large_charge(out_dir: Path) -> list[dict]:
    problem, result, x, seconds = _solve(
        "paper-4.1", [f"load.0.value={LARGE_CHARGE!r}", f"static.steps={LARGE_CHARGE_STEPS}"])
    mech, elec = problem.nodal(x)
    ref = problem.mesh.reference_coordinates()
    rows = []
    values = problem.probe_values(x)
    for probe in problem.scene.probes:
        v = values[probe.name]
        rows.append({"point": probe.name, "X": probe.at[0], "Y": probe.at[1], "ux": v["ux"],
                     "uy": v["uy"], "phi": v.get("phi", float("nan"))})
    for node, (X, Y) in enumerate(problem.mesh.nodes):
        rows.append({"point": f"node {node}", "X": float(X), "Y": float(Y),
                     "ux": float(mech[node, 0] - ref[node, 0]),
                     "uy": float(mech[node, 1] - ref[node, 1]),
                     "phi": float(elec[node, 0]) if elec is not None else float("nan")})
    _write_csv(out_dir / "fig6_large_charge.csv", rows)

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 5.5))
    for line in _mesh_lines(problem, ref):
        ax.plot(line[:, 0], line[:, 1], color="0.75", lw=0.8)
    Xs, Ys, r = _sample(problem, mech)
    u = np.linalg.norm(r[:, :, :2] - np.stack([Xs, Ys], axis=-1), axis=-1)
    pcm = ax.pcolormesh(r[:, :, 0], r[:, :, 1], u * 1e3, shading="gouraud", cmap="viridis")
    for line in _mesh_lines(problem, mech):
        ax.plot(line[:, 0], line[:, 1], color="k", lw=0.8)
    for probe in problem.scene.probes:
        v = values[probe.name]
        ax.plot(probe.at[0] + v["ux"], probe.at[1] + v["uy"], "r.", ms=8)
        ax.annotate(probe.name, (probe.at[0] + v["ux"], probe.at[1] + v["uy"]),
                    textcoords="offset points", xytext=(4, 4))
    fig.colorbar(pcm, ax=ax, label="|u| (mm)")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"4.1, q = {LARGE_CHARGE:g} C/m² (grey: reference)\n"
                 f"{len(result.steps)} load steps, {result.newton_iterations} Newton iterations",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(out_dir / "fig6_large_charge.png", dpi=120)
    plt.close(fig)
    return rows


def fig8_sensing(out_dir: Path) -> list[dict]:
    rows = []
    last = None
    for sigma in SENSING_STRESSES:
        problem, result, x, seconds = _solve("paper-4.2", [f"load.0.traction=[{sigma!r}, 0.0, 0.0]"])
        row = {"sigma": sigma, **_probe_row(problem, x, ("phi",), ("A", "B", "C")),
               **_probe_row(problem, x, ("ux", "uy"), ("A", "B"))}
        _, elec = problem.nodal(x)
        row["phi_max"] = float(elec[:, 0].max())
        row["x_phi_max"], row["y_phi_max"] = (float(c) for c in
                                              problem.mesh.nodes[int(np.argmax(elec[:, 0]))])
        row["phi_min"] = float(elec[:, 0].min())
        row["iterations"] = result.newton_iterations
        row["wall_time_s"] = seconds
        rows.append(row)
        last = (problem, x)
    _write_csv(out_dir / "fig8_sensing.csv", rows)

    assert last is not None
    problem, x = last
    _, elec = problem.nodal(x)
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    s = np.array([r["sigma"] for r in rows]) / 1e3
    for p, marker in (("A", "o"), ("B", "s"), ("C", "^")):
        ax1.plot(s, [r[f"phi_{p}"] for r in rows], marker + "-", label=f"φ at {p}")
    ax1.set_xlabel("σ (kPa)")
    ax1.set_ylabel("potential difference φ (V)")
    ax1.set_title("4.2: induced potential, open circuit")
    ax1.legend()
    X, Y, phi = _sample(problem, elec)
    cs = ax2.contourf(X, Y, phi[:, :, 0], levels=20, cmap="plasma")
    fig.colorbar(cs, ax=ax2, label="φ (V)")
    node = int(np.argmax(elec[:, 0]))
    ax2.plot(*problem.mesh.nodes[node], "w*", ms=12, label="nodal max")
    ax2.axvline(0.0, color="k", lw=3)
    ax2.set_aspect("equal")
    ax2.set_xlabel("x (m)  (clamp at x = 0)")
    ax2.set_ylabel("y (m)")
    ax2.set_title(f"φ for σ = {SENSING_STRESSES[-1] / 1e3:g} kPa")
    ax2.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(out_dir / "fig8_sensing.png", dpi=120)
    plt.close(fig)
    return rows


def run_paper(out_dir: Path, quick: bool = False) -> dict:
    """Run the studies, write CSV + PNG into ``out_dir``; the tables as lists of dicts."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return {
        "table2_convergence": table2_convergence(out_dir, quick),
        "table3_charge_sweep": table3_charge_sweep(out_dir),
        "fig6_large_charge": fig6_large_charge(out_dir),
        "fig8_sensing": fig8_sensing(out_dir),
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m piezoancf.tools.paper",
                                     description="Reproduce the paper's tables of 4.1 and 4.2.")
    parser.add_argument("--out", type=Path, default=Path("results/paper"),
                        help="output folder (default results/paper)")
    parser.add_argument("--quick", action="store_true", help="skip the 16x16 and 24x24 meshes")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    tables = run_paper(args.out, quick=args.quick)
    print("table 2 (4.1, q = 0.01 C/m^2, difference from the closed form; 4.2 at 10 kPa, "
          "phi in the middle of the clamped edge):")
    for r in tables["table2_convergence"]:
        print(f"  {r['mesh']:>6}: ux_A = {r['ux_A']:.6e}  uy_A = {r['uy_A']:.6e}  "
              f"err_A = {r['err_A']:.1e}  err_B = {r['err_B']:.1e}  its = {r['iterations']}  "
              f"{r['wall_time_s']:.3f} s | phi(0, W/2) = {r['phi_clamp_42']:.5f} V "
              f"(change {r['dphi_clamp_42']:+.1e})")
    print("table 3 (6x6):")
    for r in tables["table3_charge_sweep"]:
        print(f"  q = {r['q']:.2f}: ux_A = {r['ux_A']:.6e}  uy_A = {r['uy_A']:.6e}")
    print("fig 8 (4.2):")
    for r in tables["fig8_sensing"]:
        print(f"  sigma = {r['sigma'] / 1e3:.0f} kPa: phi_A = {r['phi_A']:.6g} V  "
              f"phi_B = {r['phi_B']:.6g} V  phi_C = {r['phi_C']:.6g} V")
    print(f"written to {args.out} in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
