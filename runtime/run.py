"""Run a scene end to end: build the problem, solve, write results and figures."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SolveError
from .output import ResultWriter
from .problem import Problem
from .results import Result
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


def run_scene(scene: Scene, out_dir: Path, backend: str | None = None,
              resume: bool = False) -> dict[str, Any]:
    """Solve ``scene``; write summary.json, fields, ParaView files and plots to ``out_dir``.

    On a failed solve, the summary (``converged: false``, where and why) and every finished
    step are written before the SolveError propagates; an interrupt (Ctrl-C, SIGTERM as
    KeyboardInterrupt) writes the summary with ``"message": "interrupted at ..."`` and
    re-raises. A dynamic run writes ``checkpoint.npz`` as it goes; ``resume`` continues
    from the one in ``out_dir`` (same scene and backend), bit for bit.
    """
    start = time.perf_counter()
    problem = Problem(scene, backend)
    ck = None
    if resume:
        from .checkpoint import CheckpointError, read_checkpoint

        if scene.analysis != "dynamic" or scene.dynamic is None:
            raise CheckpointError("--resume: only a dynamic run can be resumed")
        ck = read_checkpoint(out_dir, scene, problem.backend.name)
        dt = scene.dynamic.dt
        writer = ResultWriter(Path(out_dir), problem, fields=scene.output.fields,
                              keep_steps=ck.step, step_times=[i * dt for i in
                                                              range(1, ck.step + 1)])
    else:
        writer = ResultWriter(Path(out_dir), problem, fields=scene.output.fields)
        (writer.out_dir / "checkpoint.npz").unlink(missing_ok=True)
    summary = base_summary(problem)
    if scene.analysis == "static":
        return _run_static(problem, writer, summary, start)
    return _run_dynamic(problem, writer, summary, start, ck)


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
        try:
            result = solve_static(problem, on_step=on_step)
        except KeyboardInterrupt as exc:
            raise RunInterrupted(f"load step {len(finished) + 1}", "interrupted at load factor "
                             f"{finished[-1].factor if finished else 0.0:.6g} "
                             f"({_why(exc)})") from exc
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
                         "linear_solve_seconds": round(result.solve_seconds, 6),
                         "linear_solver": dict(result.linear_backends)}
    summary["energy"] = problem.energies(x)
    summary["kernel_seconds"] = _kernel_time(problem)
    writer.write_fields(x, result=Result.from_static(problem, result,
                                                     time.perf_counter() - start))
    if problem.scene.output.plots:
        from .plots import contour_plots

        contour_plots(problem, x, writer.out_dir, problem.scene.name)
    summary["wall_time_s"] = time.perf_counter() - start
    writer.write_summary(summary)
    return summary


class RunInterrupted(SolveError):
    """Ctrl-C or SIGTERM during a run: the summary says where it stopped (exit 130)."""


def _why(exc: BaseException) -> str:
    return str(exc) or "Ctrl-C"


def _run_dynamic(problem: Problem, writer: ResultWriter, summary: dict[str, Any],
                 start: float, resume: Any = None) -> dict[str, Any]:
    from .checkpoint import checkpoint_interval, scene_fingerprint, write_checkpoint
    from .dynamic import solve_dynamic

    last = {"t": resume.t if resume is not None else 0.0,
            "step": resume.step if resume is not None else 0}

    def on_step(record: Any) -> None:
        t, x = float(record.t), np.asarray(record.x)
        writer.write_step(t, x, {"v": record.v, "lam": record.lam})
        writer.write_series_frame(t, x)
        last["t"], last["step"] = t, record.index

    fingerprint = scene_fingerprint(problem.scene)

    def on_checkpoint(ck: Any) -> None:
        ck.scene, ck.backend = fingerprint, problem.backend.name
        write_checkpoint(writer.out_dir, ck)

    settings = problem.scene.dynamic
    n_steps = max(1, int(round(settings.t_end / settings.dt))) if settings else 1
    every = checkpoint_interval(n_steps, settings.output_every if settings else 1)
    if resume is not None:
        summary["resumed_from"] = {"step": resume.step, "t": resume.t}
    try:
        try:
            result = solve_dynamic(problem, on_step=on_step, progress=True, resume=resume,
                                   on_checkpoint=on_checkpoint, checkpoint_every=every)
        except KeyboardInterrupt as exc:
            raise RunInterrupted(f"dynamic step {last['step'] + 1}/{n_steps}",
                             f"interrupted at t = {last['t']:.6g} s after step {last['step']} "
                             f"({_why(exc)}); resume with --resume {writer.out_dir}") from exc
    except SolveError as exc:
        summary["solver"] = {"converged": False, "message": str(exc),
                             "output_steps": writer.count, "steps": last["step"],
                             "t": last["t"]}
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
        "linear_solve_seconds": round(result.solve_seconds, 6),
        "linear_solver": dict(result.linear_backends)}
    summary["kernel_seconds"] = _kernel_time(problem)
    if result.x or resume is not None:
        writer.write_fields(result.x[-1] if result.x else resume.x,
                            result=Result.from_dynamic(problem, result) if result.x else None)
    if problem.scene.output.plots:
        from .plots import history_plots

        history_plots(result.t, result.probes,
                      result.energy if problem.scene.output.energy else None,
                      writer.out_dir, problem.scene.name)
    summary["wall_time_s"] = time.perf_counter() - start
    writer.write_summary(summary)
    return summary
