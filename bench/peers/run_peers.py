"""piezoancf against Exudyn's ObjectANCFThinPlate on the same problems, in one run.

    .venv/bin/python bench/peers/run_peers.py [--quick] [--json results/bench/peers.json]
                                              [--md docs/peers.md]

Writes the records (JSON) and the tables (Markdown, with the machine). Needs the
``peers`` extra (``pip install -e .[peers]``, i.e. ``exudyn``); ``make bench-peers`` does
both. ``--quick`` runs small meshes and short times only (a smoke test of the scripts).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import exudyn_cases as ex  # noqa: E402  (imports exudyn, fast build)
import piezoancf_cases as pz  # noqa: E402

from piezoancf.la.linear import SOLVER_ENV, clear_pattern_cache  # noqa: E402

ROOT = HERE.parent.parent

# 1. the end-shear cantilever (Sze, Liu & Lo 2004 benchmark data: P = 4, u ≈ -3.29, w ≈ 6.70)
CANTILEVER = {"length": 10.0, "width": 1.0, "thickness": 0.1, "young": 1.2e6, "poisson": 0.0}
CANTILEVER_FORCE = 4.0
CANTILEVER_STEPS = 10
SMALL_FORCE = 4e-3  # linear range: tip deflection 1.3e-3 L
# 2. the square cantilever plate: clamped at x = 0, total force along x = L
SQUARE = {"length": 1.0, "width": 1.0, "thickness": 0.01, "young": 1e7, "poisson": 0.3}
SQUARE_FORCE = 0.01  # N, tip deflection ≈ 3.6e-3 L: small deflection
# 3. the mechanical plate pendulum
PENDULUM = {"size": 0.3, "thickness": 0.01, "young": 1e6, "poisson": 0.3, "density": 7810.0}
PENDULUM_DT, PENDULUM_RHO = 1e-3, 0.9


def machine() -> dict[str, Any]:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"platform": platform.platform(), "nproc": os.cpu_count(), "cpu": cpu,
            "python": platform.python_version(), "exudyn": ex.exu.__version__,
            "exudyn_module": "exudynCPPfast" if getattr(sys, "exudynFast", False) else "exudynCPP"}


def rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def solver_name(rec: dict[str, Any]) -> str:
    return ", ".join(sorted(rec.get("linear_solver", {}))) or "—"


def per_iteration(rec: dict[str, Any]) -> float:
    return rec["wall_s"] / max(rec["newton_iterations"], 1) * 1e3


WARM_UP = "square plate 12×12 (piezoancf) and 4×4 (Exudyn), one load step"


def warm_up() -> None:
    """One untimed solve in each code first, so that one-off initialization of a process
    (MKL's, on piezoancf's first PARDISO call: about 30 ms) is not charged to the first
    case that happens to need it."""
    print(f"[warm-up] {WARM_UP}", flush=True)
    pz.cantilever(**SQUARE, nx=12, ny=12, force=SQUARE_FORCE, time_iteration=False)
    ex.cantilever(**SQUARE, nx=4, ny=4, force=SQUARE_FORCE)


def banded_only(params: dict[str, Any], mesh: tuple[int, int], force: float,
                steps: int) -> dict[str, Any]:
    """piezoancf as installed without the ``fast`` extra (no PARDISO): banded Cholesky,
    from the same start as the first solve (no sparsity pattern kept from it)."""
    clear_pattern_cache()
    before = os.environ.get(SOLVER_ENV)
    os.environ[SOLVER_ENV] = "banded"
    try:
        rec = pz.cantilever(**params, nx=mesh[0], ny=mesh[1], force=force, load_steps=steps,
                            time_iteration=False)
    finally:
        if before is None:
            os.environ.pop(SOLVER_ENV)
        else:
            os.environ[SOLVER_ENV] = before
    rec["wall_per_iteration_ms"] = per_iteration(rec)
    return rec


def static_pair(case: str, params: dict[str, Any], mesh: tuple[int, int], force: float,
                steps: int) -> dict[str, Any]:
    print(f"[{case}] mesh {mesh[0]}×{mesh[1]}, force {force:g}, {steps} load step(s)", flush=True)
    ours = pz.cantilever(**params, nx=mesh[0], ny=mesh[1], force=force, load_steps=steps)
    peer = ex.cantilever(**params, nx=mesh[0], ny=mesh[1], force=force, load_steps=steps)
    ours["wall_per_iteration_ms"] = per_iteration(ours)
    peer["wall_per_iteration_ms"] = per_iteration(peer)
    rec = {"case": case, "mesh": list(mesh), "force": force, "load_steps": steps,
           "piezoancf": ours, "exudyn": peer,
           "tip_rel_diff": {c: rel(ours["tip"][k], peer["tip"][k])
                            for k, c in enumerate("xyz") if abs(peer["tip"][k]) > 1e-9},
           "ratio_wall_per_iteration": peer["wall_per_iteration_ms"] / ours["wall_per_iteration_ms"],
           "ratio_vs_iteration_ms": peer["wall_per_iteration_ms"] / ours["iteration_ms"],
           "ratio_total": peer["wall_s"] / ours["wall_s"]}
    if case == "square":
        banded = banded_only(params, mesh, force, steps)
        rec["piezoancf_banded"] = banded
        rec["ratio_banded_wall_per_iteration"] = \
            peer["wall_per_iteration_ms"] / banded["wall_per_iteration_ms"]
    print(f"   piezoancf tip {ours['tip']}, {ours['newton_iterations']} its, "
          f"{ours['wall_per_iteration_ms']:.2f} ms/it (one iteration {ours['iteration_ms']:.2f} ms)")
    print(f"   exudyn    tip {peer['tip']}, {peer['newton_iterations']} its, "
          f"{peer['wall_per_iteration_ms']:.2f} ms/it; ratio {rec['ratio_wall_per_iteration']:.1f}×",
          flush=True)
    return rec


def pendulum_pair(n: int, t_end: float, mode: str) -> dict[str, Any]:
    """mode 'default': each code's default Newton (both modified); 'full': both full Newton."""
    print(f"[pendulum] {n}×{n}, {t_end:g} s, {mode} Newton", flush=True)
    common = dict(**PENDULUM, n=n, t_end=t_end, dt=PENDULUM_DT, rho_inf=PENDULUM_RHO)
    ours = pz.pendulum(**common, newton="modified" if mode == "default" else "full")
    peer = ex.pendulum(**common, modified=(mode == "default"))
    diffs = []
    for p, q in zip(ours["positions"], peer["positions"], strict=True):
        d = max(abs(a - b) for a, b in zip(p, q, strict=True))
        diffs.append(d)
    rec = {"case": "pendulum", "mesh": [n, n], "t_end": t_end, "dt": PENDULUM_DT,
           "rho_inf": PENDULUM_RHO, "mode": mode, "piezoancf": ours, "exudyn": peer,
           "corner_abs_diff_m": diffs,
           "corner_rel_diff": [d / PENDULUM["size"] for d in diffs],
           "ratio_total": peer["wall_s"] / ours["wall_s"],
           "ratio_wall_per_iteration": per_iteration(peer) / per_iteration(ours)}
    ours["ms_per_step"] = ours["wall_s"] / ours["steps"] * 1e3
    peer["ms_per_step"] = peer["wall_s"] / peer["steps"] * 1e3
    print(f"   piezoancf {ours['wall_s']:.2f} s, {ours['newton_iterations']} its; exudyn "
          f"{peer['wall_s']:.2f} s, {peer['newton_iterations']} its ({peer['jacobians']} Jacobians);"
          f" ratio {rec['ratio_total']:.1f}×; max corner diff {max(diffs):.2e} m", flush=True)
    return rec


STOPPING_MESH, STOPPING_T_END, STOPPING_SAMPLE = 4, 0.2, 0.02


def max_corner_diff(a: dict[str, Any], b: dict[str, Any]) -> float:
    return max(max(abs(x - y) for x, y in zip(p, q, strict=True))
               for p, q in zip(a["positions"], b["positions"], strict=True))


def stopping_record() -> dict[str, Any]:
    """How strict each code's default stopping test is, on the pendulum: its default answer
    against the same steps solved by full Newton to a 100× stricter tolerance (the discrete
    solution), next to the integrator's error (full Newton at dt against dt/2)."""
    print(f"[stopping] pendulum {STOPPING_MESH}×{STOPPING_MESH}, {STOPPING_T_END:g} s",
          flush=True)
    common = dict(**PENDULUM, n=STOPPING_MESH, t_end=STOPPING_T_END, dt=PENDULUM_DT,
                  rho_inf=PENDULUM_RHO, sample_every=STOPPING_SAMPLE)
    ours = pz.pendulum(**common)
    ours_exact = pz.pendulum(**common, newton="full", tolerance=1e-12)
    half = pz.pendulum(**{**common, "dt": PENDULUM_DT / 2}, newton="full", tolerance=1e-12)
    peer = ex.pendulum(**common, modified=True)
    peer_exact = ex.pendulum(**common, modified=False, tolerance=1e-10)
    rec = {"case": "stopping", "mesh": [STOPPING_MESH] * 2, "t_end": STOPPING_T_END,
           "newton_error_ours_m": max_corner_diff(ours, ours_exact),
           "newton_error_exudyn_m": max_corner_diff(peer, peer_exact),
           "integrator_error_m": max_corner_diff(ours_exact, half),
           "iterations_ours": ours["newton_iterations"],
           "iterations_exudyn": peer["newton_iterations"]}
    print(f"   Newton error ours {rec['newton_error_ours_m']:.1e} m, Exudyn "
          f"{rec['newton_error_exudyn_m']:.1e} m; integrator {rec['integrator_error_m']:.1e} m",
          flush=True)
    return rec


def markdown(result: dict[str, Any]) -> str:
    m = result["machine"]
    out = ["# piezoancf against Exudyn", "",
           "Generated by `make bench-peers` (`bench/peers/run_peers.py`); records in "
           "`results/bench/peers.json`. Both codes solve the same problems on the same mesh "
           "with 5×5 Gauss points (Exudyn's `useReducedOrderIntegration=0`), one thread "
           "each, Exudyn with its sparse solver (`EigenSparse`) and its `exudynCPPfast` build; "
           "see `bench/peers/README.md` for what is and is not the same.", "",
           f"Machine: `{m['platform']}`, nproc = {m['nproc']}, {m['cpu']}; Python "
           f"{m['python']}, Exudyn {m['exudyn']} ({m['exudyn_module']}). Wall times, one run "
           f"each (the machine is shared: ±30%).", ""]
    st = [r for r in result["records"] if r["case"] in ("cantilever", "cantilever-small")]
    if st:
        out += ["## 1. End-shear cantilever (L = 10, b = 1, h = 0.1, E = 1.2e6, ν = 0)", "",
                "| mesh | force (steps) | tip ux, uz piezoancf | tip ux, uz Exudyn | rel. diff ux, uz "
                "| Newton its (ours / Exudyn) | ms/it ours (one it.) | ms/it Exudyn | ratio |",
                "|---|---|---|---|---|---|---|---|---|"]
        for r in st:
            a, b = r["piezoancf"], r["exudyn"]
            d = r["tip_rel_diff"]
            out.append(
                f"| {r['mesh'][0]}×{r['mesh'][1]} | {r['force']:g} ({r['load_steps']}) "
                f"| {a['tip'][0]:.6g}, {a['tip'][2]:.6g} | {b['tip'][0]:.6g}, {b['tip'][2]:.6g} "
                f"| {d.get('x', 0):.1e}, {d.get('z', 0):.1e} "
                f"| {a['newton_iterations']} / {b['newton_iterations']} "
                f"| {a['wall_per_iteration_ms']:.2f} ({a['iteration_ms']:.2f}) "
                f"| {b['wall_per_iteration_ms']:.2f} | {r['ratio_wall_per_iteration']:.1f}× |")
        out.append("")
    sq = [r for r in result["records"] if r["case"] == "square"]
    if sq:
        s = SQUARE
        out += [f"## 2. Square cantilever plate (L = W = {s['length']:g}, h = {s['thickness']:g}, "
                f"E = {s['young']:g}, ν = {s['poisson']:g}; clamped at x = 0, total force "
                f"{SQUARE_FORCE:g} N along +z on x = L, one load step)", "",
                "| mesh | unknowns (ours) | tip uz piezoancf | tip uz Exudyn | rel. diff "
                "| Newton its (ours / Exudyn) | ms/it ours (one it.) | linear solver (ours) "
                "| ms/it Exudyn | ratio per it. | ratio total "
                "| ms/it ours, banded only | ratio, banded only |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in sq:
            a, b = r["piezoancf"], r["exudyn"]
            c = r.get("piezoancf_banded")
            banded = (f"{c['wall_per_iteration_ms']:.2f} | "
                      f"{r['ratio_banded_wall_per_iteration']:.1f}×") if c else "— | —"
            out.append(
                f"| {r['mesh'][0]}×{r['mesh'][1]} | {a['unknowns']} | {a['tip'][2]:.7g} "
                f"| {b['tip'][2]:.7g} | {r['tip_rel_diff'].get('z', 0):.1e} "
                f"| {a['newton_iterations']} / {b['newton_iterations']} "
                f"| {a['wall_per_iteration_ms']:.2f} ({a['iteration_ms']:.2f}) "
                f"| {solver_name(a)} "
                f"| {b['wall_per_iteration_ms']:.1f} | {r['ratio_wall_per_iteration']:.1f}× "
                f"| {r['ratio_total']:.1f}× | {banded} |")
        out += ["", "*Banded only*: piezoancf as installed without the optional `fast` extra "
                "(no PARDISO; `PIEZOANCF_SOLVER=banded`), the same solve again.", ""]
    pe = [r for r in result["records"] if r["case"] == "pendulum"]
    if pe:
        p = PENDULUM
        out += [f"## 3. Plate pendulum ({p['size']:g} × {p['size']:g} × {p['thickness']:g} m, "
                f"E = {p['young']:g} Pa, ν = {p['poisson']:g}, ρ = {p['density']:g}; corner on a "
                f"spherical joint, gravity; dt = {PENDULUM_DT:g}, ρ∞ = {PENDULUM_RHO:g})", "",
                "Newton: `default` is each code's default, both modified Newton: Exudyn keeps "
                "its Jacobian over many steps while the iteration contracts fast enough; "
                "piezoancf keeps or refreshes its factorization by the measured costs of an "
                "iteration and of a refresh (`summary.json`'s `newton_costs`: "
                + ", ".join(f"{r['mesh'][0]}×{r['mesh'][1]} "
                            f"{r['piezoancf']['newton_costs']['iteration'] * 1e3:.2f} and "
                            f"{r['piezoancf']['newton_costs']['refresh'] * 1e3:.2f} ms"
                            for r in pe if r['piezoancf'].get('newton_costs'))
                + "). `full` refactorizes every iteration in both. The iteration counts differ "
                "with the stopping tests (below).", "",
                "| mesh | t_end | Newton | total s ours | total s Exudyn | ms/step ours | "
                "ms/step Exudyn | its (ours / Exudyn) | Jacobians (ours / Exudyn) | ratio total "
                "| max corner diff (m) |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in pe:
            a, b = r["piezoancf"], r["exudyn"]
            out.append(
                f"| {r['mesh'][0]}×{r['mesh'][1]} | {r['t_end']:g} | {r['mode']} "
                f"| {a['wall_s']:.2f} | {b['wall_s']:.2f} | {a['ms_per_step']:.2f} "
                f"| {b['ms_per_step']:.2f} | {a['newton_iterations']} / {b['newton_iterations']} "
                f"| {sum(a.get('linear_solver', {}).values())} / {b['jacobians']} "
                f"| {r['ratio_total']:.1f}× | {max(r['corner_abs_diff_m']):.1e} |")
        out.append("")
        for r in pe:
            if r["mode"] != "default":
                continue
            a, b = r["piezoancf"], r["exudyn"]
            out += [f"Free corner (x, y, z) in m, {r['mesh'][0]}×{r['mesh'][1]}:", "",
                    "| t (s) | piezoancf | Exudyn | max abs diff |", "|---|---|---|---|"]
            for t, pa, pb, d in zip(a["times"], a["positions"], b["positions"],
                                    r["corner_abs_diff_m"], strict=True):
                out.append(f"| {t:.1f} | {pa[0]:.6f}, {pa[1]:.6f}, {pa[2]:.6f} "
                           f"| {pb[0]:.6f}, {pb[1]:.6f}, {pb[2]:.6f} | {d:.1e} |")
            out.append("")
    out += ["## Where the formulations differ", "",
            "- **Curvature.** piezoancf: `κ_αβ = r_αβ·n̂` with the unit normal "
            "([physics.md](physics.md#kinematics)). "
            "Exudyn 1.13.6 divides by the slope length: on one element held at "
            "`r = (1.1x, 1.2y, 0.15x²)` with the membrane stiffness set to zero, its bending "
            "energy equals `½D∫(r_xx·n̂/|r_x|)²dA` to 1e-15 (`bench/peers/README.md`); ours, "
            "`½D∫(r_xx·n̂)²dA`, is 24% larger there. The two agree to the membrane strain "
            "(`|r_x| − 1`), so in the small-deflection cases (1, small force; 2) the answers agree "
            "to ≤ 4e-5 (uz: ≤ 2e-8); at the large end-shear load the membrane strain is larger "
            "and the tips differ by 6e-5 (ux) and 6e-6 (uz).",
            "- **Supports.** Exudyn holds clamped coordinates and the spherical joint with "
            "Lagrange multipliers (`CoordinateConstraint`, 9 per clamped node); piezoancf "
            "holds the same 9 (`fix = \"all\"`) by elimination and uses multipliers for the "
            "joint only.",
            stopping_text(result),
            "- **Time integration.** Both generalized-α with ρ∞ = 0.9, index 3, fixed dt; "
            "piezoancf uses the Arnold–Brüls parameters and a consistent start; Exudyn computes "
            "initial accelerations (`computeInitialAccelerations`). The pendulum corners agree "
            "to 5e-6 m at 0.1 s and drift apart later (a phase difference of the swinging, "
            "heavy, soft plate whose membrane stretch, and so the curvature normalization, "
            "matters); the table gives the actual differences.",
            "- **Quadrature.** 5×5 Gauss in both for stiffness; Exudyn integrates the mass "
            "matrix with 5×5 Gauss (exact), piezoancf exactly.", ""]
    solvers = "; ".join(f"{r['case']} {r['mesh'][0]}×{r['mesh'][1]}: {solver_name(r['piezoancf'])}"
                        for r in result["records"] if r["case"] not in ("square", "stopping"))
    out += ["ms/it: solve wall time / Newton iterations (piezoancf: also one iteration at the "
            "converged state, residual + exact Jacobian + factorization and solve, best of 3, in "
            "brackets). piezoancf's linear solver (`summary.json` names: `banded` and "
            "`bordered` Cholesky, `pardiso_spd` PARDISO's Cholesky, one BLAS/MKL thread): "
            f"{solvers}. Before the cases, each code ran one untimed solve ({WARM_UP}). "
            "ratio = Exudyn / piezoancf ms/it. Iteration counts differ because the stopping "
            "tests differ (piezoancf: increments ≤ 1e-10 per field in its scale; Exudyn: "
            "residual ≤ 1e-8 × its initial value, its default, since 1e-10 does not converge "
            "in its statics).", ""]
    return "\n".join(out)


def stopping_text(result: dict[str, Any]) -> str:
    text = ("- **Stopping tests.** piezoancf: every increment per field ≤ 1e-10 in its scale "
            "(positions × the plate size, slopes × 1, multipliers × a force scale); Exudyn: "
            "residual ≤ 1e-8 × its value at the step's start (its default; 1e-10 stalls in "
            "its statics).")
    rec = next((r for r in result["records"] if r["case"] == "stopping"), None)
    if rec is None:
        return text
    return text + (
        f" Measured on the pendulum ({rec['mesh'][0]}×{rec['mesh'][1]}, {rec['t_end']:g} s, "
        f"the corner every {STOPPING_SAMPLE:g} s), each code's default answer against the same "
        "steps solved by full Newton to a 100× stricter tolerance: piezoancf's differs by "
        f"{rec['newton_error_ours_m']:.1e} m ({rec['iterations_ours']} iterations), Exudyn's "
        f"by {rec['newton_error_exudyn_m']:.1e} m ({rec['iterations_exudyn']} iterations); "
        "the integrator's own error there (piezoancf at dt against dt/2) is "
        f"{rec['integrator_error_m']:.1e} m. Both Newton errors are far below the "
        "integrator's; piezoancf's stopping test is the stricter, its error "
        f"{rec['newton_error_exudyn_m'] / max(rec['newton_error_ours_m'], 1e-300):.0f}× "
        "smaller than Exudyn's, with "
        f"{rec['iterations_ours'] / rec['iterations_exudyn']:.2f}× Exudyn's iterations.")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small meshes, short times")
    ap.add_argument("--json", type=Path, default=ROOT / "results" / "bench" / "peers.json")
    ap.add_argument("--md", type=Path, default=ROOT / "docs" / "peers.md")
    ap.add_argument("--only", choices=("cantilever", "square", "pendulum"), action="append")
    ap.add_argument("--from-json", type=Path, help="only re-render the Markdown of a JSON")
    args = ap.parse_args(argv)
    if args.from_json is not None:
        args.md.write_text(markdown(json.loads(args.from_json.read_text())))
        print(f"wrote {args.md}")
        return 0
    only = set(args.only or ("cantilever", "square", "pendulum"))
    start = time.perf_counter()
    warm_up()
    records: list[dict[str, Any]] = []
    if "cantilever" in only:
        meshes = [(16, 1)] if args.quick else [(16, 1), (32, 2)]
        for mesh in meshes:
            records.append(static_pair("cantilever-small", CANTILEVER, mesh, SMALL_FORCE, 1))
        for mesh in meshes:
            records.append(static_pair("cantilever", CANTILEVER, mesh, CANTILEVER_FORCE,
                                       CANTILEVER_STEPS))
    if "square" in only:
        for n in ((4, 8) if args.quick else (4, 8, 16, 32)):
            records.append(static_pair("square", SQUARE, (n, n), SQUARE_FORCE, 1))
    if "pendulum" in only:
        runs = [(4, 0.2, "default")] if args.quick else \
            [(4, 1.0, "default"), (8, 1.0, "default"), (4, 0.3, "full"), (8, 0.3, "full")]
        for n, t_end, mode in runs:
            records.append(pendulum_pair(n, t_end, mode))
        if not args.quick:
            records.append(stopping_record())
    result = {"machine": machine(), "quick": args.quick, "records": records,
              "parameters": {"cantilever": CANTILEVER, "cantilever_force": CANTILEVER_FORCE,
                             "cantilever_steps": CANTILEVER_STEPS, "small_force": SMALL_FORCE,
                             "square": SQUARE, "square_force": SQUARE_FORCE,
                             "pendulum": PENDULUM, "dt": PENDULUM_DT, "rho_inf": PENDULUM_RHO,
                             "warm_up": WARM_UP},
              "run_seconds": time.perf_counter() - start}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    args.md.parent.mkdir(parents=True, exist_ok=True)
    args.md.write_text(markdown(result))
    print(f"wrote {args.json} and {args.md} ({result['run_seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
