"""The result of a solve as numpy arrays, with point evaluation, plots, ParaView and files.

A :class:`Result` holds the final state of a static solve (or the last output step
of a dynamic one, plus the probe and energy histories) as plain arrays per node, and
the scene it came from, so it can be saved, loaded back and evaluated anywhere on
the plate without the solver::

    result = model.solve_static()
    result.displacement(0.1, 0.1)       # (ux, uy, uz) at a reference point
    result.save("patch.npz")
    again = Result.load("patch.npz")
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import SceneError
from ..fem.dofs import nodal_slots
from ..fem.mesh import PlateMesh
from ..scene.schema import Scene, load_scene_dict, scene_to_dict
from .output import json_default as _json_default

if TYPE_CHECKING:
    from ..fem.assembly import Problem
    from ..solvers.static import StaticResult

__all__ = ["Result"]

#: The array attributes saved by :meth:`Result.save` (None ones are skipped).
ARRAYS = ("state", "reference", "positions", "displacements", "slopes_x", "slopes_y",
          "potentials", "potential_gradients", "multipliers", "times")
_META_KEY = "__meta__"
_FORMAT = "piezoancf-result-1"


class Result:
    """Final state of a solve as per-node arrays (SI units, global coordinates).

    Attributes:
        scene: the :class:`Scene` solved.
        state: the full unknown vector (nodes interleaved, fixed ones included).
        reference: (n_nodes, 3) reference positions (origin included).
        positions: (n_nodes, 3) deformed positions r.
        displacements: (n_nodes, 3) r − reference.
        slopes_x, slopes_y: (n_nodes, 3) the slope vectors r_x, r_y.
        potentials: (n_nodes,) the potential difference φ (V), None without electric unknowns.
        potential_gradients: (n_nodes, 2) φ_x, φ_y, None without electric unknowns.
        multipliers: Lagrange multipliers of the joints (reaction forces, N).
        probes: ``{name: {quantity: value}}`` at the final state.
        energies: ``{"elastic": J, "electric": J}`` at the final state.
        stats: newton_iterations, load_steps, cuts, converged, wall_time_s (and more).
        effects: the effects simulated; unknowns: the unknown counts; backend: kernels used.
        times, history, energy_history: dynamic solves only (None / empty otherwise):
            output times, ``{name: {quantity: array}}`` and ``{kind: array}``.
    """

    def __init__(self, scene: Scene, state: np.ndarray, reference: np.ndarray,
                 positions: np.ndarray, slopes_x: np.ndarray, slopes_y: np.ndarray,
                 potentials: np.ndarray | None, potential_gradients: np.ndarray | None,
                 multipliers: np.ndarray, probes: dict[str, dict[str, float]],
                 energies: dict[str, float], stats: dict[str, Any], effects: list[str],
                 unknowns: dict[str, int], backend: str = "",
                 times: np.ndarray | None = None,
                 history: dict[str, dict[str, np.ndarray]] | None = None,
                 energy_history: dict[str, np.ndarray] | None = None) -> None:
        self.scene = scene
        self.state = state
        self.reference = reference
        self.positions = positions
        self.displacements = positions - reference
        self.slopes_x = slopes_x
        self.slopes_y = slopes_y
        self.potentials = potentials
        self.potential_gradients = potential_gradients
        self.multipliers = multipliers
        self.probes = probes
        self.energies = energies
        self.stats = stats
        self.effects = effects
        self.unknowns = unknowns
        self.backend = backend
        self.times = times
        self.history = history or {}
        self.energy_history = energy_history or {}
        self._mesh: PlateMesh | None = None
        self._problem: Problem | None = None

    # ------------------------------------------------------------------ building
    @staticmethod
    def _arrays(problem: Problem, x: np.ndarray) -> dict[str, Any]:
        q, e = problem.nodal(x)
        r, r_x, r_y = nodal_slots(q)
        return {
            "state": np.array(x, dtype=float),
            "reference": np.array(nodal_slots(problem.mesh.reference_coordinates())[0]),
            "positions": np.array(r),
            "slopes_x": np.array(r_x),
            "slopes_y": np.array(r_y),
            "potentials": None if e is None else np.array(e[:, 0]),
            "potential_gradients": None if e is None else np.hstack(nodal_slots(e)[1:]),
        }

    @classmethod
    def from_static(cls, problem: Problem, result: StaticResult,
                    wall_time: float | None = None) -> Result:
        """The result of :func:`piezoancf.solvers.static.solve_static` on ``problem``."""
        last = result.steps[-1]
        stats: dict[str, Any] = {
            "newton_iterations": int(result.newton_iterations),
            "load_steps": len(result.steps),
            "cuts": int(result.cuts),
            "converged": bool(result.converged),
            "wall_time_s": float(wall_time) if wall_time is not None else None,
            "assembly_seconds": float(result.assembly_seconds),
            "linear_solve_seconds": float(result.solve_seconds),
        }
        out = cls(scene=problem.scene, **cls._arrays(problem, last.x),
                  multipliers=np.array(last.lam, dtype=float),
                  probes=problem.probe_values(last.x), energies=problem.energies(last.x),
                  stats=stats, effects=list(problem.plan.effects),
                  unknowns=problem.unknown_counts(), backend=problem.backend.name)
        out._problem = problem
        out._mesh = problem.mesh
        return out

    @classmethod
    def from_dynamic(cls, problem: Problem, result: Any, wall_time: float | None = None) -> Result:
        """The last output step of :func:`piezoancf.solvers.genalpha.solve_dynamic`, with histories."""
        if not result.x:
            raise SceneError("dynamic", "the dynamic solve recorded no output step")
        x = result.x[-1]
        history: dict[str, dict[str, np.ndarray]] = {}
        for name in result.probes[0] if result.probes else {}:
            history[name] = {q: np.array([p[name][q] for p in result.probes])
                             for q in result.probes[0][name]}
        stats: dict[str, Any] = {
            "newton_iterations": int(result.newton_iterations),
            "steps": int(result.steps),
            "cuts": int(result.cuts),
            "converged": bool(result.converged),
            "rho_inf": float(result.rho_inf),
            "dt": float(result.dt),
            "wall_time_s": float(wall_time) if wall_time is not None else None,
        }
        if hasattr(result, "statistics"):
            with contextlib.suppress(Exception):  # statistics() is informational
                stats.update({k: v for k, v in result.statistics().items() if k not in stats})
        out = cls(scene=problem.scene, **cls._arrays(problem, x),
                  multipliers=np.array(result.lam[-1], dtype=float),
                  probes=problem.probe_values(x), energies=problem.energies(x), stats=stats,
                  effects=list(problem.plan.effects), unknowns=problem.unknown_counts(),
                  backend=problem.backend.name, times=np.array(result.t, dtype=float),
                  history=history,
                  energy_history={k: np.array(v, dtype=float) for k, v in result.energy.items()})
        out._problem = problem
        out._mesh = problem.mesh
        return out

    # ------------------------------------------------------------------ evaluation
    @property
    def mesh(self) -> PlateMesh:
        if self._mesh is None:
            self._mesh = PlateMesh.from_plate(self.scene.plate)
        return self._mesh

    @property
    def n_nodes(self) -> int:
        return int(self.positions.shape[0])

    def _nodal_q(self) -> np.ndarray:
        return np.concatenate([self.positions, self.slopes_x, self.slopes_y], axis=1)

    def _at_points(self, x: Any, y: Any, value: Callable[[float, float], np.ndarray],
                   width: int) -> np.ndarray:
        """``value(x, y)`` at one point, or at every point of arrays ``x``, ``y`` (broadcast
        together): shape ``x.shape + (width,)``."""
        xs, ys = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        out = np.array([value(float(a), float(b)) for a, b in zip(xs.ravel(), ys.ravel(),
                                                                  strict=True)])
        return out.reshape(xs.shape + ((width,) if width else ()))

    def _displacement(self, x: float, y: float) -> np.ndarray:
        mesh = self.mesh
        elem, xi, eta = mesh.locate(x, y, key="point")
        r = mesh.evaluate(self._nodal_q(), elem, xi, eta)
        r0 = mesh.evaluate(mesh.reference_coordinates(), elem, xi, eta)
        return np.asarray(r - r0)

    def _position(self, x: float, y: float) -> np.ndarray:
        mesh = self.mesh
        elem, xi, eta = mesh.locate(x, y, key="point")
        return np.asarray(mesh.evaluate(self._nodal_q(), elem, xi, eta))

    def _potential(self, x: float, y: float) -> float:
        if self.potentials is None or self.potential_gradients is None:
            return 0.0
        mesh = self.mesh
        elem, xi, eta = mesh.locate(x, y, key="point")
        phi = np.concatenate([self.potentials[:, None], self.potential_gradients], axis=1)
        return float(mesh.evaluate(phi, elem, xi, eta)[0])

    def displacement(self, x: Any, y: Any) -> np.ndarray:
        """(ux, uy, uz) at the reference point (x, y), through the element shape functions;
        with arrays ``x``, ``y``: an array of shape ``x.shape + (3,)``."""
        return self._at_points(x, y, self._displacement, 3)

    def position(self, x: Any, y: Any) -> np.ndarray:
        """The deformed position r of the reference point (x, y) (arrays as displacement)."""
        return self._at_points(x, y, self._position, 3)

    def potential(self, x: Any, y: Any) -> Any:
        """The potential difference φ (V) at the reference point (x, y); 0 without electrics.
        A float for one point, an array of ``x.shape`` for arrays."""
        values = self._at_points(x, y, lambda a, b: np.asarray(self._potential(a, b)), 0)
        return float(values) if values.ndim == 0 else values

    # ------------------------------------------------------------------ output
    def _problem_for_output(self) -> Problem:
        if self._problem is None:
            from ..fem.assembly import Problem

            self._problem = Problem(self.scene, self.backend or None)
        return self._problem

    def plot(self, path: str | Path) -> list[Path]:
        """Contour plots (PNG) into the folder ``path`` (created); returns the files."""
        from .plots import contour_plots

        out = Path(path)
        out.mkdir(parents=True, exist_ok=True)
        return contour_plots(self._problem_for_output(), self.state, out, self.scene.name)

    def to_paraview(self, path: str | Path) -> Path:
        """The plate (reference mesh) with displacement and potential as a VTU file."""
        import meshio

        text = str(path)
        path = Path(path)
        if text.endswith(("/", os.sep)) or path.is_dir():  # a folder: <folder>/<scene>.vtu
            path = path / f"{self.scene.name}.vtu"
        elif path.suffix == "":
            path = path.with_suffix(".vtu")
        path.parent.mkdir(parents=True, exist_ok=True)
        potential = self.potentials if self.potentials is not None else np.zeros(self.n_nodes)
        mesh = meshio.Mesh(points=self.reference, cells=[("quad", self.mesh.elements)],
                           point_data={"displacement": self.displacements,
                                       "potential": potential})
        mesh.write(str(path))
        return path

    def save(self, path: str | Path) -> Path:
        """Save to one ``.npz`` file (arrays + JSON metadata); :meth:`load` reads it back."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as fh:
            np.savez(fh, **self.to_arrays())  # type: ignore[arg-type]
        return path

    def to_arrays(self) -> dict[str, np.ndarray]:
        """What :meth:`save` writes (arrays + JSON metadata), also into a run's fields.npz."""
        arrays: dict[str, np.ndarray] = {}
        for name in ARRAYS:
            value = getattr(self, name)
            if value is not None:
                arrays[name] = np.asarray(value)
        for name, quantities in self.history.items():
            for q, values in quantities.items():
                arrays[f"history/{name}/{q}"] = np.asarray(values)
        for kind, values in self.energy_history.items():
            arrays[f"energy_history/{kind}"] = np.asarray(values)
        meta = {
            "format": _FORMAT,
            "scene": scene_to_dict(self.scene),
            "probes": self.probes,
            "energies": self.energies,
            "stats": self.stats,
            "effects": self.effects,
            "unknowns": self.unknowns,
            "backend": self.backend,
        }
        arrays[_META_KEY] = np.array(json.dumps(meta, default=_json_default))
        return arrays

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """A result written by :meth:`save`, or a ``piezoancf run`` folder (its fields.npz:
        the final state)."""
        path = Path(path)
        if path.is_dir():
            if not (path / "fields.npz").is_file():
                raise SceneError(str(path), "the folder has no fields.npz (the final state a "
                                 "finished piezoancf run writes, unless output.fields = false)",
                                 "a run's output folder or a file written by Result.save")
            path = path / "fields.npz"
        try:
            return cls._load(path)
        except SceneError as exc:
            if exc.key == str(path):
                raise
            raise SceneError(str(path), f"not a readable piezoancf result file (its scene: "
                             f"{exc})") from exc
        except OSError as exc:
            raise SceneError(str(path), f"cannot read the file: {exc.strerror or exc}") from exc
        except Exception as exc:  # noqa: BLE001 - truncated, foreign, altered: one clear error
            raise SceneError(str(path), f"not a readable piezoancf result file (damaged or "
                             f"written by something else: {type(exc).__name__})",
                             "a file written by Result.save") from exc

    @classmethod
    def _load(cls, path: Path) -> Result:
        with np.load(path, allow_pickle=False) as npz:
            if not hasattr(npz, "files") or _META_KEY not in npz.files:
                raise SceneError(str(path), "not a piezoancf result file (no metadata)",
                                 "a file written by Result.save")
            meta = json.loads(str(npz[_META_KEY]))
            data = {name: np.array(npz[name]) for name in npz.files if name != _META_KEY}
        if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
            raise SceneError(str(path), "not a piezoancf result file of this version "
                             f"(format {meta.get('format') if isinstance(meta, dict) else '?'})",
                             f"format {_FORMAT}, written by Result.save")
        scene = load_scene_dict(meta["scene"], source=str(path))
        history: dict[str, dict[str, np.ndarray]] = {}
        energy_history: dict[str, np.ndarray] = {}
        for key, value in data.items():
            parts = key.split("/")
            if parts[0] == "history" and len(parts) == 3:
                history.setdefault(parts[1], {})[parts[2]] = value
            elif parts[0] == "energy_history" and len(parts) == 2:
                energy_history[parts[1]] = value
        out = cls(scene=scene, state=data["state"], reference=data["reference"],
                  positions=data["positions"], slopes_x=data["slopes_x"],
                  slopes_y=data["slopes_y"], potentials=data.get("potentials"),
                  potential_gradients=data.get("potential_gradients"),
                  multipliers=data["multipliers"], probes=meta["probes"],
                  energies=meta["energies"], stats=meta["stats"], effects=meta["effects"],
                  unknowns=meta["unknowns"], backend=meta.get("backend", ""),
                  times=data.get("times"), history=history, energy_history=energy_history)
        if "displacements" in data:
            out.displacements = data["displacements"]
        return out

    # ------------------------------------------------------------------ display
    def __repr__(self) -> str:
        lines = [f"Result(scene {self.scene.name!r}, {self.scene.analysis}, "
                 f"{self.n_nodes} nodes, backend {self.backend or '?'})"]
        lines.append("  effects:  " + ", ".join(self.effects))
        lines.append("  unknowns: " + ", ".join(f"{k} {v}" for k, v in self.unknowns.items()))
        stats = self.stats
        if "load_steps" in stats:
            lines.append(f"  solver:   {stats.get('newton_iterations')} Newton iterations, "
                         f"{stats.get('load_steps')} load step(s), {stats.get('cuts')} cut(s), "
                         f"converged {stats.get('converged')}")
        elif "steps" in stats:
            lines.append(f"  solver:   {stats.get('steps')} time steps, "
                         f"{stats.get('newton_iterations')} Newton iterations, "
                         f"converged {stats.get('converged')}")
        for name, values in self.probes.items():
            text = ", ".join(f"{q} = {v:.6g}" for q, v in values.items())
            lines.append(f"  probe {name}: {text}")
        return "\n".join(lines)

