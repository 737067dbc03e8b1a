"""Results on disk: summary.json, fields.npz, ParaView files, written as the run goes.

Every converged load step (statics) or output time (dynamics) is written and flushed at
once under ``steps/``, so a run that fails or is interrupted keeps what it finished; the
summary says where it stopped and why.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from .dofs import nodal_slots
from .problem import Problem

if TYPE_CHECKING:
    from .results import Result


def atomic_write(path: Path, write: Callable[[BinaryIO], None]) -> None:
    """``write(file)`` into ``path.tmp``, flushed, then renamed onto ``path`` (atomic: a
    reader or a kill mid-write never sees half a file). An exception on the way (also the
    KeyboardInterrupt of Ctrl-C or SIGTERM) removes the partial ``.tmp``."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()  # readable after a kill; no fsync (costly, only for power loss)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_json(path: Path, data: dict[str, Any]) -> None:
    text = (json.dumps(data, indent=2, default=json_default) + "\n").encode()
    atomic_write(path, lambda fh: fh.write(text))


def json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj)}")


def nodal_fields(problem: Problem, x: np.ndarray) -> dict[str, np.ndarray]:
    """Per-node arrays: reference coordinates, positions, displacements, slopes, potential."""
    q, e = problem.nodal(x)
    r, r_x, r_y = nodal_slots(q)
    r0 = nodal_slots(problem.mesh.reference_coordinates())[0]
    fields = {
        "reference": r0,
        "position": r,
        "displacement": r - r0,
        "slope_x": r_x,
        "slope_y": r_y,
        "potential": e[:, 0] if e is not None else np.zeros(problem.mesh.n_nodes),
    }
    if e is not None:
        fields["potential_gradient"] = np.hstack(nodal_slots(e)[1:])
    return fields


def _index(path: Path) -> int:
    try:
        return int(path.name.split(".")[0].split("_")[1])
    except (IndexError, ValueError):
        return -1


class ResultWriter:
    """Writes a run's results into ``out_dir`` step by step."""

    def __init__(self, out_dir: Path, problem: Problem, fields: bool = True,
                 keep_steps: int | None = None, step_times: list[float] | None = None) -> None:
        """``keep_steps``: resume after that many written steps (``step_times`` their labels):
        those files and series frames are kept, later ones removed; else a fresh start."""
        self.out_dir = Path(out_dir)
        self.problem = problem
        self.fields = fields
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.steps_dir = self.out_dir / "steps"
        self.steps_dir.mkdir(exist_ok=True)
        keep = keep_steps or 0
        for old in self.steps_dir.glob("step_*.npz*"):
            if keep_steps is None or _index(old) >= keep:
                old.unlink()  # a rerun into the same folder must not mix runs
        self.count = keep
        self.vtu_files: list[tuple[float, str]] = []
        if keep and self.fields and step_times is not None:
            for i, t in enumerate(step_times[:keep]):
                if (self.out_dir / "series" / f"frame_{i:05d}.vtu").exists():
                    self.vtu_files.append((t, f"series/frame_{i:05d}.vtu"))

    def write_step(self, label: float, x: np.ndarray, extra: dict[str, Any] | None = None) -> None:
        """One finished step: the full state (for restart and inspection), flushed."""
        path = self.steps_dir / f"step_{self.count:05d}.npz"
        arrays = {"x": x, "label": np.array(label)}
        for key, value in (extra or {}).items():
            arrays[key] = np.asarray(value)
        atomic_write(path, lambda fh: np.savez(fh, **arrays))
        self.count += 1

    def write_fields(self, x: np.ndarray, name: str = "fields",
                     result: Result | None = None) -> None:
        """``name``.npz (nodal arrays) and ``name``.vtu; with ``result`` (of the state x) the
        npz also holds what :meth:`Result.save` writes, so ``Result.load`` reads it."""
        if not self.fields:
            return
        mesh = self.problem.mesh
        data = nodal_fields(self.problem, x)
        arrays = result.to_arrays() if result is not None else {}  # state, reference: the same
        arrays.update(nodes=mesh.nodes, elements=mesh.elements, state=x, **data)
        np.savez(self.out_dir / f"{name}.npz", **arrays)
        self.write_vtu(x, self.out_dir / f"{name}.vtu")

    def write_vtu(self, x: np.ndarray, path: Path) -> None:
        """Quad mesh of the deformed plate with displacement and potential (meshio)."""
        import meshio

        data = nodal_fields(self.problem, x)
        mesh = meshio.Mesh(
            points=data["reference"],
            cells=[("quad", self.problem.mesh.elements)],
            point_data={"displacement": data["displacement"], "potential": data["potential"]},
        )
        mesh.write(str(path))

    def write_series_frame(self, t: float, x: np.ndarray) -> None:
        """One frame of a ParaView time series (series/frame_XXXXX.vtu + series.pvd)."""
        if not self.fields:
            return
        series = self.out_dir / "series"
        series.mkdir(exist_ok=True)
        name = f"frame_{len(self.vtu_files):05d}.vtu"
        self.write_vtu(x, series / name)
        self.vtu_files.append((t, f"series/{name}"))
        entries = "\n".join(f'    <DataSet timestep="{t:.9g}" file="{f}"/>' for t, f in self.vtu_files)
        (self.out_dir / "series.pvd").write_text(
            '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
            f"  <Collection>\n{entries}\n  </Collection>\n</VTKFile>\n")

    def write_summary(self, summary: dict[str, Any]) -> None:
        _write_json(self.out_dir / "summary.json", summary)
