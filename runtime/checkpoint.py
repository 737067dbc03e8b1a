"""Checkpoints of a dynamic run, for ``piezoancf run SCENE --resume DIR`` (issue 6, item 10).

A checkpoint holds everything the generalized-α integrator needs to continue exactly where
it stopped: the nominal step index ``k`` (``t = k dt``), the state ``x``, ``v``, ``v̇``
(``vdot``), the acceleration-like variable ``a``, the multipliers ``λ`` (and, inside ``x``,
the potentials φ), the initial state the gravity energy is measured from, and the history
the summary reports (probe values, energies, Newton counts). Each nominal step starts with
the nominal ``dt`` (step cuts recover within one step), so the continuation from a
checkpoint is the same arithmetic as the uninterrupted run: the final state agrees bit
for bit on the same backend.

The file is ``DIR/checkpoint.npz``, written atomically (a temporary file and ``os.replace``)
so a kill never leaves half a checkpoint; it records the scene (as its canonical dict) and
the backend, and resuming with a different scene or backend is refused.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PiezoError
from .output import atomic_write, json_default

__all__ = ["CHECKPOINT_NAME", "Checkpoint", "CheckpointError", "checkpoint_interval",
           "read_checkpoint", "scene_fingerprint", "write_checkpoint"]

CHECKPOINT_NAME = "checkpoint.npz"
FORMAT = 1
#: at most about this many checkpoints per run (the history inside grows with the run)
MAX_CHECKPOINTS = 200

_ARRAYS = ("x", "v", "vdot", "a", "lam", "x_init")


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
    #: result history so far: t, probes, energy, steps, newton_iterations, max_iterations,
    #: step_iterations, cuts (plain JSON types)
    history: dict[str, Any] = field(default_factory=dict)
    scene: str = ""  # the scene fingerprint (canonical JSON)
    backend: str = ""

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The integrator's state tuple ``(x, v, v̇, a, λ)`` (copies)."""
        return (self.x.copy(), self.v.copy(), self.vdot.copy(), self.a.copy(), self.lam.copy())


def scene_fingerprint(scene: Any) -> str:
    """Canonical JSON of the scene (every key explicit), to match a checkpoint to a scene."""
    from .scene import scene_to_dict

    return json.dumps(scene_to_dict(scene), sort_keys=True, default=str)


def checkpoint_interval(n_steps: int, output_every: int) -> int:
    """Nominal steps between checkpoints: every output step, at most ~MAX_CHECKPOINTS."""
    n_out = max(1, n_steps // max(1, output_every))
    return max(1, output_every) * max(1, -(-n_out // MAX_CHECKPOINTS))


def write_checkpoint(out_dir: Path | str, ck: Checkpoint) -> Path:
    """Write ``out_dir/checkpoint.npz`` atomically and return its path."""
    path = Path(out_dir) / CHECKPOINT_NAME
    arrays = {name: np.asarray(getattr(ck, name), dtype=float) for name in _ARRAYS}
    meta = {"format": FORMAT, "step": int(ck.step), "t": float(ck.t), "scene": ck.scene,
            "backend": ck.backend, "history": ck.history}
    atomic_write(path, lambda fh: np.savez(
        fh, meta=np.array(json.dumps(meta, default=json_default)), **arrays))
    return path


def read_checkpoint(out_dir: Path | str, scene: Any | None = None,
                    backend: str | None = None) -> Checkpoint:
    """Read ``out_dir/checkpoint.npz``; with ``scene``/``backend`` check that they match."""
    path = Path(out_dir) / CHECKPOINT_NAME
    if not path.is_file():
        raise CheckpointError(f"--resume {out_dir}: no {CHECKPOINT_NAME} there (only dynamic "
                              "runs write checkpoints)")
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: np.array(data[name]) for name in _ARRAYS}
    except (OSError, ValueError, KeyError) as exc:
        raise CheckpointError(f"--resume {out_dir}: {CHECKPOINT_NAME} is unreadable "
                              f"({exc})") from exc
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"--resume {out_dir}: checkpoint format {meta.get('format')} "
                              f"is not {FORMAT}")
    ck = Checkpoint(step=int(meta["step"]), t=float(meta["t"]), history=meta["history"],
                    scene=meta["scene"], backend=meta["backend"], **arrays)
    if scene is not None and scene_fingerprint(scene) != ck.scene:
        raise CheckpointError(f"--resume {out_dir}: the checkpoint was written for a different "
                              "scene (same file and --set options needed)")
    if backend is not None and backend != ck.backend:
        raise CheckpointError(f"--resume {out_dir}: the checkpoint was written with the "
                              f"{ck.backend} backend, not {backend} (bit-for-bit continuation "
                              "needs the same one)")
    return ck
