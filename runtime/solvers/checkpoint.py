"""Checkpoints of a dynamic run, for ``piezoancf run SCENE --resume DIR`` (issue 6, item 10).

A checkpoint holds everything the generalized-α integrator needs to continue exactly where
it stopped: the nominal step index ``k`` (``t = k dt``), the state ``x``, ``v``, ``v̇``
(``vdot``), the acceleration-like variable ``a``, the multipliers ``λ`` (and, inside ``x``,
the potentials φ), the circuit's state (resistor charges, initial conductor charges), the
initial state the gravity energy is measured from, and the history
the summary reports (probe values, energies, Newton counts). Each nominal step starts with
the nominal ``dt`` (step cuts recover within one step), so the continuation from a
checkpoint is the same arithmetic as the uninterrupted run: the final state agrees bit
for bit on the same backend.

The file is ``DIR/checkpoint.npz``, written atomically (a temporary file and ``os.replace``)
so a kill never leaves half a checkpoint; it records the scene (as its canonical dict) and
the backend, and resuming with a different scene or backend is refused.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PiezoError
from ..io.output import atomic_write, json_default

__all__ = ["CHECKPOINT_NAME", "Checkpoint", "CheckpointError", "checkpoint_interval",
           "read_checkpoint", "scene_fingerprint", "verify_steps", "write_checkpoint"]

CHECKPOINT_NAME = "checkpoint.npz"
FORMAT = 4  # 3: the circuit state; 4: the step files are the output steps (from t = 0)
#: at most about this many checkpoints per run: each writes the history so far (it grows
#: with the run) and drops modified Newton's factorization (a resumed run starts without
#: one); an interruption loses at most ~1/50 of the run. At 200, on paper-4.4 (1000 steps),
#: the checkpoints' JSON alone took 3 s of the run
MAX_CHECKPOINTS = 50

_ARRAYS = ("x", "v", "vdot", "a", "lam", "x_init", "circuit")


class CheckpointError(PiezoError):
    """A checkpoint that is missing, unreadable or written for another scene or backend."""


@dataclass
class Checkpoint:
    """The integrator's state after nominal step ``step`` (``t = step · dt``)."""

    step: int
    t: float
    x: np.ndarray
    v: np.ndarray
    vdot: np.ndarray
    a: np.ndarray
    lam: np.ndarray
    x_init: np.ndarray
    #: the circuit's own state (genalpha's resistor charges and the conductors' initial
    #: charges; empty without resistors or capacitors)
    circuit: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: result history so far: t, probes, energy, steps, newton_iterations, max_iterations,
    #: step_iterations, cuts (plain JSON types)
    history: dict[str, Any] = field(default_factory=dict)
    scene: str = ""  # the scene fingerprint (canonical JSON)
    backend: str = ""
    #: sha256 of each output step's file written before this checkpoint (from t = 0,
    #: steps/step_XXXXX.npz): one per recorded output time, history["t"]
    step_sha256: list[str] = field(default_factory=list)

    @property
    def state(self) -> tuple[np.ndarray, ...]:
        """The integrator's state tuple ``(x, v, v̇, a, λ, circuit)`` (copies)."""
        return (self.x.copy(), self.v.copy(), self.vdot.copy(), self.a.copy(), self.lam.copy(),
                self.circuit.copy())


def scene_fingerprint(scene: Any) -> str:
    """Canonical JSON of the scene (every key explicit), to match a checkpoint to a scene."""
    from ..scene.schema import scene_to_dict

    return json.dumps(scene_to_dict(scene), sort_keys=True, default=str)


def checkpoint_interval(n_steps: int, output_every: int) -> int:
    """Nominal steps between checkpoints: every output step, at most ~MAX_CHECKPOINTS."""
    n_out = max(1, n_steps // max(1, output_every))
    return max(1, output_every) * max(1, -(-n_out // MAX_CHECKPOINTS))


def _digest(meta_text: str, arrays: dict[str, np.ndarray]) -> str:
    """sha256 over the metadata and the arrays' bytes (the checkpoint's own checksum)."""
    digest = hashlib.sha256(meta_text.encode())
    for name in _ARRAYS:
        a = np.ascontiguousarray(arrays[name], dtype=float)
        digest.update(name.encode() + str(a.shape).encode() + a.tobytes())
    return digest.hexdigest()


def write_checkpoint(out_dir: Path | str, ck: Checkpoint) -> Path:
    """Write ``out_dir/checkpoint.npz`` atomically, with its checksum, and return its path."""
    path = Path(out_dir) / CHECKPOINT_NAME
    arrays = {name: np.asarray(getattr(ck, name), dtype=float) for name in _ARRAYS}
    meta = {"format": FORMAT, "step": int(ck.step), "t": float(ck.t), "scene": ck.scene,
            "backend": ck.backend, "history": ck.history,
            "step_sha256": list(ck.step_sha256)}
    meta_text = json.dumps(meta, default=json_default)
    atomic_write(path, lambda fh: np.savez(
        fh, meta=np.array(meta_text), sha256=np.array(_digest(meta_text, arrays)), **arrays))
    return path


def read_checkpoint(out_dir: Path | str, scene: Any | None = None,
                    backend: str | None = None) -> Checkpoint:
    """Read ``out_dir/checkpoint.npz`` and check its checksum; with ``scene``/``backend``
    check that they match. Any damage (truncated, empty, foreign or altered file) is one
    CheckpointError naming the file."""
    path = Path(out_dir) / CHECKPOINT_NAME
    if not path.exists():
        raise CheckpointError(f"--resume {out_dir}: no {CHECKPOINT_NAME} there (only dynamic "
                              "runs write checkpoints)")
    damaged = (f"--resume {out_dir}: {path} is damaged or not a piezoancf checkpoint; "
               "start again with --overwrite")
    try:
        with np.load(path, allow_pickle=False) as data:
            meta_text = str(data["meta"])
            stored = str(data["sha256"])
            arrays = {name: np.array(data[name], dtype=float) for name in _ARRAYS}
        meta = json.loads(meta_text)
        ok = stored == _digest(meta_text, arrays)
    except Exception as exc:  # noqa: BLE001 - whatever a damaged file raises (zip, EOF, pickle)
        raise CheckpointError(f"{damaged} ({type(exc).__name__})") from exc
    if not ok:
        raise CheckpointError(f"{damaged} (its checksum does not match its contents)")
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(f"--resume {out_dir}: checkpoint format "
                              f"{meta.get('format') if isinstance(meta, dict) else '?'} "
                              f"is not {FORMAT}")
    ck = Checkpoint(step=int(meta["step"]), t=float(meta["t"]), history=meta["history"],
                    scene=meta["scene"], backend=meta["backend"],
                    step_sha256=list(meta.get("step_sha256", [])), **arrays)
    if scene is not None and scene_fingerprint(scene) != ck.scene:
        raise CheckpointError(f"--resume {out_dir}: the checkpoint was written for a different "
                              "scene (same file and --set options needed)")
    if backend is not None and backend != ck.backend:
        raise CheckpointError(f"--resume {out_dir}: the checkpoint was written with the "
                              f"{ck.backend} backend, not {backend} (bit-for-bit continuation "
                              "needs the same one)")
    return ck


def verify_steps(out_dir: Path | str, ck: Checkpoint) -> None:
    """The step files a resumed run keeps must be the ones the checkpoint recorded."""
    from ..io.output import file_sha256

    steps = Path(out_dir) / "steps"
    outputs = len(ck.history.get("t", []))
    if len(ck.step_sha256) != outputs:
        raise CheckpointError(f"--resume {out_dir}: the checkpoint records "
                              f"{len(ck.step_sha256)} step files, not {outputs} (its output "
                              "steps)")
    for i, expected in enumerate(ck.step_sha256):
        path = steps / f"step_{i:05d}.npz"
        try:
            actual = file_sha256(path)
        except OSError as exc:
            raise CheckpointError(f"--resume {out_dir}: {path} is missing or unreadable "
                                  f"({exc.strerror}); start again with --overwrite") from exc
        if actual != expected:
            raise CheckpointError(f"--resume {out_dir}: {path} is damaged (its checksum "
                                  "differs from the checkpoint's record); start again with "
                                  "--overwrite")
