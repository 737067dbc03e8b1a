"""Run a scene end to end: build the problem, solve, write results and figures."""

from __future__ import annotations

import contextlib
import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OutputError, PiezoError, SolveError
from ..fem.assembly import Problem
from ..scene.schema import Scene
from ..solvers.static import StaticStep, solve_static
from .output import ResultWriter, RunFolder, deferred_interrupts
from .results import Result, dynamic_stats, histories, probe_history, problem_meta

log = logging.getLogger("piezoancf.run")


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
              resume: bool = False, overwrite: bool = False) -> dict[str, Any]:
    """Solve ``scene``; write summary.json, the result files and plots to ``out_dir``.

    The folder is held with a lock while the run writes (a second writer is refused). A
    folder that holds a run that did not finish is refused unless ``resume`` (continue its
    checkpoint) or ``overwrite``; a finished run's files are moved out first, so results
    never mix (output.RunFolder).

    The summary's ``status`` is "running" while the run goes and always ends "finished",
    "failed" or "interrupted". On a failed solve or a failed check, the summary (where and
    why) and every finished step are written before the SolveError propagates; an interrupt
    (Ctrl-C, SIGTERM as KeyboardInterrupt) raises RunInterrupted. A dynamic run writes
    ``checkpoint.npz`` as it goes; ``resume`` continues from it (same scene and backend),
    bit for bit, after checking it and the kept step files against their checksums (a
    finished run has nothing to resume: its summary is returned). The journal of steps and
    the checkpoint are removed once a run has finished.
    """
    start = time.perf_counter()
    problem = Problem(scene, backend)
    summary = base_summary(problem)
    log.info("%s: %s, %s model, effects %s; unknowns %s; %s", scene.name, scene.analysis,
             summary["model"], ", ".join(summary["effects"]),
             ", ".join(f"{k} {v}" for k, v in summary["unknowns"].items()),
             problem.backend.reason)
    with RunFolder(out_dir, resume=resume, overwrite=overwrite) as folder:
        out = folder.path
        ck = None
        if resume and folder.previous_status() == "finished" \
                and not (out / "checkpoint.npz").exists():
            _same_scene(out, scene)
            log.info("%s: the run in %s/ is finished; nothing to resume", scene.name, out_dir)
            return dict(json.loads((out / "summary.json").read_text()))
        if resume:
            from ..solvers.checkpoint import CheckpointError, read_checkpoint, verify_steps

            if scene.analysis != "dynamic" or scene.dynamic is None:
                raise CheckpointError("--resume: only a dynamic run can be resumed")
            ck = read_checkpoint(out, scene, problem.backend.name)
            verify_steps(out, ck)
            writer = ResultWriter(out, problem, fields=scene.output.fields,
                                  keep_steps=len(ck.step_sha256))
            writer.step_sha256 = list(ck.step_sha256)
        else:
            writer = ResultWriter(out, problem, fields=scene.output.fields)
        summary["status"] = "running"
        try:
            if scene.analysis == "static":
                _run_static(problem, writer, summary, start)
            elif scene.analysis in ("modal", "harmonic"):
                from . import linearised

                run = linearised.run_modal if scene.analysis == "modal" else \
                    linearised.run_harmonic
                run(problem, writer, summary, start)
            else:
                _run_dynamic(problem, writer, summary, start, ck)
        except BaseException as exc:
            _final_summary(writer, summary, start, exc)
            raise
        _final_summary(writer, summary, start, None)
        writer.remove_journal()  # the results are on disk; nothing is left to resume
    log.info("%s: finished in %.2f s; results in %s/", scene.name, summary["wall_time_s"],
             out_dir)
    return summary


def _same_scene(out: Path, scene: Scene) -> None:
    """--resume on a finished run: its result files must be for the same scene."""
    from ..solvers.checkpoint import CheckpointError, scene_fingerprint
    from .resultfile import read

    path = out / "results.h5"
    if path.exists():
        stored = json.dumps(read(path)[0]["scene"], sort_keys=True, default=str)
        if stored != scene_fingerprint(scene):
            raise CheckpointError(f"--resume {out}: the finished run there was for a "
                                  "different scene (same file and --set options needed)")


def _final_summary(writer: ResultWriter, summary: dict[str, Any], start: float,
                   exc: BaseException | None) -> None:
    """Write the summary with its final status; interrupts wait until it is on disk. When
    the run already failed, a summary that cannot be written does not hide why it failed."""
    if exc is None:
        status = "finished"
    elif isinstance(exc, (RunInterrupted, KeyboardInterrupt)):
        status = "interrupted"
    else:
        status = "failed"
    summary["status"] = status
    solver = summary.setdefault("solver", {})
    if exc is not None:
        solver["converged"] = False
        if isinstance(exc, KeyboardInterrupt) and not isinstance(exc, RunInterrupted):
            solver["message"] = f"interrupted while writing the results ({_why(exc)})"
        elif "message" not in solver or not isinstance(exc, SolveError):
            solver["message"] = str(exc) if isinstance(exc, PiezoError) else \
                f"{type(exc).__name__}: {exc}"
    summary["wall_time_s"] = time.perf_counter() - start
    try:
        with deferred_interrupts():
            writer.write_summary(summary)
    except OutputError:
        if exc is None:
            raise
    except KeyboardInterrupt:
        if exc is None:
            raise


def _kernel_time(problem: Problem) -> dict[str, float]:
    return {k: round(v, 6) for k, v in sorted(problem.kernel_seconds.items())}


def plot_files(plot: Any, *args: Any) -> None:
    """Run a plotting function; an OSError (disk full, read-only) as one OutputError."""
    try:
        plot(*args)
    except OSError as exc:
        from .output import os_error

        raise os_error(Path(getattr(exc, "filename", None) or args[-2]), exc) from exc


def _run_static(problem: Problem, writer: ResultWriter, summary: dict[str, Any],
                start: float) -> None:
    finished: list[StaticStep] = []

    def on_step(step: StaticStep) -> None:
        finished.append(step)
        log.info("load step %d: load factor %.6g, %d Newton iterations", len(finished),
                 step.factor, step.iterations)
        writer.write_step(step.factor, step.x, {"lam": step.lam})
        summary["probes"] = problem.probe_values(step.x)
        summary["solver"] = {"load_factor": step.factor, "load_steps": len(finished),
                             "converged": False}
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
        summary["kernel_seconds"] = _kernel_time(problem)
        _keep_finished(writer, problem, exc)
        raise
    x = result.steps[-1].x
    summary["probes"] = problem.probe_values(x)
    _warn(problem, summary, [step.x for step in result.steps])
    if problem.wiring is not None:  # per conductor: V, Q (FORMULATION §14)
        summary["terminals"] = problem.terminals(x)
    summary["solver"] = {"newton_iterations": result.newton_iterations,
                         "load_steps": len(result.steps), "step_cuts": result.cuts,
                         "converged": True,
                         "assembly_seconds": round(result.assembly_seconds, 6),
                         "linear_solve_seconds": round(result.solve_seconds, 6),
                         "linear_solver": dict(result.linear_backends)}
    summary["energy"] = problem.energies(x)
    summary["kernel_seconds"] = _kernel_time(problem)
    done = Result.from_static(problem, result, time.perf_counter() - start)
    writer.write_results(done.meta(), done.histories())
    if problem.scene.output.plots:
        from .plots import contour_plots, shape_plot

        plot_files(contour_plots, problem, x, writer.out_dir, problem.scene.name)
        if len(result.steps) > 1 and not problem.plan.in_plane:
            plot_files(shape_plot, problem, [(s.factor, s.x) for s in result.steps],
                       writer.out_dir, problem.scene.name)
        if np.any(done.displacements[:, 2] != 0.0):  # out of its plane: u_z drawn in 3-D
            plot_files(lambda out, _: done.plot(out / "deformed.png", "displacement", 2),
                       writer.out_dir, problem.scene.name)


def _keep_finished(writer: ResultWriter, problem: Problem, exc: BaseException) -> None:
    """A failed run's finished steps as result files too (the journal stays); a failure to
    write them, or a Ctrl-C meanwhile, does not hide why the run stopped. An interrupted
    dynamic run keeps its journal only (it stops at once; --resume continues it)."""
    if isinstance(exc, RunInterrupted) and problem.scene.analysis == "dynamic":
        return
    meta = problem_meta(problem)
    meta["stats"] = {"converged": False, "message": str(exc)}
    with contextlib.suppress(OutputError, OSError, KeyboardInterrupt):
        writer.write_results(meta, {})


class RunInterrupted(SolveError):
    """Ctrl-C or SIGTERM during a run: the summary says where it stopped (exit 130)."""


def _warn(problem: Problem, summary: dict[str, Any], states: list[np.ndarray]) -> None:
    """Physical-validity warnings (physics/validity.py) into the summary and the log."""
    from ..physics.validity import input_warnings, state_warnings

    warnings = input_warnings(problem.scene) + state_warnings(problem, states)
    for warning in warnings:
        log.warning("%s", warning)
    if warnings:
        summary["warnings"] = warnings


def excitation_period(problem: Problem) -> float | None:
    """The longest period of the scene's sine loads and sources (s), or None."""
    freqs = [load.frequency for load in problem.scene.loads if load.frequency] + \
        [c.frequency for c in problem.scene.circuits if c.frequency]
    return 1.0 / min(freqs) if freqs else None


def mean_window(times: np.ndarray, period: float | None) -> np.ndarray:
    """The output steps the mean power is taken over: the last whole periods of the
    excitation within the second half of the run (at least one period when the run is that
    long), else the whole run."""
    if period is None or times[-1] - times[0] < period:
        return np.ones(times.size, dtype=bool)
    n = max(1, int(np.floor(0.5 * (times[-1] - times[0]) / period + 1e-9)))
    return times >= times[-1] - n * period - 1e-9 * period


def _terminal_histories(problem: Problem, times: list[float], states: list[np.ndarray]
                        ) -> dict[str, Any]:
    """Per conductor over the output steps: V, Q, the current I = −dQ/dt out of it into
    its circuit (second-order differences of the recorded Q), the power V·I it delivers
    (negative where a source drives it) and the mean power over the last whole periods
    (``mean_window``)."""
    values = [problem.terminals(x, problem.load_scales(1.0, t)) for t, x in
              zip(times, states, strict=True)]
    t = np.asarray(times, dtype=float)
    window = mean_window(t, excitation_period(problem))
    span = t[window][-1] - t[window][0]
    out: dict[str, Any] = {"t": list(times)}
    for name in values[0]:
        v = np.array([row[name]["V"] for row in values])
        q = np.array([row[name]["Q"] for row in values])
        current = -np.gradient(q, t) if t.size > 2 else np.zeros_like(q)
        power = v * current
        mean = float(np.trapezoid(power[window], t[window]) / span) if span > 0 else 0.0
        out[name] = {"V": v.tolist(), "Q": q.tolist(), "current": current.tolist(),
                     "power": power.tolist(), "mean_power": mean}
    return out


def _why(exc: BaseException) -> str:
    return str(exc) or "Ctrl-C"


def _run_dynamic(problem: Problem, writer: ResultWriter, summary: dict[str, Any],
                 start: float, resume: Any = None) -> None:
    from ..solvers.checkpoint import checkpoint_interval, scene_fingerprint, write_checkpoint
    from ..solvers.genalpha import solve_dynamic

    last = {"t": resume.t if resume is not None else 0.0,
            "step": resume.step if resume is not None else 0}

    settings = problem.scene.dynamic
    n_steps = settings.n_steps if settings else 1
    output_every = settings.output_every if settings else 1

    def on_step(record: Any) -> None:
        t, x = float(record.t), np.asarray(record.x)
        log.debug("time step %d: t = %.6g s, %d Newton iterations", record.index, t,
                  record.iterations)
        if record.index % output_every == 0 or record.index == n_steps:  # t = 0 included
            writer.write_step(t, x, {"v": record.v, "lam": record.lam})
        last["t"], last["step"] = t, record.index

    fingerprint = scene_fingerprint(problem.scene)

    def on_checkpoint(ck: Any) -> None:
        ck.scene, ck.backend = fingerprint, problem.backend.name
        ck.step_sha256 = list(writer.step_sha256)
        write_checkpoint(writer.out_dir, ck)

    every = checkpoint_interval(n_steps, output_every)
    if resume is not None:
        summary["resumed_from"] = {"step": resume.step, "t": resume.t}
    try:
        try:
            # the progress bar (a terminal only) is progress on stderr: hidden by -q
            progress = logging.getLogger("piezoancf").getEffectiveLevel() <= logging.WARNING
            result = solve_dynamic(problem, on_step=on_step, progress=progress, resume=resume,
                                   on_checkpoint=on_checkpoint, checkpoint_every=every)
        except KeyboardInterrupt as exc:
            raise RunInterrupted(f"dynamic step {last['step'] + 1}/{n_steps}",
                             f"interrupted at t = {last['t']:.6g} s after step {last['step']} "
                             f"({_why(exc)}); resume with --resume {writer.out_dir}") from exc
    except SolveError as exc:
        summary["solver"] = {"converged": False, "message": str(exc),
                             "output_steps": writer.count, "steps": last["step"],
                             "t": last["t"]}
        _keep_finished(writer, problem, exc)
        raise
    probes: dict[str, Any] = {"t": list(result.t)}
    for name in (result.probes[0] if result.probes else {}):
        probes[name] = {q: [p[name][q] for p in result.probes] for q in result.probes[0][name]}
    summary["probes"] = probes
    # a resumed solve holds only its own states; the journal holds every output step
    states = [frame.state for frame in writer.journal()] if resume is not None \
        else list(result.x)
    _warn(problem, summary, states)
    if problem.wiring is not None and states:
        summary["terminals"] = _terminal_histories(problem, result.t, states)
    if problem.scene.output.energy:
        summary["energy"] = {k: list(v) for k, v in result.energy.items()}
    summary["solver"] = {
        "steps": result.steps, "newton_iterations": result.newton_iterations,
        "max_iterations_per_step": result.max_iterations, "step_cuts": result.cuts,
        "converged": result.converged, "rho_inf": result.rho_inf, "dt": result.dt,
        "assembly_seconds": round(result.assembly_seconds, 6),
        "linear_solve_seconds": round(result.solve_seconds, 6),
        "linear_solver": dict(result.linear_backends),
        # what modified Newton's refresh rule weighed (s): an iteration, a refresh
        "newton_costs": None if result.newton_costs is None else result.newton_costs.to_dict()}
    summary["kernel_seconds"] = _kernel_time(problem)
    x_last = result.x[-1] if result.x else resume.x
    # every output step is in the journal (a resumed run's result holds only its own)
    meta = problem_meta(problem)
    meta.update(stats=dynamic_stats(result), probes=problem.probe_values(x_last),
                energies=problem.energies(x_last))
    writer.write_results(meta, histories(probe_history(result.probes), result.energy
                                         if problem.scene.output.energy else {}))
    if problem.scene.output.plots:
        from .plots import history_plots, terminal_plot

        plot_files(history_plots, result.t, result.probes,
                   result.energy if problem.scene.output.energy else None,
                   writer.out_dir, problem.scene.name)
        if "terminals" in summary:
            plot_files(terminal_plot, summary["terminals"], writer.out_dir, problem.scene.name)
