"""Kernel benchmarks (``piezoancf bench kernels``): µs per element, C against Python, one run.

Timings are best-of-N wall times of one batched kernel call over ``elements`` elements;
ratios between backends are measured in the same run (the machines are noisy).
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..fem.kernels import (
    BACKENDS,
    EFFECT_INFO,
    GENERATED_DIR,
    LAMINATE_INFO,
    BackendError,
    load_backend,
)
from ..fem.quadrature import area_rule
from ..generated import sections
from ..scene.materials import PVDF

ELEMENT = (0.1 / 20, 0.1 / 20)  # a 20×20 mesh of the paper's plate
COUPLED = ("membrane", "bending", "piezo", "dielectric")
# the fused laminate kernel's parts (FORMULATION §13), timed separately and summed like COUPLED
LAMINATE = ("laminate_membrane", "laminate_bending", "membrane_bending", "laminate_piezo",
            "piezo_bending", "laminate_dielectric")
# two piezoelectric layers: laminate_coupled for layer 1 and layer 2's three per-layer kernels
TWO_LAYERS = ("laminate_coupled", "laminate_piezo", "piezo_bending", "laminate_dielectric")
KERNEL_INFO = {**EFFECT_INFO, **LAMINATE_INFO}


def effect_parameters(effect: str, thickness: float = 1e-3) -> np.ndarray:
    """PVDF parameters in the order the kernel's catalogue entry names them."""
    m = PVDF
    values = {"h": thickness, "young": m.young, "poisson": m.poisson, "d31": m.d31,
              "d32": m.d32, "rel_permittivity": m.rel_permittivity}
    if effect in LAMINATE_INFO:  # the unimorph-curl section: PVDF 28 µm on PET 100 µm
        sec = sections.section([{"h": 100e-6, "young": 4e9, "poisson": 0.38},
                                {"h": 28e-6, "young": m.young, "poisson": m.poisson,
                                 "poling": 1, "d31": m.d31, "d32": m.d32,
                                 "rel_permittivity": m.rel_permittivity}])
        values = {**sec, **sec["layers"][0],
                  **{k + "_2": v for k, v in sec["layers"][0].items()}}  # laminate_coupled2
    return np.array([values[p] for p in KERNEL_INFO[effect].params], dtype=float)


def _states(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A perturbed flat element geometry (n copies) and random potentials."""
    rng = np.random.default_rng(seed)
    l, w = ELEMENT
    e = np.zeros((4, 3, 3))
    for j, (x, y) in enumerate([(0, 0), (l, 0), (l, w), (0, w)]):
        e[j] = [[x, y, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    ep = e.reshape(36)[None, :] + 1e-3 * rng.standard_normal((n, 36))
    ee = 100.0 * rng.standard_normal((n, 12))
    return ep, ee


def best_time(fn: Callable[[], Any], min_time: float = 0.2, repeats: int = 5) -> float:
    """Best of ``repeats`` averages, each over enough calls to last ``min_time``/repeats."""
    fn()
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < min_time / repeats:
        fn()
        calls += 1
    calls = max(calls, 1)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def contraction_flops(effect: str, jacobian: bool) -> int:
    """Flops per point outside the generated point code (the template C): the gather
    g = B e, f += Bᵀ dW and, with the Jacobian, the D ⊗ I3 contraction as the template
    does it (6 component pairs of 12×12 blocks, transposed accumulators)."""
    info = KERNEL_INFO[effect]
    nm, ne = len(info.mech), len(info.elec)
    nv = 3 * nm + ne
    flops = 2 * 12 * nv * 2  # gather and force: one multiply-add per term
    if jacobian:
        flops += nv * nv  # h *= weight
        flops += 2 * (nm * 6 * nm * 12 + 6 * nm * 144)  # g3 and K_PP, 6 component pairs
        if nm and ne:
            flops += 2 * (3 * ne * nm * 12 + 3 * ne * 144)  # K_PE
        flops += 2 * (ne * ne * 12 + ne * 144)  # K_EE
    return flops


def kernel_records(elements: int = 400, quadratures: tuple[int, ...] = (4, 5),
                   min_time: float = 0.2) -> list[dict[str, Any]]:
    """µs per element for each effect, the fused coupled kernel and the four separately, and
    the fused laminate kernel and its six parts separately."""
    backends = []
    for name in BACKENDS:
        try:
            backends.append(load_backend(name))
        except BackendError as exc:
            print(f"skipping backend {name}: {exc}")
    ep, ee = _states(elements)
    records = []
    for backend in backends:
        for nq in quadratures:
            rule = area_rule(nq, *ELEMENT)
            for jacobian in (False, True):
                timed: dict[str, float] = {}  # a kernel in two groups is timed once
                for parts, fused, label in (
                        (COUPLED, ("coupled", "coupled_inplane"), "+".join(COUPLED)),
                        (LAMINATE, ("laminate_coupled",), "+".join(LAMINATE)),
                        (TWO_LAYERS, ("laminate_coupled2",),
                         "laminate_coupled+layer 2 (" + "+".join(TWO_LAYERS[1:]) + ")")):
                    separate = 0.0
                    for effect in (*parts, *fused):
                        if effect in timed:
                            separate += timed[effect] if effect in parts else 0.0
                            continue
                        kernel = backend[effect]
                        p = effect_parameters(effect)
                        x = ee if KERNEL_INFO[effect].layers == 1 else np.concatenate([ee, ee], 1)
                        seconds = best_time(lambda k=kernel, p=p, r=rule, j=jacobian, x=x: k.element(
                            r.tab, r.wq, p, ep, x, True, j), min_time)
                        timed[effect] = seconds
                        info = KERNEL_INFO[effect]
                        flops = (info.ops["wgh" if jacobian else "wg"]
                                 + contraction_flops(effect, jacobian)) * nq * nq
                        if effect in parts:
                            separate += seconds
                        records.append({"effects": "+".join(info.components),
                                        "backend": backend.name, "quadrature": nq,
                                        "jacobian": jacobian, "elements": elements,
                                        "fused": info.fused,
                                        "us_per_element": seconds / elements * 1e6,
                                        "gflops": flops * elements / seconds / 1e9})
                    records.append({"effects": label, "backend": backend.name,
                                    "quadrature": nq, "jacobian": jacobian, "elements": elements,
                                    "fused": False, "us_per_element": separate / elements * 1e6})
    return records


def code_size() -> dict[str, int]:
    return {p.name: p.stat().st_size for p in sorted(GENERATED_DIR.glob("*.c"))}


def codegen_seconds() -> float:
    """Wall time of a full regeneration into a temporary folder (needs the codegen extra)."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "piezoancf.codegen", "--out", tmp], check=True,
                       capture_output=True, env={"PYTHONHASHSEED": "0", "PATH": "/usr/bin:/bin"})
        return time.perf_counter() - start


def print_table(records: list[dict[str, Any]]) -> None:
    rows: dict[tuple, dict[str, dict]] = {}
    for r in records:
        label = r["effects"] + (" (fused)" if r["fused"] else "") if "+" in r["effects"] else r["effects"]
        rows.setdefault((label, r["quadrature"], r["jacobian"]), {})[r["backend"]] = r
    print(f"{'effects':<42} {'gauss':>5} {'jac':>4} {'C µs/el':>9} {'C GFLOP/s':>9} "
          f"{'Py µs/el':>9} {'Py/C':>6}")
    for (label, nq, jac), by_backend in rows.items():
        c, py = by_backend.get("c"), by_backend.get("python")
        c_us = c["us_per_element"] if c else None
        py_us = py["us_per_element"] if py else None
        ratio = f"{py_us / c_us:6.1f}" if c_us and py_us else "     -"
        rate = f"{c['gflops']:9.2f}" if c and "gflops" in c else "        -"
        print(f"{label:<42} {nq:>5} {'yes' if jac else 'no':>4} "
              f"{c_us if c_us else float('nan'):9.2f} {rate} "
              f"{py_us if py_us else float('nan'):9.2f} {ratio}")


def run_bench(what: str, json_path: Path | None, with_codegen: bool = False,
              plot: Path | None = None) -> dict[str, Any]:
    """``what``: kernels, newton, solvers, dynamic, scaling, modal or all; everything lands
    in one JSON."""
    result: dict[str, Any] = {"machine": {"platform": platform.platform(),
                                          "processor": platform.processor(),
                                          "python": platform.python_version()}}
    try:
        result["build_flags"] = load_backend("c").build_flags
    except BackendError:
        result["build_flags"] = None
    if what in ("kernels", "all"):
        result["kernels"] = kernel_records()
        print_table(result["kernels"])
        result["generated_c_bytes"] = code_size()
        print("generated C:", ", ".join(f"{k} {v / 1024:.0f} KiB" for k, v in code_size().items()))
    if with_codegen:
        result["codegen_seconds"] = codegen_seconds()
        print(f"make codegen (full regeneration): {result['codegen_seconds']:.1f} s")
    if what in ("newton", "all"):
        result["newton"] = newton_records()
    if what in ("solvers", "all"):
        result["solvers"] = solver_records()
    if what in ("dynamic", "all"):
        result["dynamic"] = dynamic_records()
        result["static_newton"] = static_newton_records()
    if what in ("scaling", "all"):
        result["scaling"] = scaling_records(plot=plot)
    if what in ("modal", "all"):
        result["modal"] = linearised_records()
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        previous = json.loads(json_path.read_text()) if json_path.exists() else {}
        previous.update(result)
        json_path.write_text(json.dumps(previous, indent=2) + "\n")
        print(f"wrote {json_path}")
    return result


def newton_records(meshes: tuple[int, ...] = (6, 20, 40), scene_name: str = "paper-4.1",
                   backend: str | None = None, min_time: float = 0.5,
                   verbose: bool = True) -> list[dict[str, Any]]:
    """Time per Newton iteration of a static scene: assembly (kernels, and the gather and
    scatter outside them) and the scaled sparse LU, at the converged state."""
    from ..fem.assembly import Problem
    from ..scene.schema import load_scene_file
    from ..solvers.static import LinearSolver, solve_static

    records = []
    for n in meshes:
        scene = load_scene_file(scene_name, [f"plate.mesh=[{n},{n}]"])
        problem = Problem(scene, backend)
        result = solve_static(problem)
        x = result.steps[-1].x
        lam = result.steps[-1].lam
        scales = problem.load_scales(1.0)
        # the fastest of the assembly calls, and the time its kernels took inside it
        # (Problem.kernel_seconds, summed over the chunks of elements)
        problem.residual_and_jacobian(x, lam, scales)
        assembly = kernels = float("inf")
        deadline = time.perf_counter() + min_time
        while time.perf_counter() < deadline or assembly == float("inf"):
            before = sum(problem.kernel_seconds.values())
            start = time.perf_counter()
            problem.residual_and_jacobian(x, lam, scales)
            wall = time.perf_counter() - start
            if wall < assembly:
                assembly, kernels = wall, sum(problem.kernel_seconds.values()) - before
        r, jac = problem.residual_and_jacobian(x, lam, scales)
        linear = LinearSolver()
        solve = best_time(lambda j=jac, r=r, s=linear, o=problem.ordering: s.solve(j, -r, o),
                          min_time, 3)
        records.append({"scene": scene_name, "mesh": n, "unknowns": problem.n_unknowns,
                        "backend": problem.backend.name,
                        "newton_iterations": result.newton_iterations,
                        "assembly_ms": assembly * 1e3, "kernel_ms": kernels * 1e3,
                        "outside_kernels_ms": (assembly - kernels) * 1e3,
                        "factorization_ms": solve * 1e3,
                        "iteration_ms": (assembly + solve) * 1e3})
    if verbose:
        print(f"{'scene':<10} {'mesh':>6} {'unknowns':>9} {'its':>4} {'assembly':>9} "
              f"{'(kernels':>9} {'outside)':>9} {'LU+solve':>9} {'iteration':>10}  [ms]")
        for r in records:
            print(f"{r['scene']:<10} {r['mesh']:>3}×{r['mesh']:<2} {r['unknowns']:>9} "
                  f"{r['newton_iterations']:>4} {r['assembly_ms']:>9.2f} {r['kernel_ms']:>9.2f} "
                  f"{r['outside_kernels_ms']:>9.2f} {r['factorization_ms']:>9.2f} "
                  f"{r['iteration_ms']:>10.2f}")
    return records


def _square_cantilever(n: int):
    """A clamped 1 m square plate (h = 0.01, E = 1e7, ν = 0.3) under a small edge force: the
    positive definite mechanical matrix of bench/peers' square-plate case."""
    from ..scene.model import Material, Model, loads

    model = Model(name="square-cantilever")
    plate = model.add_plate(size=(1.0, 1.0), thickness=0.01, mesh=(n, n), quadrature=5,
                            material=Material(young=1e7, poisson=0.3, density=1.0))
    model.fix_all(plate.edge(x=0.0))  # as bench/peers holds it: all 9 coordinates
    model.add_load(loads.EdgeForce(plate.edge(x=1.0), (0.0, 0.0, 0.01)))
    return model.to_scene()


def _pendulum(n: int):
    """The plate pendulum of bench/peers (0.3 m square, corner on a spherical joint)."""
    from ..scene.model import Material, Model, loads

    model = Model(name="pendulum", analysis="dynamic")
    plate = model.add_plate(size=(0.3, 0.3), thickness=0.01, mesh=(n, n), quadrature=5,
                            material=Material(young=1e6, poisson=0.3, density=7810.0))
    model.add_joint(plate.node(0.0, 0.0), kind="spherical")
    model.add_load(loads.Gravity((0.0, 0.0, -9.81)))
    model.set_dynamic(t_end=0.01, dt=1e-3)
    return model.to_scene()


def solver_records(min_time: float = 0.3, verbose: bool = True) -> list[dict[str, Any]]:
    """ms per scaled factorization + solve of one Newton matrix (at the reference state) by
    each linear-solver path that takes it, measured in the same run."""
    from ..fem.assembly import Problem
    from ..la.linear import LinearSolver, pardiso_available
    from ..scene.schema import load_scene_file
    from ..solvers.genalpha import alpha_parameters, iteration_matrix

    cases = [("square plate, mechanical", n, _square_cantilever(n)) for n in (16, 32)]
    cases += [("pendulum, dynamic, joint", 32, _pendulum(32))]
    cases += [("paper-4.1, coupled", n, load_scene_file("paper-4.1", [f"plate.mesh=[{n},{n}]"]))
              for n in (16, 40)]
    cases += [("paper-4.4, coupled, dynamic", n,
               load_scene_file("paper-4.4", [f"plate.mesh=[{n},{n}]"])) for n in (6, 12, 24)]
    choices = ["auto", "banded", "superlu"] + (["pardiso"] if pardiso_available() else [])
    records = []
    for name, n, scene in cases:
        problem = Problem(scene)
        scales = problem.load_scales(1.0, 0.0 if scene.analysis == "dynamic" else None)
        x = problem.prescribed(problem.reference_state(), scales)
        lam = np.zeros(problem.n_mult)
        if scene.analysis == "dynamic":  # M/(βh²) + K with the joint's multipliers, h = 1 ms
            bp = 1.0 / (alpha_parameters(0.9)[3] * 1e-3 ** 2)
            jac = iteration_matrix(problem, x, lam, scales, bp, scaled=False)
            r = np.cos(np.arange(jac.shape[0]))
        else:
            r, jac = problem.residual_and_jacobian(x, lam, scales)
        for choice in choices:
            solver = LinearSolver(choice=choice)
            seconds = best_time(lambda s=solver, j=jac, r=r, o=problem.ordering:
                                s.solve(j, -r, o), min_time, 3)
            # a kept factorization's solve alone (modified Newton's iteration)
            solve = best_time(lambda f=solver.last, r=r: f.solve(-r), min_time, 3)
            records.append({"matrix": name, "mesh": n, "unknowns": problem.n_unknowns,
                            "asked": choice, "backend": solver.backend,
                            "ms": seconds * 1e3, "solve_ms": solve * 1e3})
    if verbose:
        print(f"{'matrix':<28} {'mesh':>6} {'unknowns':>9} {'asked':>8} {'used':>21} {'ms':>8} "
              f"{'solve ms':>9}")
        for rec in records:
            print(f"{rec['matrix']:<28} {rec['mesh']:>3}×{rec['mesh']:<2} {rec['unknowns']:>9} "
                  f"{rec['asked']:>8} {rec['backend']:>21} {rec['ms']:>8.2f} "
                  f"{rec['solve_ms']:>9.3f}")
    return records


def dynamic_records(cases: tuple[tuple[int, float], ...] = ((6, 1.0), (12, 0.1)),
                    scene_name: str = "paper-4.4",
                    backend: str | None = None) -> list[dict[str, Any]]:
    """Seconds per time step and Newton iterations per step, full and modified Newton."""
    from ..fem.assembly import Problem
    from ..scene.schema import load_scene_file
    from ..solvers.genalpha import NEWTON_VARIANTS, solve_dynamic

    records = []
    for n, t_end in cases:
        for newton in NEWTON_VARIANTS:
            scene = load_scene_file(scene_name, [f"plate.mesh=[{n},{n}]",
                                                 f"dynamic.t_end={t_end}"])
            problem = Problem(scene, backend)
            start = time.perf_counter()
            result = solve_dynamic(problem, progress=False, newton=newton)
            wall = time.perf_counter() - start
            records.append({"scene": scene_name, "mesh": n, "t_end": t_end,
                            "steps": result.steps, "newton": newton,
                            "unknowns": problem.n_unknowns, "wall_s": wall,
                            "ms_per_step": wall / result.steps * 1e3,
                            "iterations_per_step": result.newton_iterations / result.steps,
                            "assembly_s": result.assembly_seconds,
                            "linear_solve_s": result.solve_seconds})
    print(f"{'scene':<10} {'mesh':>6} {'steps':>6} {'newton':>9} {'wall s':>8} {'ms/step':>8} "
          f"{'its/step':>9} {'assembly s':>11} {'LU s':>7}")
    for r in records:
        print(f"{r['scene']:<10} {r['mesh']:>3}×{r['mesh']:<2} {r['steps']:>6} {r['newton']:>9} "
              f"{r['wall_s']:>8.2f} {r['ms_per_step']:>8.2f} {r['iterations_per_step']:>9.2f} "
              f"{r['assembly_s']:>11.2f} {r['linear_solve_s']:>7.2f}")
    return records


def static_newton_records(meshes: tuple[tuple[int, int], ...] = ((16, 1), (32, 2))
                          ) -> list[dict[str, Any]]:
    """Full against modified Newton on the end-shear cantilever (L = 10, b = 1, h = 0.1,
    E = 1.2e6, ν = 0, tip force 4 in 10 load steps; the tip rises to about 0.67 L)."""
    from ..fem.assembly import Problem
    from ..scene.schema import NEWTON_VARIANTS, load_scene_dict
    from ..solvers.static import solve_static

    records = []
    for mesh in meshes:
        for newton in NEWTON_VARIANTS:
            scene = load_scene_dict({
                "name": "end-shear", "material": {"young": 1.2e6, "poisson": 0.0},
                "plate": {"length": 10.0, "width": 1.0, "thickness": 0.1, "mesh": list(mesh)},
                "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
                "load": [{"kind": "edge_force", "at": {"x": 10.0}, "force": [0.0, 0.0, 4.0]}],
                "probe": [{"name": "tip", "at": {"x": 10.0, "y": 0.5}}],
                "static": {"steps": 10, "newton": newton}})
            problem = Problem(scene)
            start = time.perf_counter()
            result = solve_static(problem)
            wall = time.perf_counter() - start
            tip = problem.probe_values(result.steps[-1].x)["tip"]
            records.append({"scene": "end-shear", "mesh": f"{mesh[0]}x{mesh[1]}",
                            "newton": newton, "iterations": result.newton_iterations,
                            "wall_ms": wall * 1e3, "tip_ux": tip["ux"], "tip_uz": tip["uz"]})
    print(f"{'scene':<10} {'mesh':>6} {'newton':>9} {'its':>5} {'wall ms':>8} {'tip ux':>12} "
          f"{'tip uz':>12}")
    for r in records:
        print(f"{r['scene']:<10} {r['mesh']:>6} {r['newton']:>9} {r['iterations']:>5} "
              f"{r['wall_ms']:>8.1f} {r['tip_ux']:>12.8f} {r['tip_uz']:>12.8f}")
    return records


def scaling_records(meshes: tuple[int, ...] = (4, 8, 16, 32, 64),
                    plot: Path | None = None) -> dict[str, Any]:
    """Time per Newton iteration against unknowns (4.1), with fitted power laws."""
    records = newton_records(meshes, min_time=0.3, verbose=True)
    n = np.array([r["unknowns"] for r in records], dtype=float)
    fits = {}
    for key in ("assembly_ms", "factorization_ms"):
        t = np.array([r[key] for r in records])
        big = n >= n[len(n) // 2]  # fit the larger half, where the asymptotics show
        fits[key] = float(np.polyfit(np.log(n[big]), np.log(t[big]), 1)[0])
    print("fitted exponents (time ∝ unknowns^p): " +
          ", ".join(f"{k.split('_')[0]} p = {v:.2f}" for k, v in fits.items()))
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for key, label in (("assembly_ms", "assembly"), ("factorization_ms", "LU + solve")):
            ax.loglog(n, [r[key] for r in records], "o-", label=f"{label} (p = {fits[key]:.2f})")
        for r in records:
            ax.annotate(f"{r['mesh']}×{r['mesh']}", (r["unknowns"], r["factorization_ms"]),
                        textcoords="offset points", xytext=(4, -10), fontsize=8)
        ax.set_xlabel("unknowns")
        ax.set_ylabel("time per Newton iteration (ms)")
        ax.set_title("paper-4.1 (coupled, in-plane model): cost growth")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
        fig.tight_layout()
        plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(plot, dpi=110)
        plt.close(fig)
        print(f"wrote {plot}")
    return {"records": records, "exponents": fits}


def linearised_records(mesh: int = 32, modes: int = 10, repeats: int = 2,
                       verbose: bool = True, sweep: int = 60) -> list[dict[str, Any]]:
    """Modal (``modes`` lowest, short and open circuit) and harmonic frequencies of the
    coupled PVDF plate clamped on one edge, ``mesh``×``mesh``: the wall time of each part
    (best of ``repeats``), the linearisation (one Jacobian) apart; and the time per
    frequency of a ``sweep``-frequency sweep over 10–200 Hz by each harmonic method (one
    run each, in the same process)."""
    from ..fem.assembly import Problem
    from ..scene.schema import ModalSettings, load_scene_dict
    from ..solvers.harmonic import excitation, harmonic_matrices
    from ..solvers.linearised import linearise
    from ..solvers.modal import solve_modal

    scene = load_scene_dict({
        "name": "plate-modes", "analysis": "harmonic", "material": "pvdf",
        "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": [mesh, mesh]},
        "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
        "load": [{"kind": "edge_force", "at": {"x": 0.1}, "force": [0.0, 0.0, 1e-3]}],
        "harmonic": {"frequencies": [100.0]}, "damping": {"beta": 1e-4}})
    problem = Problem(scene)
    records: list[dict[str, Any]] = []
    lin = linearise(problem, "reference")
    best: dict[str, float] = {}
    for _ in range(repeats):
        start = time.perf_counter()
        lin = linearise(problem, "reference")
        best["linearise"] = min(best.get("linearise", np.inf), time.perf_counter() - start)
        for circuit in ("short", "open"):
            result = solve_modal(problem, ModalSettings(modes=modes, circuit=circuit), lin)
            best[circuit] = min(best.get(circuit, np.inf), result.seconds[circuit])
        start = time.perf_counter()
        matrices = harmonic_matrices(problem, lin, scene.damping)
        rhs, _ = excitation(problem, lin, (0,))
        best["harmonic_set_up"] = min(best.get("harmonic_set_up", np.inf),
                                      time.perf_counter() - start)
        for case, f in (("harmonic_first", 100.0), ("harmonic_frequency", 101.0)):
            start = time.perf_counter()
            matrices.solve(2 * np.pi * f, rhs)
            best[case] = min(best.get(case, np.inf), time.perf_counter() - start)
    # a sweep through the plate's modes (the first near 17 Hz), both methods, once
    counts: dict[str, dict[str, int]] = {}
    for method in ("reduced", "direct"):
        solver = matrices.sweep(rhs, method)
        start = time.perf_counter()
        for f in np.linspace(10.0, 200.0, sweep):
            solver.solve(2 * np.pi * f)
        best[f"sweep_{method}"] = (time.perf_counter() - start) / sweep
        counts[method] = dict(solver.counts)
    unknowns = problem.unknown_counts()
    for what, seconds in best.items():
        method = what.removeprefix("sweep_")
        extra = {"frequencies": sweep, **counts[method]} if method in counts else {}
        records.append({"case": what, "mesh": mesh, "modes": modes, **unknowns, **extra,
                        "seconds": seconds})
    if verbose:
        print(f"modal / harmonic, coupled PVDF plate {mesh}×{mesh} ({unknowns['mechanical']} "
              f"mechanical + {unknowns['electrical']} electric unknowns), best of {repeats}:")
        names = {"linearise": "Jacobian and mass matrix", "short": f"modal, {modes} modes, "
                 "short circuit", "open": f"modal, {modes} modes, open circuit",
                 "harmonic_set_up": "harmonic set-up (pattern, damping, excitation)",
                 "harmonic_first": "harmonic, first frequency (+ the solver's analysis)",
                 "harmonic_frequency": "harmonic, each further frequency",
                 "sweep_reduced": f"sweep 10–200 Hz ({sweep} f), reduced, per frequency",
                 "sweep_direct": f"sweep 10–200 Hz ({sweep} f), direct, per frequency"}
        for r in records:
            factorized = f"  ({r['factorized']} factorizations)" if "factorized" in r else ""
            print(f"  {names[r['case']]:<52} {r['seconds']:8.3f} s{factorized}")
        print(f"  the reduced sweep is {best['sweep_direct'] / best['sweep_reduced']:.1f}× "
              "faster per frequency than a factorization each (same run)")
    return records
