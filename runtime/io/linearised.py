"""The modal and harmonic runs behind ``piezoancf run``: solve, then write the summary,
the mode shapes (ParaView, PNG), the frequency response (npz, Bode plot)."""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from ..fem.assembly import Problem
from .output import ResultWriter, atomic_write, os_error

log = logging.getLogger("piezoancf.run")

#: mode shapes are written scaled so that their largest nodal displacement is this fraction
#: of the plate's larger side: ParaView's "Warp By Vector" at factor 1 then shows them
MODE_DISPLAY_FRACTION = 0.1


def _kernel_time(problem: Problem) -> dict[str, float]:
    return {k: round(v, 6) for k, v in sorted(problem.kernel_seconds.items())}


def _static_solver(lin: Any) -> dict[str, Any]:
    """The static solve of ``about = "static"`` in the summary's solver entry."""
    if lin.static is None:
        return {}
    return {"static_newton_iterations": lin.static.newton_iterations,
            "static_load_steps": len(lin.static.steps)}


def display_shape(problem: Problem, shape: np.ndarray) -> np.ndarray:
    """A mode scaled for display (MODE_DISPLAY_FRACTION), its sign such that its largest
    displacement component is positive."""
    from ..fem.dofs import nodal_slots

    q, _ = problem.nodal(shape)
    disp = nodal_slots(q)[0]
    norms = np.linalg.norm(disp, axis=1)
    big = float(norms.max())
    if big == 0.0:
        return shape
    flat = disp.ravel()
    sign = 1.0 if flat[np.argmax(np.abs(flat))] >= 0 else -1.0
    return shape * (sign * MODE_DISPLAY_FRACTION * max(problem.mesh.length,
                                                        problem.mesh.width) / big)


def run_modal(problem: Problem, writer: ResultWriter, summary: dict[str, Any],
              start: float) -> None:
    from ..solvers.modal import solve_modal

    settings = problem.scene.modal
    assert settings is not None  # the scene loader fills [modal] for analysis = "modal"
    result = solve_modal(problem, settings)
    summary["modes"] = result.summary()
    summary["solver"] = {"about": result.about, "circuit": settings.circuit,
                         "shift_hz": settings.shift, "converged": True,
                         "linear_solver": dict(result.backends),
                         "seconds": {k: round(v, 6) for k, v in result.seconds.items()},
                         **_static_solver(result.linearisation)}
    summary["kernel_seconds"] = _kernel_time(problem)
    for circuit, freqs in result.frequencies.items():
        log.info("%s circuit: %s Hz", circuit, ", ".join(f"{f:.6g}" for f in freqs))
    write_modes(writer, result)


def write_modes(writer: ResultWriter, result: Any) -> None:
    """modes.npz (frequencies, mass-normalised shapes, k_eff, the state), and with
    output.fields modes/<circuit>_NN.vtu and modes_<circuit>.pvd; with output.plots a PNG
    per mode (modes/<circuit>_NN.png)."""
    problem: Problem = result.problem
    scene = problem.scene
    out = writer.out_dir
    arrays: dict[str, Any] = {"nodes": problem.mesh.nodes, "elements": problem.mesh.elements,
                              "state": result.linearisation.x}
    for circuit in result.frequencies:
        arrays[f"frequencies_{circuit}"] = result.frequencies[circuit]
        arrays[f"shapes_{circuit}"] = result.shapes[circuit]
    if result.k_eff is not None:
        arrays["k_eff"] = result.k_eff
    atomic_write(out / "modes.npz", lambda fh: np.savez(fh, **arrays))
    if result.about == "static":
        writer.write_fields(result.linearisation.x)  # the prestressed state itself
    if not (scene.output.fields or scene.output.plots):
        return
    folder = out / "modes"
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise os_error(folder, exc) from exc
    reference = problem.reference_state()
    for circuit, freqs in result.frequencies.items():
        entries = []
        for j, f in enumerate(freqs):
            shape = display_shape(problem, result.shapes[circuit][j])
            stem = f"{circuit}_{j + 1:02d}"
            if scene.output.fields:
                writer.write_vtu(reference + shape, folder / f"{stem}.vtu")
                entries.append((float(j + 1), f"modes/{stem}.vtu"))
            if scene.output.plots:
                from .plots import mode_plot

                try:
                    mode_plot(problem, shape, f"{scene.name}: {circuit} circuit, mode {j + 1}, "
                              f"{f:.6g} Hz", folder / f"{stem}.png")
                except OSError as exc:
                    raise os_error(folder / f"{stem}.png", exc) from exc
        if entries:
            writer.write_collection(f"modes_{circuit}.pvd", entries)


def run_harmonic(problem: Problem, writer: ResultWriter, summary: dict[str, Any],
                 start: float) -> None:
    from ..solvers.harmonic import solve_harmonic

    settings = problem.scene.harmonic
    assert settings is not None  # the scene loader requires [harmonic]
    result = solve_harmonic(problem, settings, problem.scene.damping)
    summary["frequency_response"] = result.summary()
    summary["solver"] = {"about": result.about, "excite": list(result.excite),
                         "frequencies": int(result.frequencies.size), "converged": True,
                         "linear_solver": result.backend, "method": result.method,
                         **result.counts,
                         "seconds": {k: round(v, 6) for k, v in result.seconds.items()},
                         **_static_solver(result.linearisation)}
    summary["kernel_seconds"] = _kernel_time(problem)
    arrays: dict[str, Any] = {"f": result.frequencies, "response": result.response,
                              "nodes": problem.mesh.nodes, "elements": problem.mesh.elements,
                              "state": result.linearisation.x}
    for name, values in result.probes.items():
        for q, v in values.items():
            arrays[f"probe_{name}_{q}"] = v
    if problem.scene.output.fields:
        atomic_write(writer.out_dir / "frequency_response.npz",
                     lambda fh: np.savez(fh, **arrays))
        if result.about == "static":
            writer.write_fields(result.linearisation.x)
    if problem.scene.output.plots:
        from .plots import bode_plot

        try:
            bode_plot(result.frequencies, result.probes, writer.out_dir, problem.scene.name,
                      result.terminals, result.power)
        except OSError as exc:
            raise os_error(writer.out_dir / "bode.png", exc) from exc
    log.info("harmonic: %d frequencies in %.2f s", result.frequencies.size,
             time.perf_counter() - start)


__all__ = ["run_harmonic", "run_modal", "write_modes"]
