"""Build a model in Python: a thin layer over the scene data model.

A :class:`Model` *is* a scene under construction: every call adds one entry to a
scene table (the dict a TOML scene file parses to) and validates the whole scene
through :func:`~piezoancf.scene.schema.load_scene_dict` at once, so a bad input raises
:class:`~piezoancf.errors.SceneError` at the call, naming the scene key, with the
scene loader's own message. ``model.to_scene()`` is the same :class:`Scene` a
scene file with the same content gives, and ``model.to_toml(path)`` writes it::

    import piezoancf as pz
    from piezoancf import loads

    model = pz.Model(name="patch")
    plate = model.add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(6, 6), material=pz.PVDF)
    model.clamp(plate.node(0.0, 0.0))
    model.add_load(loads.SurfaceCharge(0.01))
    model.add_probe("A", 0.1, 0.1, quantities=("ux", "uy", "phi"))
    result = model.solve_static()
    print(result.displacement(0.1, 0.1))
"""

from __future__ import annotations

import copy
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import SceneError
from ..fem.mesh import PlateMesh
from .materials import MATERIALS, Material, OrthotropicMaterial
from .schema import (
    EDGE_LOADS,
    LOAD_KEYS,
    Load,
    Plate,
    Scene,
    Selection,
    load_scene_dict,
    load_scene_file,
    scene_to_dict,
    set_key,
)

if TYPE_CHECKING:
    from ..io.results import Result
    from ..solvers.harmonic import HarmonicResult
    from ..solvers.modal import ModalResult

__all__ = [
    "BaseAcceleration",
    "EdgeForce",
    "EdgeMoment",
    "EdgeTraction",
    "Gravity",
    "Model",
    "PlateHandle",
    "PointForce",
    "SurfaceCharge",
    "Voltage",
    "load_scene",
    "loads",
]

Vec3Like = Sequence[float]
SelectionLike = Selection | Mapping[str, Any]
Range = tuple[float, float]


# ====================================================================== helpers
def _coord_out(c: Any) -> Any:
    return [c[0], c[1]] if isinstance(c, (tuple, list)) else c


def _selection_dict(sel: SelectionLike, key: str = "at") -> dict[str, Any]:
    """A selection as its scene table (``{x = ..., y = ...}``)."""
    if isinstance(sel, Selection):
        out: dict[str, Any] = {}
        if sel.x is not None:
            out["x"] = _coord_out(sel.x)
        if sel.y is not None:
            out["y"] = _coord_out(sel.y)
        return out
    if isinstance(sel, Mapping):
        return {str(k): _coord_out(v) for k, v in sel.items()}
    raise SceneError(key, f"expected a Selection (plate.edge/node/region), got "
                     f"{type(sel).__name__} {sel!r}", "plate.edge(x=...), plate.node(x, y), "
                     "plate.region(x=(lo, hi), y=(lo, hi))")


def _vec(value: Any) -> Any:
    """A 3-vector as a tuple (left as is when it is not a sequence: the loader says why)."""
    if isinstance(value, (list, tuple)):
        return tuple(value)
    try:
        import numpy as np

        if isinstance(value, np.ndarray):
            return tuple(value.tolist())
    except ImportError:  # pragma: no cover
        pass
    return value


def _scene_value(value: Any) -> Any:
    """A Python value as a scene table holds it (what TOML parses to and the scene loader
    takes: tuples and numpy arrays as lists, numpy scalars as numbers)."""
    if isinstance(value, Mapping):
        return {str(k): _scene_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_scene_value(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _scene_value(value.tolist())
    return value


def _as_selection(sel: SelectionLike | None) -> Selection | None:
    if sel is None or isinstance(sel, Selection):
        return sel
    if isinstance(sel, Mapping):
        def conv(v: Any) -> Any:
            return tuple(v) if isinstance(v, (list, tuple)) else v

        return Selection(x=conv(sel.get("x")), y=conv(sel.get("y")))
    return sel  # not a selection: load_to_dict / the scene loader reject it


def load_to_dict(load: Load) -> dict[str, Any]:
    """A :class:`Load` as its ``[[load]]`` table (the inverse of the scene loader)."""
    if not isinstance(load, Load):
        raise SceneError("load", f"expected a load (piezoancf.loads.*), got "
                         f"{type(load).__name__} {load!r}",
                         "loads.SurfaceCharge, EdgeTraction, EdgeForce, PointForce, Gravity, "
                         "Voltage, EdgeMoment, BaseAcceleration")
    if load.kind not in LOAD_KEYS:
        raise SceneError("load.kind", f"unknown load kind {load.kind!r}", ", ".join(LOAD_KEYS))
    item: dict[str, Any] = {}
    for name in LOAD_KEYS[load.kind]:
        value = getattr(load, name)
        if value is None:
            continue
        if name == "phase" and load.amplitude is None and value == 0.0:
            continue  # the default phase of a constant load is not written
        if isinstance(value, Selection):
            value = _selection_dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        item[name] = value
    return item


# ====================================================================== loads
def SurfaceCharge(value: float | None = None, region: SelectionLike | None = None,  # noqa: N802
                  steps: int | None = None, *, amplitude: float | None = None,
                  frequency: float | None = None, phase: float = 0.0,
                  layer: str | None = None) -> Load:
    """Free charge density q (C/m²) on the top electrode, −q on the bottom.

    ``region`` ``None`` means the whole plate; a sine ``amplitude · sin(2π f t + phase)``
    (dynamics only) instead of ``value``; ``layer``: the piezoelectric layer of a stack.
    """
    return Load(kind="surface_charge", value=value, region=_as_selection(region), steps=steps,
                amplitude=amplitude, frequency=frequency, phase=phase, layer=layer)


def EdgeTraction(at: SelectionLike, traction: Vec3Like,  # noqa: N802
                 steps: int | None = None) -> Load:
    """Dead traction [tx, ty, tz] (Pa) on an edge face; line force = traction × thickness."""
    return Load(kind="edge_traction", at=_as_selection(at), traction=_vec(traction), steps=steps)


def EdgeForce(at: SelectionLike, force: Vec3Like, steps: int | None = None) -> Load:  # noqa: N802
    """Total dead force [fx, fy, fz] (N) spread uniformly along an edge."""
    return Load(kind="edge_force", at=_as_selection(at), force=_vec(force), steps=steps)


def PointForce(at: SelectionLike, force: Vec3Like, steps: int | None = None) -> Load:  # noqa: N802
    """Dead force [fx, fy, fz] (N) at one node."""
    return Load(kind="point_force", at=_as_selection(at), force=_vec(force), steps=steps)


def Gravity(g: Vec3Like = (0.0, 0.0, -9.81), steps: int | None = None) -> Load:  # noqa: N802
    """Body force ρ g (m/s²); needs the material density."""
    return Load(kind="gravity", g=_vec(g), steps=steps)


def Voltage(value: float | None = None, amplitude: float | None = None,  # noqa: N802
            frequency: float | None = None, phase: float = 0.0,
            region: SelectionLike | None = None, steps: int | None = None,
            layer: str | None = None) -> Load:
    """Electrodes at a potential difference: ``value`` (V), or a sine (dynamics only);
    ``layer``: the piezoelectric layer of a stack whose faces they cover."""
    return Load(kind="voltage", value=value, amplitude=amplitude, frequency=frequency,
                phase=phase, region=_as_selection(region), steps=steps, layer=layer)


def BaseAcceleration(direction: Vec3Like, value: float | None = None,  # noqa: N802
                     amplitude: float | None = None, frequency: float | None = None,
                     phase: float = 0.0, steps: int | None = None) -> Load:
    """The supports accelerate along ``direction``: ``value`` (m/s²), or a sine (dynamics
    only); results are the motion relative to the supports."""
    return Load(kind="base_acceleration", direction=_vec(direction), value=value,
                amplitude=amplitude, frequency=frequency, phase=phase, steps=steps)


def EdgeMoment(at: SelectionLike, moment: float, axis: Vec3Like,  # noqa: N802
               steps: int | None = None) -> Load:
    """Conservative bending moment (N·m, total over the edge) about the unit vector ``axis``."""
    return Load(kind="edge_moment", at=_as_selection(at), moment=moment, axis=_vec(axis),
                steps=steps)


class _Loads:
    """The load constructors, exposed as ``piezoancf.loads``; each returns a :class:`Load`."""

    SurfaceCharge = staticmethod(SurfaceCharge)
    EdgeTraction = staticmethod(EdgeTraction)
    EdgeForce = staticmethod(EdgeForce)
    PointForce = staticmethod(PointForce)
    Gravity = staticmethod(Gravity)
    Voltage = staticmethod(Voltage)
    EdgeMoment = staticmethod(EdgeMoment)
    BaseAcceleration = staticmethod(BaseAcceleration)
    Load = Load

    def __repr__(self) -> str:
        return "<piezoancf.loads: SurfaceCharge, EdgeTraction, EdgeForce, PointForce, " \
            "Gravity, Voltage, EdgeMoment, BaseAcceleration>"


#: The load constructors: ``loads.SurfaceCharge(0.01)``, ``loads.EdgeForce(edge, f)``, ...
loads = _Loads()


# ====================================================================== plate handle
class PlateHandle:
    """The plate of a model: makes node selections in reference coordinates.

    ``x ∈ [0, length]``, ``y ∈ [0, width]`` regardless of the plate's origin.
    """

    def __init__(self, plate: Plate) -> None:
        self._plate = plate

    @property
    def plate(self) -> Plate:
        return self._plate

    @property
    def length(self) -> float:
        return self._plate.length

    @property
    def width(self) -> float:
        return self._plate.width

    @property
    def thickness(self) -> float:
        return self._plate.thickness

    @property
    def mesh(self) -> tuple[int, int]:
        return self._plate.mesh

    def _check(self, table: dict[str, Any], key: str) -> Selection:
        from .schema import _selection

        sel = _selection(table, key, self._plate)
        # a selection that matches no node is an error, not a no-op
        PlateMesh.from_plate(self._plate).select_nodes(sel, key)
        return sel

    def edge(self, x: float | None = None, y: float | None = None) -> Selection:
        """Every node on the line x = value or y = value (give exactly one)."""
        if (x is None) == (y is None):
            raise SceneError("at", "an edge needs exactly one of x, y",
                             f"edge(x=0.0), edge(x={self.length:g}), edge(y=0.0) or "
                             f"edge(y={self.width:g})")
        table = {"x": x} if x is not None else {"y": y}
        return self._check(table, "at")

    def node(self, x: float, y: float) -> Selection:
        """The node at reference point (x, y)."""
        return self._check({"x": x, "y": y}, "at")

    def region(self, x: Range | None = None, y: Range | None = None) -> Selection:
        """The nodes (or, for loads, elements) with x in [lo, hi] and y in [lo, hi]."""
        table: dict[str, Any] = {}
        if x is not None:
            table["x"] = list(x) if isinstance(x, (list, tuple)) else x
        if y is not None:
            table["y"] = list(y) if isinstance(y, (list, tuple)) else y
        if not table:
            return self._check({"x": [0.0, self.length]}, "region")
        return self._check(table, "region")

    def __repr__(self) -> str:
        p = self._plate
        return (f"PlateHandle(size=({p.length:g}, {p.width:g}), thickness={p.thickness:g}, "
                f"mesh={p.mesh}, origin={p.origin})")


# ====================================================================== model
def _material_entry(material: Material | OrthotropicMaterial | str | Mapping[str, Any]) -> Any:
    if isinstance(material, (Material, OrthotropicMaterial)):
        if MATERIALS.get(material.name) == material:
            return material.name
        table: dict[str, Any] = {"name": material.name} if material.name != "custom" else {}
        table.update(material.to_dict())
        return table
    if isinstance(material, Mapping):
        return dict(material)
    return material  # a packaged name (or garbage: the loader says why)


def _positive_sizes(size: list[Any]) -> list[float]:
    """The plate's (length, width) where both are positive numbers (else 1: the scene
    loader then names the bad one)."""
    return [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
            else 1.0 for v in size]


def _check_mesh(scene: Scene) -> None:
    """Selections that the scene loader cannot check alone: each must match mesh nodes."""
    mesh = PlateMesh.from_plate(scene.plate)
    for i, bc in enumerate(scene.bcs):
        mesh.select_nodes(bc.at, f"bc.{i}.at")
    for i, joint in enumerate(scene.joints):
        nodes = mesh.select_nodes(joint.at, f"joint.{i}.at")
        if nodes.size != 1:
            raise SceneError(f"joint.{i}.at", f"a spherical joint needs one node, the "
                             f"selection matches {nodes.size}", "{ x = ..., y = ... }")
    for i, load in enumerate(scene.loads):
        if load.kind in EDGE_LOADS and load.at is not None:
            mesh.edge_elements(load.at, f"load.{i}.at")
        elif load.kind == "point_force" and load.at is not None:
            mesh.select_nodes(load.at, f"load.{i}.at")
        elif load.region is not None:
            mesh.select_elements(load.region, f"load.{i}.region")


class Model:
    """A scene built call by call; see the module docstring.

    Args:
        name: the scene name (names the results folder of ``piezoancf run``).
        description: free text.
        analysis: ``"static"`` or ``"dynamic"``: what :meth:`to_scene` reports; the
            ``solve_*`` methods set it for their own solve.
    """

    def __init__(self, name: str = "model", description: str = "",
                 analysis: str = "static") -> None:
        self._data: dict[str, Any] = {}
        self._plate: PlateHandle | None = None
        self._commit({"name": name, "description": description, "analysis": analysis},
                     need_plate=False)

    # ------------------------------------------------------------------ core
    @staticmethod
    def _validate(data: Mapping[str, Any]) -> Scene:
        """The scene of ``data``, partial models allowed (placeholders for what is missing)."""
        trial = copy.deepcopy(dict(data))
        if "plate" not in trial or ("material" not in trial and "layer" not in trial):
            # only the top-level keys can be checked without a plate
            probe = {k: v for k, v in trial.items() if k in ("name", "description",
                                                                "analysis", "effects")}
            probe.update(material="pvdf", plate={"length": 1.0, "width": 1.0,
                                                 "thickness": 0.01, "mesh": [1, 1]})
            trial = probe
        if trial.get("analysis") == "dynamic" and "dynamic" not in trial:
            trial["dynamic"] = {"t_end": 1.0, "dt": 1.0}  # placeholder until set_dynamic
        if trial.get("analysis") == "harmonic" and "harmonic" not in trial:
            trial["harmonic"] = {"frequencies": [1.0]}  # placeholder until solve_harmonic
            if not trial.get("load"):
                trial["analysis"] = "modal"  # a harmonic model without loads yet
        scene = load_scene_dict(trial, source="<model>")
        _check_mesh(scene)
        return scene

    def _commit(self, changes: Mapping[str, Any], need_plate: bool = True,
                append: tuple[str, dict[str, Any]] | None = None) -> None:
        if need_plate and self._plate is None:
            raise SceneError("plate", "the model has no plate yet",
                             "model.add_plate(size=(L, W), thickness=..., mesh=(nx, ny), "
                             "material=...) first")
        data = copy.deepcopy(self._data)
        for key, value in changes.items():
            if value is None:
                data.pop(key, None)
            else:
                data[key] = value
        if append is not None:
            section, item = append
            data.setdefault(section, []).append(item)
        self._validate(data)
        self._data = data

    # ------------------------------------------------------------------ top level
    @property
    def name(self) -> str:
        return str(self._data["name"])

    @name.setter
    def name(self, value: str) -> None:
        self._commit({"name": value}, need_plate=False)

    @property
    def description(self) -> str:
        return str(self._data.get("description", ""))

    @description.setter
    def description(self, value: str) -> None:
        self._commit({"description": value}, need_plate=False)

    @property
    def analysis(self) -> str:
        return str(self._data.get("analysis", "static"))

    @analysis.setter
    def analysis(self, value: str) -> None:
        self._commit({"analysis": value}, need_plate=False)

    @property
    def effects(self) -> list[str] | None:
        """Explicit effects (``None``: inferred from the model, SCENES.md 'Effects')."""
        effects = self._data.get("effects")
        return None if effects is None else list(effects)

    @effects.setter
    def effects(self, value: Sequence[str] | None) -> None:
        if value is not None and (isinstance(value, str) or not isinstance(value, Sequence)):
            raise SceneError("effects", f"expected a list of effect names, got "
                             f"{type(value).__name__} {value!r}",
                             "a list such as ['membrane', 'bending'], or None (inferred)")
        self._commit({"effects": None if value is None else list(value)}, need_plate=False)

    @property
    def plate(self) -> PlateHandle:
        if self._plate is None:
            raise SceneError("plate", "the model has no plate yet", "model.add_plate(...)")
        return self._plate

    # ------------------------------------------------------------------ building
    def add_plate(self, size: tuple[float, float], thickness: float | None = None,
                  mesh: tuple[int, int] = (1, 1),
                  material: Material | str | Mapping[str, Any] | None = None,
                  quadrature: int = 5,
                  origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  reference: str | float | None = None) -> PlateHandle:
        """The plate: ``size = (length, width)`` (m), ``mesh = (nx, ny)`` elements.

        ``material``: a :class:`Material`, a packaged name (``"pvdf"``) or a table, with
        the ``thickness``. Leave both out for a layer stack and add its layers, bottom to
        top, with :meth:`add_layer` (``reference``: where the reference surface lies,
        "mid", "bottom", "top" or a height above the bottom face). One plate per model.
        """
        if self._plate is not None:
            raise SceneError("plate", "the model already has a plate (one plate per model)",
                             "a new Model for another plate")
        size, mesh, origin = _scene_value(size), _scene_value(mesh), _scene_value(origin)
        if not isinstance(size, list) or len(size) != 2:
            raise SceneError("plate.length", f"size = {size!r} is not (length, width)",
                             "size=(length, width) in m")
        plate = {
            "length": size[0], "width": size[1], "thickness": _scene_value(thickness),
            "mesh": mesh, "quadrature": _scene_value(quadrature), "origin": origin,
            "reference": _scene_value(reference),
        }
        plate = {k: v for k, v in plate.items() if v is not None}
        if material is None:  # a stack: checked with a placeholder layer until add_layer
            if thickness is not None:
                raise SceneError("plate.thickness", "a layer stack's thickness is the sum of "
                                 "its layers", "add_plate(size, mesh=...) and add_layer(...)")
            trial = {"plate": {k: v for k, v in plate.items() if k != "reference"},
                     "layer": [{"material": "pvdf",
                                "thickness": 1e-3 * min(_positive_sizes(size))}]}
            self._plate = PlateHandle(self._validate(trial).plate)
            self._commit({"plate": plate}, need_plate=False)
            return self._plate
        self._commit({"plate": plate, "material": _material_entry(material)}, need_plate=False)
        self._plate = PlateHandle(self._validate(self._data).plate)
        return self._plate

    def add_layer(self, material: Material | OrthotropicMaterial | str | Mapping[str, Any],
                  thickness: float, name: str | None = None, poling: str | None = None,
                  angle: float | None = None) -> None:
        """Put a layer on top of the stack (layers go bottom to top; the plate's thickness
        is their sum). ``poling`` "up" (default for a piezoelectric layer) or "down";
        ``angle`` (degrees) the fibre angle of an orthotropic ply."""
        if self._plate is None:
            raise SceneError("layer", "the model has no plate yet",
                             "model.add_plate(size=(L, W), mesh=(nx, ny)) first")
        if "material" in self._data:
            raise SceneError("layer", "the plate was made of one material (add_plate's "
                             "material): it has no stack", "add_plate(size, mesh=...) without "
                             "material and thickness, then add_layer(...)")
        item: dict[str, Any] = {"material": _material_entry(material),
                                "thickness": _scene_value(thickness)}
        for key, value in (("name", name), ("poling", poling), ("angle", angle)):
            if value is not None:
                item[key] = _scene_value(value)
        self._commit({}, append=("layer", item))
        self._plate = PlateHandle(self._validate(self._data).plate)

    def add_electrode(self, name: str, faces: Sequence[int],
                      region: SelectionLike | None = None) -> None:
        """An electrode on ``faces`` of the stack (0 = its bottom … N = its top; a plate of
        one material: 0 and 1) over ``region`` (default the whole face). Touching
        electrodes are one conductor; one with no circuit element floats."""
        item: dict[str, Any] = {"name": name, "faces": [int(f) for f in faces]}
        if region is not None:
            item["region"] = _selection_dict(region, "electrode.region")
        self._commit({}, append=("electrode", item))

    def add_circuit(self, kind: str, between: Sequence[str], value: float | None = None, *,
                    amplitude: float | None = None, frequency: float | None = None,
                    phase: float | None = None, initial_voltage: float | None = None) -> None:
        """A circuit element ``between`` an electrode and ``"ground"`` (or, all but a ground,
        two electrodes): ``"ground"``; a ``"voltage"`` source of ``value`` volts (static
        runs grow it over the load steps) or a sine of ``amplitude``, ``frequency`` (Hz),
        ``phase`` (rad), between electrodes a and b ``P_a = P_b + V``; a ``"resistor"`` of
        ``value`` Ω (a short in statics); a
        ``"capacitor"`` of ``value`` F. ``initial_voltage``: a resistor's or capacitor's
        conductor potential at t = 0 (default 0, uncharged)."""
        item: dict[str, Any] = {"kind": kind, "between": list(between)}
        for key, given in (("value", value), ("amplitude", amplitude), ("frequency", frequency),
                           ("phase", phase), ("initial_voltage", initial_voltage)):
            if given is not None:
                item[key] = _scene_value(given)
        self._commit({}, append=("circuit", item))

    def fix(self, selection: SelectionLike, components: str | Sequence[str]) -> None:
        """Fix components (``["ux", "uz"]``, or a preset ``"clamp"``/``"pin"``/``"all"``/``"ground"``)."""
        fix: Any = components if isinstance(components, str) else list(components)
        self._commit({}, append=("bc", {"at": _selection_dict(selection, "bc.at"), "fix": fix}))

    def clamp(self, selection: SelectionLike) -> None:
        """Clamp: at a point the position and orientation (6 coordinates, the strain stays
        free); along a line the position, the slope along the line and no rotation about
        it (7 per node). See :mod:`piezoancf.fem.supports`."""
        self.fix(selection, "clamp")

    def fix_all(self, selection: SelectionLike) -> None:
        """Fix all 9 mechanical coordinates (position and both slopes: the strain too)."""
        self.fix(selection, "all")

    def pin(self, selection: SelectionLike) -> None:
        """Fix the position (ux, uy, uz) only."""
        self.fix(selection, "pin")

    def ground(self, selection: SelectionLike) -> None:
        """Hold the potential at 0 V."""
        self.fix(selection, "ground")

    def add_joint(self, selection: SelectionLike, kind: str = "spherical",
                  position: Sequence[float] | None = None) -> None:
        """A joint at one node; ``spherical``: the node held at ``position`` (default: where it is)."""
        item: dict[str, Any] = {"kind": kind, "at": _selection_dict(selection, "joint.at")}
        if position is not None:
            item["position"] = list(position) if isinstance(position, (list, tuple)) else position
        self._commit({}, append=("joint", item))

    def add_load(self, load: Load) -> None:
        """Add a load made by one of the ``piezoancf.loads`` constructors."""
        self._commit({}, append=("load", load_to_dict(load)))

    def add_probe(self, name: str, x: float, y: float,
                  quantities: Sequence[str] = ("ux", "uy", "uz")) -> None:
        """Report ``quantities`` (ux uy uz phi) at reference point (x, y) (shape functions)."""
        q: Any = [quantities] if isinstance(quantities, str) else list(quantities)
        self._commit({}, append=("probe", {"name": name, "at": {"x": x, "y": y},
                                           "quantities": q}))

    def set_static(self, steps: int | None = None, tolerance: float | None = None,
                   max_iterations: int | None = None) -> None:
        """Default static settings (``[static]``); ``None`` leaves a setting as it is."""
        table = dict(self._data.get("static", {}))
        for key, value in (("steps", steps), ("tolerance", tolerance),
                           ("max_iterations", max_iterations)):
            if value is not None:
                table[key] = value
        self._commit({"static": table}, need_plate=False)

    def set_dynamic(self, t_end: float, dt: float, rho_inf: float = 0.8,
                    output_every: int = 1, newton: str | None = None,
                    tolerance: float | None = None) -> None:
        """Dynamic settings (``[dynamic]``) used by :meth:`to_scene` for a dynamic model;
        ``newton`` and ``tolerance`` left out are the scene defaults ("modified", 1e-10)."""
        table: dict[str, Any] = {"t_end": t_end, "dt": dt, "rho_inf": rho_inf,
                                 "output_every": output_every}
        for key, value in (("newton", newton), ("tolerance", tolerance)):
            if value is not None:
                table[key] = value
        self._commit({"dynamic": table}, need_plate=False)

    def set_output(self, energy: bool | None = None, fields: bool | None = None,
                   plots: bool | None = None) -> None:
        """What ``piezoancf run`` writes (``[output]``); ``energy`` also for dynamic results."""
        table = dict(self._data.get("output", {}))
        for key, value in (("energy", energy), ("fields", fields), ("plots", plots)):
            if value is not None:
                table[key] = value
        self._commit({"output": table}, need_plate=False)

    # ------------------------------------------------------------------ scenes
    def set(self, key: str, value: Any) -> None:
        """Set one scene key, as ``piezoancf run --set KEY=VALUE`` does, with a Python value:
        ``model.set("plate.mesh", [12, 12])``, ``model.set("load.0.value", 0.02)``.

        The same rules and checks as ``--set`` (a dotted key, list items by index; the whole
        scene validated); a bad key or value raises its SceneError and changes nothing.
        """
        data = copy.deepcopy(self._data)
        set_key(data, key, _scene_value(value))
        scene = self._validate(data)
        self._data = data
        if "plate" in data and "material" in data:
            self._plate = PlateHandle(scene.plate)

    def to_dict(self) -> dict[str, Any]:
        """The scene table (what a TOML scene file parses to), a copy."""
        return copy.deepcopy(self._data)

    def to_scene(self) -> Scene:
        """The validated :class:`Scene`; equal to the scene of the same file."""
        if self._plate is None:
            raise SceneError("plate", "the model has no plate yet", "model.add_plate(...)")
        scene = load_scene_dict(self._data, source="<model>")
        _check_mesh(scene)
        return scene

    def to_toml(self, path: str | Path) -> Path:
        """Write the scene as a TOML file that ``piezoancf run`` and :func:`load_scene` read."""
        import tomli_w

        path = Path(path)
        path.write_text(tomli_w.dumps(scene_to_dict(self.to_scene())))
        return path

    @classmethod
    def from_scene(cls, scene: Scene) -> Model:
        """The model of a scene (``Model.from_scene(s).to_scene() == s``)."""
        model = cls.__new__(cls)
        data = scene_to_dict(scene)
        Model._validate(data)
        model._data = data
        model._plate = PlateHandle(scene.plate)
        return model

    def copy(self) -> Model:
        """An independent copy (change it without changing this one)."""
        model = Model.__new__(Model)
        model._data = copy.deepcopy(self._data)
        model._plate = self._plate
        return model

    # ------------------------------------------------------------------ solving
    def solve_static(self, steps: int | None = None, tolerance: float | None = None,
                     max_iterations: int | None = None,
                     backend: str | None = None) -> Result:
        """Solve the static problem; arguments override the model's ``[static]`` for this solve.

        ``backend``: ``"c"``, ``"python"`` or ``None`` (the C kernels when available).
        Raises SolveError (naming the load step) when Newton fails.
        """
        from ..fem.assembly import Problem
        from ..io.results import Result
        from ..solvers.static import solve_static

        start = time.perf_counter()
        data = copy.deepcopy(self._data)
        data["analysis"] = "static"
        data.pop("dynamic", None)
        static = dict(data.get("static", {}))
        for key, value in (("steps", steps), ("tolerance", tolerance),
                           ("max_iterations", max_iterations)):
            if value is not None:
                static[key] = value
        data["static"] = static
        scene = load_scene_dict(data, source="<model>")
        problem = Problem(scene, backend)
        static_result = solve_static(problem)
        return Result.from_static(problem, static_result, wall_time=time.perf_counter() - start)

    def solve_dynamic(self, t_end: float | None = None, dt: float | None = None,
                      rho_inf: float | None = None, output_every: int | None = None,
                      backend: str | None = None, progress: bool = False) -> Result:
        """Integrate in time (generalized-α) from rest; the result holds the last state
        and the histories (``result.times``, ``result.history``, ``result.energy_history``).

        Each argument left out is the model's ``[dynamic]`` value (:meth:`set_dynamic`, or
        the scene file's), else the scene default (ρ∞ = 0.8, every step output). Every step
        is checked as in ``piezoancf run`` (finite, no inverted element, the energy audit);
        a violation raises SolveError naming the time and the check.
        """
        from ..fem.assembly import Problem
        from ..io.results import Result
        from ..solvers.genalpha import solve_dynamic

        start = time.perf_counter()
        data = copy.deepcopy(self._data)
        data["analysis"] = "dynamic"
        dynamic = dict(data.get("dynamic", {}))
        for key, value in (("t_end", t_end), ("dt", dt), ("rho_inf", rho_inf),
                           ("output_every", output_every)):
            if value is not None:
                dynamic[key] = _scene_value(value)
        for key in ("t_end", "dt"):
            if key not in dynamic:
                raise SceneError(f"dynamic.{key}", "missing: neither given nor set on the model",
                                 f"solve_dynamic({key}=...) or model.set_dynamic(...)")
        data["dynamic"] = dynamic
        scene = load_scene_dict(data, source="<model>")
        problem = Problem(scene, backend)
        dyn = solve_dynamic(problem, scene.dynamic, progress=progress)
        return Result.from_dynamic(problem, dyn, wall_time=time.perf_counter() - start)

    def _linearised_scene(self, analysis: str, section: str,
                          settings: Mapping[str, Any]) -> Scene:
        data = copy.deepcopy(self._data)
        data["analysis"] = analysis
        table = dict(data.get(section, {}))
        table.update({k: _scene_value(v) for k, v in settings.items() if v is not None})
        data[section] = table
        return load_scene_dict(data, source="<model>")

    def solve_modal(self, modes: int | None = None, circuit: str | None = None,
                    about: str | None = None, shift: float | None = None,
                    backend: str | None = None) -> ModalResult:
        """Natural frequencies and mode shapes (``[modal]``; arguments override it for this
        solve): ``circuit`` "short", "open" or "both"; ``about`` "reference" or "static"
        (about the static solution of the model's loads); ``shift`` (Hz): the modes nearest
        it. The result holds ``frequencies[circuit]`` (Hz), ``shapes[circuit]`` (one row per
        mode, mass-normalised increments of the state) and ``k_eff``."""
        from ..fem.assembly import Problem
        from ..solvers.modal import solve_modal

        scene = self._linearised_scene("modal", "modal", {"modes": modes, "circuit": circuit,
                                                          "about": about, "shift": shift})
        return solve_modal(Problem(scene, backend), scene.modal)

    def solve_harmonic(self, frequencies: Sequence[float] | Mapping[str, Any] | None = None,
                       about: str | None = None, excite: Sequence[int | str] | None = None,
                       alpha: float | None = None, beta: float | None = None,
                       backend: str | None = None, method: str | None = None
                       ) -> HarmonicResult:
        """Steady response to the loads as sinusoidal amplitudes (``[harmonic]``,
        ``[damping]``; arguments override them): ``frequencies`` in Hz, a list or
        ``{"start": .., "stop": .., "count": ..}``; ``excite``: the driving loads' indices
        and voltage sources ("circuit.j") (default all); ``alpha``, ``beta``: Rayleigh
        damping; ``method``: "reduced" (default) or "direct" (``[harmonic] method``). The
        result holds
        ``frequencies``, ``probes[name][quantity]`` (complex amplitudes) and ``response``
        (the complex state increments, one row per frequency)."""
        from ..fem.assembly import Problem
        from ..solvers.harmonic import solve_harmonic

        data = copy.deepcopy(self._data)
        if alpha is not None or beta is not None:
            damping = dict(data.get("damping", {}))
            damping.update({k: v for k, v in (("alpha", alpha), ("beta", beta))
                            if v is not None})
            data["damping"] = damping
        model = Model.__new__(Model)
        model._data, model._plate = data, self._plate
        if frequencies is None and "frequencies" not in data.get("harmonic", {}):
            raise SceneError("harmonic.frequencies", "missing: neither given nor in the model",
                             "solve_harmonic(frequencies=[...])")
        scene = model._linearised_scene("harmonic", "harmonic", {
            "frequencies": dict(frequencies) if isinstance(frequencies, Mapping) else
            (list(frequencies) if frequencies is not None else None),
            "about": about, "excite": list(excite) if excite is not None else None,
            "method": method})
        return solve_harmonic(Problem(scene, backend), scene.harmonic, scene.damping)

    def __repr__(self) -> str:
        counts = ", ".join(f"{len(self._data.get(k, []))} {k}" for k in ("bc", "joint", "load",
                                                                        "probe"))
        plate = repr(self._plate) if self._plate is not None else "no plate"
        return f"Model({self.name!r}, {self.analysis}, {plate}, {counts})"


def load_scene(path_or_name: str | Path, overrides: Sequence[str] = ()) -> Model:
    """The model of a scene file or a packaged scene (``"paper-4.1"``), with ``--set`` overrides."""
    if not isinstance(path_or_name, (str, Path)):
        raise SceneError("scene", f"expected a scene file path or a packaged scene name, got "
                         f"{type(path_or_name).__name__} {path_or_name!r}",
                         "a path to a .toml file or a name from piezoancf list")
    if isinstance(overrides, str) or not isinstance(overrides, Sequence) or \
            not all(isinstance(o, str) for o in overrides):
        raise SceneError("overrides", f"expected a list of 'KEY=VALUE' strings, got "
                         f"{overrides!r}", "e.g. ['plate.mesh=[8,8]']")
    return Model.from_scene(load_scene_file(path_or_name, overrides))
