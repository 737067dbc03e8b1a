"""The result of a solve: every step as numpy arrays, with point evaluation, plots, files.

A :class:`Result` holds every step of a solve (each load step of a static solve, each
output step of a dynamic one, with the probe and energy histories) and the scene it came
from, so it can be saved, loaded back and evaluated anywhere on the plate without the
solver::

    result = model.solve_static()
    result.displacement(0.1, 0.1)            # (ux, uy, uz) at a reference point
    result.curvature(xs, ys, step=0)         # arrays of points, any step
    result.plot("uz.png", "displacement", component=2)
    result.save("patch")                     # patch.xdmf + patch.h5 (ParaView opens it)
    again = Result.load("patch.h5")          # or a run's folder: Result.load("results/x")
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import SceneError
from ..fem.dofs import nodal_slots
from ..fem.mesh import PlateMesh
from ..physics import derived
from ..scene.schema import Scene, load_scene_dict, scene_to_dict
from . import resultfile
from .resultfile import Frame

if TYPE_CHECKING:
    from ..fem.assembly import Problem
    from ..solvers.static import StaticResult

__all__ = ["Result"]

#: the name of a run's result file set in its folder (results.xdmf + results.h5)
RUN_STEM = "results"
#: quantities :meth:`Result.evaluate` knows, and their widths (0: a scalar per layer)
QUANTITIES = {"displacement": 3, "position": 3, "potential": 0, "membrane_strain": 3,
              "curvature": 3, "membrane_force": 3, "bending_moment": 3, "electric_field": 0,
              "electric_displacement": 0, "charge_density": 0}


def problem_meta(problem: Problem) -> dict[str, Any]:
    """The metadata every result file carries (a failed run's has no more)."""
    return {"scene": scene_to_dict(problem.scene), "effects": list(problem.plan.effects),
            "unknowns": problem.unknown_counts(), "backend": problem.backend.name,
            "probes": {}, "energies": {}, "stats": {}, "label": _label_kind(problem.scene)}


def _label_kind(scene: Scene) -> str:
    return "t" if scene.analysis == "dynamic" else "load_factor" \
        if scene.analysis == "static" else "state"


def index_maps(problem: Problem) -> dict[str, np.ndarray]:
    """Where the nodal position coordinates ("q") and each layer's potential coordinates
    ("phi_<i>", bottom to top) sit in a state vector of ``problem``."""
    positions = np.arange(problem.dofs.size)
    out = {"q": problem.nodal(positions)[0]}
    for i, phi in enumerate(problem.layer_potentials(positions).values()):
        out[f"phi_{i}"] = phi
    return {k: np.asarray(v, dtype=np.int64) for k, v in out.items()}


def frame_of(problem: Problem, label: float, x: np.ndarray, lam: np.ndarray) -> Frame:
    """One step of ``problem`` as a result-file frame."""
    q, _ = problem.nodal(x)
    return Frame(float(label), np.array(x, dtype=float), np.array(lam, dtype=float),
                 np.array(q, dtype=float),
                 {k: np.array(v, dtype=float) for k, v in problem.layer_potentials(x).items()})


def static_stats(result: StaticResult, wall_time: float | None = None) -> dict[str, Any]:
    return {"newton_iterations": int(result.newton_iterations),
            "load_steps": len(result.steps), "cuts": int(result.cuts),
            "converged": bool(result.converged),
            "wall_time_s": float(wall_time) if wall_time is not None else None,
            "assembly_seconds": float(result.assembly_seconds),
            "linear_solve_seconds": float(result.solve_seconds)}


def dynamic_stats(result: Any, wall_time: float | None = None) -> dict[str, Any]:
    stats: dict[str, Any] = {
        "newton_iterations": int(result.newton_iterations), "steps": int(result.steps),
        "cuts": int(result.cuts), "converged": bool(result.converged),
        "rho_inf": float(result.rho_inf), "dt": float(result.dt),
        "wall_time_s": float(wall_time) if wall_time is not None else None}
    if hasattr(result, "statistics"):
        with contextlib.suppress(Exception):  # statistics() is informational
            stats.update({k: v for k, v in result.statistics().items() if k not in stats})
    return stats


def probe_history(probes: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, np.ndarray]]:
    """``[{probe: {quantity: v}}]`` per step as ``{probe: {quantity: array}}``."""
    return {name: {q: np.array([p[name][q] for p in probes]) for q in probes[0][name]}
            for name in (probes[0] if probes else {})}


def histories(history: dict[str, dict[str, Any]], energy: dict[str, Any]) -> dict[str, np.ndarray]:
    """Probe and energy histories as result-file datasets."""
    out = {f"history/{name}/{q}": np.asarray(v) for name, values in history.items()
           for q, v in values.items()}
    out.update({f"energy_history/{k}": np.asarray(v) for k, v in energy.items()})
    return out


class Result:
    """Every step of a solve as per-node arrays (SI units, global coordinates).

    Attributes:
        scene: the :class:`Scene` solved.
        labels: (n_steps,) each step's load factor (static) or time (dynamic, from t = 0).
        states: (n_steps, n) the full unknown vector of each step (fixed ones included).
        state, reference, positions, displacements, slopes_x, slopes_y, potentials,
            potential_gradients, multipliers: the last step's arrays (see :meth:`nodal`).
        probes: ``{name: {quantity: value}}`` at the last step.
        energies: ``{"elastic": J, "electric": J}`` at the last step.
        stats: newton_iterations, load_steps, cuts, converged, wall_time_s (and more).
        effects: the effects simulated; unknowns: the unknown counts; backend: kernels used.
        times, history, energy_history: dynamic solves only (None / empty otherwise):
            output times, ``{name: {quantity: array}}`` and ``{kind: array}``.
        load_factors: static solves only (None otherwise): the load factor of each step.
    """

    def __init__(self, scene: Scene, frames: list[Frame], probes: dict[str, dict[str, float]],
                 energies: dict[str, float], stats: dict[str, Any], effects: list[str],
                 unknowns: dict[str, int], backend: str = "",
                 history: dict[str, dict[str, np.ndarray]] | None = None,
                 energy_history: dict[str, np.ndarray] | None = None,
                 index: dict[str, np.ndarray] | None = None) -> None:
        """``index``: where q and the layer potentials sit in a state (index_maps); without
        it the result can be evaluated but not saved."""
        if not frames:
            raise SceneError("result", "a result needs at least one step")
        self.scene = scene
        self.label = _label_kind(scene)
        self.labels = np.array([f.label for f in frames], dtype=float)
        self.states = np.array([f.state for f in frames])
        self._multipliers = [f.multipliers for f in frames]
        self._q = np.array([f.q for f in frames])  # (steps, nodes, 9)
        self.layers = list(frames[0].phis)
        self._phi = {name: np.array([f.phis[name] for f in frames]) for name in self.layers}
        self.probes = probes
        self.energies = energies
        self.stats = stats
        self.effects = effects
        self.unknowns = unknowns
        self.backend = backend
        self.history = history or {}
        self.energy_history = energy_history or {}
        self._index = index
        self._mesh: PlateMesh | None = None
        self._law: derived.SectionLaw | None = None
        self._problem: Problem | None = None

    # ------------------------------------------------------------------ building
    @classmethod
    def from_states(cls, problem: Problem, labels: list[float], states: list[np.ndarray],
                    multipliers: list[np.ndarray], **meta: Any) -> Result:
        """A result of ``problem`` from its steps' states (``meta``: probes, energies, stats,
        history, energy_history; probes and energies of the last state by default)."""
        frames = [frame_of(problem, t, x, lam)
                  for t, x, lam in zip(labels, states, multipliers, strict=True)]
        meta.setdefault("probes", problem.probe_values(states[-1]))
        meta.setdefault("energies", problem.energies(states[-1]))
        meta.setdefault("stats", {})
        out = cls(problem.scene, frames, effects=list(problem.plan.effects),
                  unknowns=problem.unknown_counts(), backend=problem.backend.name,
                  index=index_maps(problem), **meta)
        out._problem, out._mesh = problem, problem.mesh
        return out

    @classmethod
    def from_static(cls, problem: Problem, result: StaticResult,
                    wall_time: float | None = None) -> Result:
        """Every load step of :func:`piezoancf.solvers.static.solve_static` on ``problem``."""
        stats = static_stats(result, wall_time)
        steps = result.steps
        return cls.from_states(problem, [s.factor for s in steps], [s.x for s in steps],
                               [s.lam for s in steps], stats=stats)

    @classmethod
    def from_dynamic(cls, problem: Problem, result: Any, wall_time: float | None = None) -> Result:
        """Every output step of :func:`piezoancf.solvers.genalpha.solve_dynamic`, with the
        histories."""
        if not result.x:
            raise SceneError("dynamic", "the dynamic solve recorded no output step")
        stats = dynamic_stats(result, wall_time)
        history = probe_history(result.probes)
        energy_history = {k: np.array(v, dtype=float) for k, v in result.energy.items()}
        times = list(result.t)[-len(result.x):]  # a resumed solve holds the new steps only
        return cls.from_states(problem, times, list(result.x), list(result.lam), stats=stats,
                               history=history, energy_history=energy_history)

    # ------------------------------------------------------------------ the steps
    @property
    def n_steps(self) -> int:
        return int(self.labels.size)

    @property
    def times(self) -> np.ndarray | None:
        return self.labels if self.label == "t" else None

    @property
    def load_factors(self) -> np.ndarray | None:
        return self.labels if self.label == "load_factor" else None

    @property
    def mesh(self) -> PlateMesh:
        if self._mesh is None:
            self._mesh = PlateMesh.from_plate(self.scene.plate)
        return self._mesh

    @property
    def law(self) -> derived.SectionLaw:
        """The section's constitutive constants (physics/derived.py)."""
        if self._law is None:
            self._law = derived.section_law(self.scene)
        return self._law

    @property
    def n_nodes(self) -> int:
        return int(self._q.shape[1])

    def _step(self, step: int) -> int:
        if not -self.n_steps <= step < self.n_steps:
            raise SceneError("step", f"step {step} does not exist",
                             f"0 … {self.n_steps - 1} (or −1 … −{self.n_steps})")
        return step % self.n_steps

    def frame(self, step: int = -1) -> Frame:
        k = self._step(step)
        return Frame(float(self.labels[k]), self.states[k], self._multipliers[k], self._q[k],
                     {name: phi[k] for name, phi in self._phi.items()})

    def frames(self) -> Iterator[Frame]:
        return (self.frame(k) for k in range(self.n_steps))

    def nodal(self, name: str, step: int = -1) -> np.ndarray:
        """A field at the nodes, as in the ParaView files (``fields(step)`` lists them)."""
        fields = self.fields(step)
        if name not in fields:
            raise SceneError("field", f"no field {name!r} in this result",
                             ", ".join(sorted(fields)))
        return fields[name]

    def fields(self, step: int = -1) -> dict[str, np.ndarray]:
        """Every nodal field of a step (the ParaView files' arrays)."""
        return resultfile.point_fields(self.mesh, self.law, self.frame(step))

    # the last step's arrays, by their historical names
    @property
    def state(self) -> np.ndarray:
        return self.states[-1]

    @property
    def multipliers(self) -> np.ndarray:
        return self._multipliers[-1]

    @property
    def reference(self) -> np.ndarray:
        return nodal_slots(self.mesh.reference_coordinates())[0]

    @property
    def positions(self) -> np.ndarray:
        return self._q[-1][:, :3]

    @property
    def displacements(self) -> np.ndarray:
        return self.positions - self.reference

    @property
    def slopes_x(self) -> np.ndarray:
        return self._q[-1][:, 3:6]

    @property
    def slopes_y(self) -> np.ndarray:
        return self._q[-1][:, 6:9]

    @property
    def potentials(self) -> np.ndarray | None:
        """The (bottom) layer's nodal potential difference φ (V); None without electrics."""
        return self._phi[self.layers[0]][-1][:, 0] if self.layers else None

    @property
    def potential_gradients(self) -> np.ndarray | None:
        return self._phi[self.layers[0]][-1][:, 1:] if self.layers else None

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, quantity: str, x: Any, y: Any, step: int = -1,
                 layer: str | None = None) -> np.ndarray:
        """``quantity`` (one of QUANTITIES) at reference points (x, y): scalars or arrays
        broadcast together; shape ``x.shape`` (+ (3,) for vectors). ``layer``: which
        piezoelectric layer (default the bottom one) for potential and the electric
        quantities."""
        if quantity not in QUANTITIES:
            raise SceneError("quantity", f"unknown quantity {quantity!r}",
                             ", ".join(QUANTITIES))
        xs, ys = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        frame = self.frame(step)
        element, xi, eta = derived.locate(self.mesh, xs, ys)
        k = derived.at_points(self.mesh, frame.q, frame.phis, element, xi, eta)
        width = QUANTITIES[quantity]
        if quantity in ("displacement", "position"):
            value = k.r - (0.0 if quantity == "position" else
                           derived.at_points(self.mesh, self.mesh.reference_coordinates(), {},
                                             element, xi, eta).r)
        elif quantity in ("potential", "electric_field", "electric_displacement",
                          "charge_density"):
            if not self.layers:
                value = np.zeros(xs.size)
            else:
                name = self._layer(layer)
                if quantity == "potential":
                    value = k.phi[name][:, 0]
                else:
                    values = derived.quantities(self.law, k)
                    key = quantity + (f"_{name}" if len(self.layers) > 1 else "")
                    if key not in values:
                        raise SceneError("quantity", f"{quantity} is not defined for layer "
                                         f"{name!r} (a d33-mode ply)", "charge_density")
                    value = values[key]
        else:
            value = derived.quantities(self.law, k)[quantity]
        return value.reshape(xs.shape + ((width,) if width else ()))

    def _layer(self, layer: str | None) -> str:
        if layer is None:
            return self.layers[0]
        if layer not in self.layers:
            raise SceneError("layer", f"no piezoelectric layer {layer!r}",
                             ", ".join(repr(n) for n in self.layers))
        return layer

    def _scalar(self, value: np.ndarray) -> Any:
        return float(value) if value.ndim == 0 else value

    def displacement(self, x: Any, y: Any, step: int = -1) -> np.ndarray:
        """(ux, uy, uz) at the reference point (x, y), through the element shape functions;
        with arrays ``x``, ``y``: an array of shape ``x.shape + (3,)``."""
        return self.evaluate("displacement", x, y, step)

    def position(self, x: Any, y: Any, step: int = -1) -> np.ndarray:
        """The deformed position r of the reference point (x, y) (arrays as displacement)."""
        return self.evaluate("position", x, y, step)

    def potential(self, x: Any, y: Any, step: int = -1, layer: str | None = None) -> Any:
        """The potential difference φ (V) at (x, y); 0 without electrics. A float for one
        point, an array of ``x.shape`` for arrays."""
        return self._scalar(self.evaluate("potential", x, y, step, layer))

    def membrane_strain(self, x: Any, y: Any, step: int = -1) -> np.ndarray:
        """[ε_xx, ε_yy, γ_xy] of the reference surface (Green–Lagrange)."""
        return self.evaluate("membrane_strain", x, y, step)

    def curvature(self, x: Any, y: Any, step: int = -1) -> np.ndarray:
        """[κ_xx, κ_yy, 2κ_xy] (1/m) along the unit normal."""
        return self.evaluate("curvature", x, y, step)

    def membrane_force(self, x: Any, y: Any, step: int = -1) -> np.ndarray:
        """[N_xx, N_yy, N_xy] (N/m), the membrane forces per unit width."""
        return self.evaluate("membrane_force", x, y, step)

    def bending_moment(self, x: Any, y: Any, step: int = -1) -> np.ndarray:
        """[M_xx, M_yy, M_xy] (N m/m), the bending moments per unit width (∂W/∂κ)."""
        return self.evaluate("bending_moment", x, y, step)

    def electric_field(self, x: Any, y: Any, step: int = -1, layer: str | None = None) -> Any:
        """A layer's field along its poling (V/m)."""
        return self._scalar(self.evaluate("electric_field", x, y, step, layer))

    def electric_displacement(self, x: Any, y: Any, step: int = -1,
                              layer: str | None = None) -> Any:
        """A d31-mode layer's electric displacement along its poling (C/m²)."""
        return self._scalar(self.evaluate("electric_displacement", x, y, step, layer))

    def charge_density(self, x: Any, y: Any, step: int = -1, layer: str | None = None) -> Any:
        """The charge per area on a layer's top electrode (C/m²)."""
        return self._scalar(self.evaluate("charge_density", x, y, step, layer))

    # ------------------------------------------------------------------ output
    def plot(self, path: str | Path, field: str = "displacement", component: int | None = None,
             step: int = -1, scale: float | None = None) -> Path:
        """A PNG of the deformed plate (3-D, out-of-plane motion visible) coloured by a
        nodal field (``fields()`` lists them; a vector's ``component`` or, by default, its
        magnitude), with a colour bar in the field's unit. ``scale`` magnifies the
        displacement (default: so the largest is a tenth of the plate's size, never below 1).
        ``path``: a .png file, or a folder (``<folder>/<scene>_<field>.png``)."""
        from .plots import deformed_plot

        out = Path(path)
        if out.suffix != ".png":
            out = out / f"{self.scene.name}_{field}{'' if component is None else component}.png"
        out.parent.mkdir(parents=True, exist_ok=True)
        return deformed_plot(self, out, field, component, step, scale)

    def to_paraview(self, path: str | Path) -> Path:
        """One step (the last) with every nodal field as a VTU file."""
        import meshio

        text = str(path)
        path = Path(path)
        if text.endswith(("/", os.sep)) or path.is_dir():  # a folder: <folder>/<scene>.vtu
            path = path / f"{self.scene.name}.vtu"
        elif path.suffix == "":
            path = path.with_suffix(".vtu")
        path.parent.mkdir(parents=True, exist_ok=True)
        mesh = meshio.Mesh(points=self.reference, cells=[("quad", self.mesh.elements)],
                           point_data=self.fields())
        mesh.write(str(path))
        return path

    def meta(self) -> dict[str, Any]:
        """The metadata of the result files (JSON types)."""
        return {"scene": scene_to_dict(self.scene), "probes": self.probes,
                "energies": self.energies, "stats": self.stats, "effects": self.effects,
                "unknowns": self.unknowns, "backend": self.backend, "label": self.label}

    def histories(self) -> dict[str, np.ndarray]:
        """The probe and energy histories as result-file datasets."""
        return histories(self.history, self.energy_history)

    def save(self, path: str | Path) -> Path:
        """Save as ``<path>.xdmf`` + ``<path>.h5`` (every step; ParaView opens the .xdmf);
        returns the .h5 path, which :meth:`load` reads back."""
        if self._index is None:
            raise SceneError("result", "this result does not know its state layout",
                             "a result from a solve or from Result.load")
        path = resultfile.stem_of(Path(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        return resultfile.write(path, self.scene, self.frames(), self.meta(),
                                histories(self.history, self.energy_history), self._index)

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """A result written by :meth:`save` (its .h5, .xdmf or their stem), or a
        ``piezoancf run`` folder (its results.h5: every step of the run)."""
        path = Path(path)
        if path.is_dir():
            if not (path / f"{RUN_STEM}.h5").is_file():
                if (path / "checkpoint.npz").is_file():
                    raise SceneError(str(path), "the dynamic run there was interrupted (its "
                                     "finished steps are in steps/): continue it with "
                                     f"piezoancf run SCENE --resume {path}")
                raise SceneError(str(path), f"the folder has no {RUN_STEM}.h5 (what a "
                                 "piezoancf run writes, unless output.fields = false)",
                                 "a run's output folder or a file written by Result.save")
            path = path / f"{RUN_STEM}.h5"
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
        meta, data = resultfile.read(path)
        scene = load_scene_dict(meta["scene"], source=str(path))
        history: dict[str, dict[str, np.ndarray]] = {}
        energy_history: dict[str, np.ndarray] = {}
        for key, value in data.items():
            parts = key.split("/")
            if parts[0] == "history" and len(parts) == 3:
                history.setdefault(parts[1], {})[parts[2]] = value
            elif parts[0] == "energy_history" and len(parts) == 2:
                energy_history[parts[1]] = value
        layers = meta["layers"]
        index = {key[len("index/"):]: value for key, value in data.items()
                 if key.startswith("index/")}
        frames = []
        for k, t in enumerate(data["label"]):
            x = data["state"][k]
            frames.append(Frame(float(t), x, data["multipliers"][k], x[index["q"]],
                                {name: x[index[f"phi_{i}"]] for i, name in enumerate(layers)}))
        return cls(scene, frames, probes=meta["probes"], energies=meta["energies"],
                   stats=meta["stats"], effects=meta["effects"], unknowns=meta["unknowns"],
                   backend=meta.get("backend", ""), history=history,
                   energy_history=energy_history, index=index)

    # ------------------------------------------------------------------ display
    def __repr__(self) -> str:
        lines = [f"Result(scene {self.scene.name!r}, {self.scene.analysis}, "
                 f"{self.n_nodes} nodes, {self.n_steps} step(s), backend {self.backend or '?'})"]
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

