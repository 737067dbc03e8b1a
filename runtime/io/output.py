"""Results on disk: summary.json, the result file set, figures (docs/outputs.md).

While a run goes, every converged load step (statics) or output step (dynamics) is
written and flushed at once under ``steps/`` (the journal), so a run that fails or is
interrupted keeps what it finished, and ``--resume`` continues from it; the summary says
where it stopped and why. At the end the journal becomes ``results.xdmf`` + ``results.h5``
(every step, io/resultfile.py); a finished run then removes the journal and its
checkpoint, a failed or interrupted one keeps them.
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
from ..physics.derived import section_law

if TYPE_CHECKING:
    from .resultfile import Frame

#: the stem of a run's result file set: results.xdmf + results.h5
RESULT_STEM = "results"

#: files and folders a run writes into its output folder (a new run moves them out first;
#: fields.*, series* and fields_last_converged.* are what earlier versions wrote)
RUN_FILES = ("summary.json", "results.xdmf", "results.h5", "contours.png", "shapes.png",
             "deformed.png",
             "probes.png", "energy.png", "terminals.png", "steps", "checkpoint.npz",
             # modal and harmonic analyses
             "modes.npz", "modes", "modes_short.pvd", "modes_open.pvd",
             "frequency_response.npz", "bode.png",
             "fields.npz", "fields.vtu", "fields_last_converged.npz",
             "fields_last_converged.vtu", "series.pvd", "series")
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
    """Per-node arrays of the state ``x``: reference coordinates, positions, slopes and
    the result files' fields (displacement, potentials, the derived fields)."""
    from .resultfile import point_fields
    from .results import frame_of

    q, e = problem.nodal(x)
    r, r_x, r_y = nodal_slots(q)
    fields = {"reference": nodal_slots(problem.mesh.reference_coordinates())[0],
              "position": r, "slope_x": r_x, "slope_y": r_y}
    if e is not None:
        fields["potential_gradient"] = np.hstack(nodal_slots(e)[1:])
    fields.update(point_fields(problem.mesh, section_law(problem.scene),
                               frame_of(problem, 0.0, x, np.zeros(0))))
    return fields


def _index(path: Path) -> int:
    try:
        return int(path.name.split(".")[0].split("_")[1])
    except (IndexError, ValueError):
        return -1


class ResultWriter:
    """Writes a run's results into ``out_dir`` step by step (the journal), then the result
    file set."""

    def __init__(self, out_dir: Path, problem: Problem, fields: bool = True,
                 keep_steps: int | None = None) -> None:
        """``keep_steps``: resume after that many journal steps (those files are kept,
        later ones removed); else a fresh start."""
        self.out_dir = Path(out_dir)
        self.problem = problem
        self.fields = fields
        self.steps_dir = self.out_dir / "steps"
        keep = keep_steps or 0
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            for old in self.steps_dir.glob("step_*.npz*"):
                if keep_steps is None or _index(old) >= keep:
                    old.unlink()  # a rerun into the same folder must not mix runs
        except OSError as exc:
            raise os_error(self.steps_dir, exc) from exc
        #: sha256 of every step file written (the checkpoint records them)
        self.step_sha256: list[str] = []
        self.count = keep

    def write_step(self, label: float, x: np.ndarray, extra: dict[str, Any] | None = None) -> None:
        """One finished step into the journal: the full state (and ``extra``: lam, v),
        flushed."""
        try:
            self.steps_dir.mkdir(exist_ok=True)
        except OSError as exc:
            raise os_error(self.steps_dir, exc) from exc
        path = self.steps_dir / f"step_{self.count:05d}.npz"
        arrays = {"x": x, "label": np.array(label)}
        for key, value in (extra or {}).items():
            arrays[key] = np.asarray(value)
        atomic_write(path, lambda fh: np.savez(fh, **arrays))
        self.step_sha256.append(file_sha256(path))
        self.count += 1

    def journal(self) -> Iterator[Frame]:
        """The journal's steps as result-file frames, read one at a time."""
        from .results import frame_of

        for i in range(self.count):
            with np.load(self.steps_dir / f"step_{i:05d}.npz") as step:
                lam = step["lam"] if "lam" in step.files else np.zeros(self.problem.n_mult)
                yield frame_of(self.problem, float(step["label"]), step["x"], lam)

    def write_results(self, meta: dict[str, Any], histories: dict[str, np.ndarray]) -> None:
        """results.xdmf + results.h5 from every journal step (with output.fields)."""
        if not self.fields or self.count == 0:
            return
        from .resultfile import write
        from .results import index_maps

        write(self.out_dir / RESULT_STEM, self.problem.scene, self.journal(), meta, histories,
              index_maps(self.problem))

    def write_fields(self, x: np.ndarray) -> None:
        """The result file set of one state (a modal or harmonic analysis's static state)."""
        if not self.fields:
            return
        from .resultfile import write
        from .results import frame_of, index_maps, problem_meta

        write(self.out_dir / RESULT_STEM, self.problem.scene,
              [frame_of(self.problem, 1.0, x, np.zeros(self.problem.n_mult))],
              problem_meta(self.problem), {}, index_maps(self.problem))

    def remove_journal(self) -> None:
        """A finished run no longer needs its journal and checkpoint (for --resume)."""
        try:
            if self.steps_dir.exists():
                shutil.rmtree(self.steps_dir)
            (self.out_dir / "checkpoint.npz").unlink(missing_ok=True)
        except OSError as exc:
            raise os_error(self.steps_dir, exc) from exc

    def write_vtu(self, x: np.ndarray, path: Path) -> None:
        """The plate (reference mesh) with the nodal fields of the state x (meshio)."""
        import meshio

        from .resultfile import point_fields
        from .results import frame_of

        data = point_fields(self.problem.mesh, section_law(self.problem.scene),
                            frame_of(self.problem, 0.0, x, np.zeros(0)))
        mesh = meshio.Mesh(points=nodal_slots(self.problem.mesh.reference_coordinates())[0],
                           cells=[("quad", self.problem.mesh.elements)], point_data=data)
        # meshio picks the format by the suffix: the temporary name keeps .vtu
        with replaced_atomically(path, path.with_name(f"{path.stem}.{os.getpid()}.tmp.vtu")) as tmp:
            mesh.write(str(tmp))

    def write_collection(self, name: str, entries: list[tuple[float, str]]) -> None:
        """A ParaView collection ``name`` (.pvd) of (label, file) pairs, e.g. mode shapes
        labelled by their frequency."""
        items = "\n".join(f'    <DataSet timestep="{t:.9g}" file="{f}"/>' for t, f in entries)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                f"  <Collection>\n{items}\n  </Collection>\n</VTKFile>\n").encode()
        atomic_write(self.out_dir / name, lambda fh: fh.write(text))

    def write_summary(self, summary: dict[str, Any]) -> None:
        _write_json(self.out_dir / "summary.json", summary)

