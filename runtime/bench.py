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

from .kernels import BACKENDS, EFFECT_INFO, GENERATED_DIR, BackendError, load_backend
from .materials import PVDF
from .quadrature import area_rule

ELEMENT = (0.1 / 20, 0.1 / 20)  # a 20×20 mesh of the paper's plate
COUPLED = ("membrane", "bending", "piezo", "dielectric")


def effect_parameters(effect: str, thickness: float = 1e-3) -> np.ndarray:
    m = PVDF
    values = {
        "membrane": [thickness, m.young, m.poisson],
        "bending": [thickness, m.young, m.poisson],
        "piezo": [m.young, m.poisson, m.d31, m.d32],
        "dielectric": [thickness, m.rel_permittivity, m.young, m.poisson, m.d31, m.d32],
    }
    return np.array(values[effect], dtype=float)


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


def kernel_records(elements: int = 400, quadratures: tuple[int, ...] = (4, 5),
                   min_time: float = 0.2) -> list[dict[str, Any]]:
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
                total = 0.0
                for effect in COUPLED:
                    kernel = backend[effect]
                    p = effect_parameters(effect)
                    seconds = best_time(lambda k=kernel, p=p, r=rule, j=jacobian: k.element(
                        r.tab, r.wq, p, ep, ee, True, j), min_time)
                    total += seconds
                    records.append({"effects": effect, "backend": backend.name,
                                    "quadrature": nq, "jacobian": jacobian,
                                    "elements": elements,
                                    "us_per_element": seconds / elements * 1e6})
                records.append({"effects": "+".join(COUPLED), "backend": backend.name,
                                "quadrature": nq, "jacobian": jacobian, "elements": elements,
                                "us_per_element": total / elements * 1e6})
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


def flops_per_element(effect: str, nq: int, jacobian: bool) -> float:
    """Point-code operations (SymPy count) times points: a floor for the achieved rate."""
    ops = EFFECT_INFO[effect].ops["wgh" if jacobian else "wg"]
    return float(ops * nq * nq)


def print_table(records: list[dict[str, Any]]) -> None:
    rows: dict[tuple, dict[str, float]] = {}
    for r in records:
        rows.setdefault((r["effects"], r["quadrature"], r["jacobian"]), {})[r["backend"]] = \
            r["us_per_element"]
    print(f"{'effects':<36} {'gauss':>5} {'jac':>4} {'C µs/el':>9} {'Py µs/el':>9} {'Py/C':>6}")
    for (effects, nq, jac), by_backend in rows.items():
        c, py = by_backend.get("c"), by_backend.get("python")
        ratio = f"{py / c:6.1f}" if c and py else "     -"
        c_text = f"{c:9.2f}" if c else "        -"
        py_text = f"{py:9.2f}" if py else "        -"
        print(f"{effects:<36} {nq:>5} {'yes' if jac else 'no':>4} {c_text} {py_text} {ratio}")


def run_kernels(json_path: Path | None, with_codegen: bool = False,
                with_newton: bool = True) -> dict[str, Any]:
    records = kernel_records()
    print_table(records)
    result: dict[str, Any] = {"kernels": records, "generated_c_bytes": code_size(),
                              "machine": {"platform": platform.platform(),
                                          "processor": platform.processor(),
                                          "python": platform.python_version()}}
    try:
        result["build_flags"] = load_backend("c").build_flags
    except BackendError:
        result["build_flags"] = None
    if with_codegen:
        result["codegen_seconds"] = codegen_seconds()
        print(f"make codegen (full regeneration): {result['codegen_seconds']:.1f} s")
    if with_newton:
        result["newton"] = newton_records()
    print("generated C:", ", ".join(f"{k} {v / 1024:.0f} KiB" for k, v in code_size().items()))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {json_path}")
    return result


def newton_records(meshes: tuple[int, ...] = (6, 20, 40), scene_name: str = "paper-4.1",
                   backend: str | None = None) -> list[dict[str, Any]]:
    """Time per Newton iteration of a static scene, split into assembly and factorization."""
    from .problem import Problem
    from .scene import load_scene_file
    from .static import LinearSolver, solve_static

    records = []
    for n in meshes:
        scene = load_scene_file(scene_name, [f"plate.mesh=[{n},{n}]"])
        problem = Problem(scene, backend)
        result = solve_static(problem)
        x = result.steps[-1].x
        lam = result.steps[-1].lam
        scales = problem.load_scales(1.0)
        assembly = best_time(lambda p=problem, x=x, lam=lam, s=scales:
                             p.residual_and_jacobian(x, lam, s), 0.5, 3)
        r, jac = problem.residual_and_jacobian(x, lam, scales)
        linear = LinearSolver()
        solve = best_time(lambda j=jac, r=r, s=linear, o=problem.ordering: s.solve(j, -r, o), 0.5, 3)
        records.append({"scene": scene_name, "mesh": n, "unknowns": problem.n_unknowns,
                        "backend": problem.backend.name,
                        "newton_iterations": result.newton_iterations,
                        "assembly_ms": assembly * 1e3, "factorization_ms": solve * 1e3,
                        "iteration_ms": (assembly + solve) * 1e3})
    print(f"{'scene':<10} {'mesh':>6} {'unknowns':>9} {'its':>4} {'assembly ms':>12} "
          f"{'factor+solve ms':>16} {'iteration ms':>13}")
    for r in records:
        print(f"{r['scene']:<10} {r['mesh']:>3}×{r['mesh']:<2} {r['unknowns']:>9} "
              f"{r['newton_iterations']:>4} {r['assembly_ms']:>12.2f} {r['factorization_ms']:>16.2f} "
              f"{r['iteration_ms']:>13.2f}")
    return records
