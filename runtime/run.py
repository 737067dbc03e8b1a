"""Run a scene end to end: build the problem, solve, write results and figures."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SolveError
from .output import ResultWriter
from .problem import Problem
from .scene import Scene
from .static import StaticStep, solve_static


def base_summary(problem: Problem) -> dict[str, Any]:
    scene = problem.scene
    return {
        "scene": scene.name,
        "analysis": scene.analysis,
        "effects": list(problem.plan.effects),
        "model": "in-plane" if problem.plan.in_plane else "plate",
        "unknowns": problem.unknown_counts(),
        "backend": problem.backend.name,
        "backend_reason": problem.backend.reason,
        "build_flags": problem.backend.build_flags or None,
    }


def run_scene(scene: Scene, out_dir: Path, backend: str | None = None) -> dict[str, Any]:
    """Solve ``scene``; write summary.json, fields, ParaView files and plots to ``out_dir``.

    On a failed solve, the summary (``converged: false``, where and why) and every finished
    step are written before the SolveError propagates.
    """
    start = time.perf_counter()
    problem = Problem(scene, backend)
    writer = ResultWriter(Path(out_dir), problem, fields=scene.output.fields)
    summary = base_summary(problem)
    if scene.analysis == "static":
        return _run_static(problem, writer, summary, start)
    return _run_dynamic(problem, writer, summary, start)


def _kernel_time(problem: Problem) -> dict[str, float]:
    return {k: round(v, 6) for k, v in sorted(problem.kernel_seconds.items())}


def _run_static(problem: Problem, writer: ResultWriter, summary: dict[str, Any],
                start: float) -> dict[str, Any]:
    finished: list[StaticStep] = []

    def on_step(step: StaticStep) -> None:
        finished.append(step)
        writer.write_step(step.factor, step.x, {"lam": step.lam})
        summary["probes"] = problem.probe_values(step.x)
        summary["solver"] = {"load_factor": step.factor, "load_steps": len(finished),
                             "converged": False, "status": "running"}
        writer.write_summary(summary)

    try:
        result = solve_static(problem, on_step=on_step)
    except SolveError as exc:
        summary["solver"] = {"converged": False, "load_steps": len(finished),
                             "load_factor": finished[-1].factor if finished else 0.0,
                             "message": str(exc)}
        summary["wall_time_s"] = time.perf_counter() - start
        summary["kernel_seconds"] = _kernel_time(problem)
        writer.write_summary(summary)
        if finished:
            writer.write_fields(finished[-1].x, "fields_last_converged")
        raise
    x = result.steps[-1].x
    summary["probes"] = problem.probe_values(x)
    summary["solver"] = {"newton_iterations": result.newton_iterations,
                         "load_steps": len(result.steps), "step_cuts": result.cuts,
                         "converged": True,
                         "assembly_seconds": round(result.assembly_seconds, 6),
                         "linear_solve_seconds": round(result.solve_seconds, 6)}
    summary["energy"] = problem.energies(x)
    summary["kernel_seconds"] = _kernel_time(problem)
    writer.write_fields(x)
    if problem.scene.output.plots:
        from .plots import contour_plots

        contour_plots(problem, x, writer.out_dir, problem.scene.name)
    summary["wall_time_s"] = time.perf_counter() - start
    writer.write_summary(summary)
    return summary


def _run_dynamic(problem: Problem, writer: ResultWriter, summary: dict[str, Any],
                 start: float) -> dict[str, Any]:
    from .dynamic import solve_dynamic

    def on_step(record: Any) -> None:
        t, x = float(record.t), np.asarray(record.x)
        writer.write_step(t, x, {"v": record.v, "lam": record.lam})
        writer.write_series_frame(t, x)

    try:
        result = solve_dynamic(problem, on_step=on_step, progress=True)
    except SolveError as exc:
        summary["solver"] = {"converged": False, "message": str(exc),
                             "output_steps": writer.count}
        summary["wall_time_s"] = time.perf_counter() - start
        writer.write_summary(summary)
        raise
    probes: dict[str, Any] = {"t": list(result.t)}
    for name in (result.probes[0] if result.probes else {}):
        probes[name] = {q: [p[name][q] for p in result.probes] for q in result.probes[0][name]}
    summary["probes"] = probes
    if problem.scene.output.energy:
        summary["energy"] = {k: list(v) for k, v in result.energy.items()}
    summary["solver"] = {
        "steps": result.steps, "newton_iterations": result.newton_iterations,
        "max_iterations_per_step": result.max_iterations, "step_cuts": result.cuts,
        "converged": result.converged, "rho_inf": result.rho_inf, "dt": result.dt,
        "assembly_seconds": round(result.assembly_seconds, 6),
        "linear_solve_seconds": round(result.solve_seconds, 6)}
    summary["kernel_seconds"] = _kernel_time(problem)
    if result.x:
        writer.write_fields(result.x[-1])
    if problem.scene.output.plots:
        from .plots import history_plots

        history_plots(result.t, result.probes,
                      result.energy if problem.scene.output.energy else None,
                      writer.out_dir, problem.scene.name)
    summary["wall_time_s"] = time.perf_counter() - start
    writer.write_summary(summary)
    return summary
