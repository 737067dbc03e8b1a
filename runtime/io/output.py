"""Results on disk: summary.json, fields.npz, ParaView files, written as the run goes.

Every converged load step (statics) or output time (dynamics) is written and flushed at
once under ``steps/``, so a run that fails or is interrupted keeps what it finished; the
summary says where it stopped and why.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from ..errors import OutputError
from ..fem.assembly import Problem
from ..fem.dofs import nodal_slots

if TYPE_CHECKING:
    from .results import Result

#: files and folders a run writes into its output folder (a new run moves them out first)
RUN_FILES = ("summary.json", "fields.npz", "fields.vtu", "fields_last_converged.npz",
             "fields_last_converged.vtu", "contours.png", "shapes.png", "probes.png", "energy.png",
             "series.pvd", "series", "steps", "checkpoint.npz",
             # modal and harmonic analyses
             "modes.npz", "modes", "modes_short.pvd", "modes_open.pvd",
             "frequency_response.npz", "bode.png")
LOCK_NAME = ".piezoancf.lock"


def os_error(path: Path, exc: OSError) -> OutputError:
    """One line for an OSError on ``path``: what and why (disk full, read-only, ...)."""
    why = {errno.ENOSPC: "the disk is full", errno.EROFS: "the file system is read-only",
           errno.EACCES: "permission denied", errno.EPERM: "permission denied",
           errno.EISDIR: "it is a directory", errno.ENOTDIR: "a part of the path is a file",
           errno.EEXIST: "a file of that name is in the way",
           errno.EDQUOT: "the disk quota is exceeded"}.get(exc.errno or 0,
                                                           exc.strerror or str(exc))
    return OutputError(f"cannot write {path}: {why}")


def atomic_write(path: Path, write: Callable[[BinaryIO], None]) -> None:
    """``write(file)`` into a temporary file next to ``path`` (its name carries the process
    id), flushed, then renamed onto ``path`` (atomic: a reader or a kill mid-write never
    sees half a file). An exception on the way (also the KeyboardInterrupt of Ctrl-C or
    SIGTERM) removes the partial file; an OSError (disk full, read-only, ``path`` a
    directory) becomes one OutputError naming the path."""
    with replaced_atomically(path, path.with_name(f"{path.name}.{os.getpid()}.tmp")) as tmp, \
            open(tmp, "wb") as fh:
        write(fh)
        fh.flush()  # readable after a kill; no fsync (costly, only for power loss)


@contextlib.contextmanager
def replaced_atomically(path: Path, tmp: Path) -> Iterator[Path]:
    """Write to ``tmp`` (yielded), then rename it onto ``path``; on any exception the
    partial ``tmp`` is removed, and an OSError becomes one OutputError naming ``path``."""
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise os_error(path, exc) from exc
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class RunFolder:
    """The output folder of one run, held with an exclusive lock while the run writes.

    ``open()`` resolves the path (``x/../x`` is ``x``), creates it, takes the lock (a
    second writer is refused, naming the first one's process) and looks at what is there:
    an interrupted run (its summary "interrupted", or still "running" with no process
    holding the lock: killed) is refused unless ``resume`` (continue it) or ``overwrite``;
    otherwise the previous run's files (RUN_FILES) are moved out of the folder and deleted
    before anything is written.
    """

    def __init__(self, path: Path | str, resume: bool = False, overwrite: bool = False) -> None:
        self.given = Path(path)
        self.path = Path(os.path.abspath(self.given))  # x/../x is x; symlinks kept
        self.resume, self.overwrite = resume, overwrite
        self._lock: Any = None

    def open(self) -> RunFolder:
        path = self.path
        if path.exists() and not path.is_dir():
            raise OutputError(f"--out {self.given}: it is a file, not a folder")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise os_error(path, exc) from exc
        self._take_lock()
        try:
            if not self.resume:
                self._clear_previous()
        except BaseException:
            self.close()
            raise
        return self

    def _take_lock(self) -> None:
        import fcntl

        lock_path = self.path / LOCK_NAME
        try:
            fh = open(lock_path, "a+")  # noqa: SIM115 (held open: the lock lives with it)
        except OSError as exc:
            raise os_error(lock_path, exc) from exc
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            owner = fh.read().strip() or "?"
            fh.close()
            raise OutputError(f"--out {self.given}: another piezoancf run (process {owner}) "
                              "is writing there; wait for it or choose another folder") from None
        try:
            fh.seek(0)
            fh.truncate()
            fh.write(f"{os.getpid()}\n")
            fh.flush()
        except OSError as exc:
            fh.close()
            raise os_error(lock_path, exc) from exc
        self._lock = fh

    def previous_status(self) -> str | None:
        """The status of the run the folder holds (None: no run there)."""
        summary = self.path / "summary.json"
        if not summary.exists() and not (self.path / "checkpoint.npz").exists() \
                and not (self.path / "steps").exists():
            return None
        try:
            status = json.loads(summary.read_text()).get("status")
        except (OSError, ValueError, AttributeError):
            status = None
        return status if status in ("finished", "failed", "interrupted") else "interrupted"

    def _clear_previous(self) -> None:
        status = self.previous_status()
        if status is None:
            return
        if status == "interrupted" and not self.overwrite:
            # interrupted, or killed while running (its summary still says "running")
            resume = (f"continue it with --resume {self.given}, or "
                      if (self.path / "checkpoint.npz").exists() else "")
            raise OutputError(f"--out {self.given} holds an interrupted run (its finished "
                              f"steps are there): {resume}replace it with --overwrite")
        old = self.path / f".previous-run.{os.getpid()}"
        try:
            old.mkdir(exist_ok=True)
            for name in RUN_FILES:
                if os.path.lexists(self.path / name):
                    os.replace(self.path / name, old / name)
            for stray in self.path.glob("*.tmp"):  # partial files of a killed run
                os.replace(stray, old / stray.name)
            shutil.rmtree(old)
        except OSError as exc:
            raise os_error(self.path, exc) from exc

    def close(self) -> None:
        if self._lock is not None:
            with contextlib.suppress(OSError):
                self._lock.close()  # releases the lock
            self._lock = None

    def __enter__(self) -> RunFolder:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Ctrl-C and SIGTERM are held back while the body runs (the final summary is written
    whole); a held interrupt is raised as KeyboardInterrupt afterwards. Outside the main
    thread, where handlers cannot be set, the body just runs."""
    import signal

    held: list[int] = []

    def hold(signum: int, frame: object) -> None:
        held.append(signum)

    try:
        previous = {sig: signal.signal(sig, hold) for sig in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:
        yield
        return
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if held:
        raise KeyboardInterrupt("SIGTERM" if held[0] == signal.SIGTERM else "")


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
    """Per-node arrays: reference coordinates, positions, displacements, slopes, potential
    (each layer's), and derived: membrane strain [ε_xx, ε_yy, γ_xy] and the electric
    field along the poling (each layer's)."""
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
    layers = problem.layer_potentials(x)
    if len(layers) > 1:  # a stack's layers: "potential" is the bottom one's
        for name, phi in layers.items():
            fields[f"potential_{name}"] = phi[:, 0]
    # derived: the reference surface's membrane strain, each layer's field along its poling
    from ..physics.validity import layer_fields, membrane_strains

    fields["membrane_strain"] = membrane_strains(problem, x)
    for name, field in layer_fields(problem, x).items():
        fields["electric_field" + (f"_{name}" if len(layers) > 1 else "")] = field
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
        self.steps_dir = self.out_dir / "steps"
        keep = keep_steps or 0
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self.steps_dir.mkdir(exist_ok=True)
            for old in self.steps_dir.glob("step_*.npz*"):
                if keep_steps is None or _index(old) >= keep:
                    old.unlink()  # a rerun into the same folder must not mix runs
        except OSError as exc:
            raise os_error(self.steps_dir, exc) from exc
        #: sha256 of every step file written (the checkpoint records them)
        self.step_sha256: list[str] = []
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
        self.step_sha256.append(file_sha256(path))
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
        atomic_write(self.out_dir / f"{name}.npz", lambda fh: np.savez(fh, **arrays))
        self.write_vtu(x, self.out_dir / f"{name}.vtu")

    def write_vtu(self, x: np.ndarray, path: Path) -> None:
        """Quad mesh of the deformed plate with displacement and potential (meshio)."""
        import meshio

        data = nodal_fields(self.problem, x)
        mesh = meshio.Mesh(
            points=data["reference"],
            cells=[("quad", self.problem.mesh.elements)],
            point_data={"displacement": data["displacement"], "potential": data["potential"],
                        **{k: v for k, v in data.items()
                           if (k.startswith(("potential_", "electric_field"))
                               and k != "potential_gradient") or k == "membrane_strain"}},
        )
        # meshio picks the format by the suffix: the temporary name keeps .vtu
        with replaced_atomically(path, path.with_name(f"{path.stem}.{os.getpid()}.tmp.vtu")) as tmp:
            mesh.write(str(tmp))

    def write_series_frame(self, t: float, x: np.ndarray) -> None:
        """One frame of a ParaView time series (series/frame_XXXXX.vtu + series.pvd)."""
        if not self.fields:
            return
        series = self.out_dir / "series"
        try:
            series.mkdir(exist_ok=True)
        except OSError as exc:
            raise os_error(series, exc) from exc
        name = f"frame_{len(self.vtu_files):05d}.vtu"
        self.write_vtu(x, series / name)
        self.vtu_files.append((t, f"series/{name}"))
        entries = "\n".join(f'    <DataSet timestep="{t:.9g}" file="{f}"/>' for t, f in self.vtu_files)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                f"  <Collection>\n{entries}\n  </Collection>\n</VTKFile>\n").encode()
        atomic_write(self.out_dir / "series.pvd", lambda fh: fh.write(text))

    def write_collection(self, name: str, entries: list[tuple[float, str]]) -> None:
        """A ParaView collection ``name`` (.pvd) of (label, file) pairs, e.g. mode shapes
        labelled by their frequency."""
        items = "\n".join(f'    <DataSet timestep="{t:.9g}" file="{f}"/>' for t, f in entries)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                f"  <Collection>\n{items}\n  </Collection>\n</VTKFile>\n").encode()
        atomic_write(self.out_dir / name, lambda fh: fh.write(text))

    def write_summary(self, summary: dict[str, Any]) -> None:
        _write_json(self.out_dir / "summary.json", summary)

