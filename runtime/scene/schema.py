"""Scenes: read, override, validate and write back the TOML scene files (docs/scenes.md).

A scene file is the public interface between a user and the runtime. This module
turns one into a validated, immutable :class:`Scene` (frozen dataclasses, tuples,
floats) or explains, in one line naming the dotted key, why it cannot::

    scene = load_scene_file("paper-4.1", overrides=["plate.mesh=[8,8]"])

Conventions:

- Dotted keys count list items from 0: ``load.0.value`` is the first ``[[load]]``.
- Selections (``at``, ``region``) are in reference coordinates of the plate,
  ``x ∈ [0, length]``, ``y ∈ [0, width]``, independent of ``plate.origin``.
  A coordinate is a number (a line) or ``[lo, hi]`` (a range); an absent
  coordinate means "any". ``region = "all"`` is represented by ``None``.
- Whether a selection matches mesh nodes is the mesh code's business, not this
  module's: here it only has to lie on the plate.
"""

from __future__ import annotations

import copy
import difflib
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from ..errors import SceneError
from ..generated import catalog
from .materials import MATERIALS, Material, OrthotropicMaterial, get_material

__all__ = [
    "ANALYSES",
    "CHOICE_DOCS",
    "COMPONENTS",
    "DEFAULT_GRAVITY",
    "EFFECTS",
    "ELECTRIC_LOADS",
    "FIX_PRESETS",
    "JOINT_KINDS",
    "KEY_DOCS",
    "Layer",
    "LOAD_KEYS",
    "MECHANICAL_COMPONENTS",
    "PROBE_QUANTITIES",
    "BoundaryCondition",
    "DampingSettings",
    "DynamicSettings",
    "HarmonicSettings",
    "Joint",
    "Load",
    "ModalSettings",
    "OutputSettings",
    "Plate",
    "Probe",
    "Scene",
    "Selection",
    "StaticSettings",
    "apply_overrides",
    "load_scene_dict",
    "load_scene_file",
    "packaged_scenes",
    "resolve_scene_path",
    "scene_to_dict",
    "set_key",
]

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"

ANALYSES = ("static", "dynamic", "modal", "harmonic")
#: the analyses linearised about a state (FORMULATION §16): they need the mass matrix
LINEARISED = ("modal", "harmonic")
#: effects of layered sections only (the B coupling of an asymmetric stack; FORMULATION §13)
LAMINATE_ONLY_EFFECTS = ("membrane_bending",)
#: the physical effects a scene may call for, in order (the generated catalog's list, with
#: the membrane–bending coupling after bending)
EFFECTS = tuple(e for name in catalog.PHYSICS
                for e in ((name, *LAMINATE_ONLY_EFFECTS) if name == "bending" else (name,)))
#: The 9 mechanical coordinates of a node: position r, slopes r_x and r_y.
MECHANICAL_COMPONENTS = ("ux", "uy", "uz", "rx_x", "rx_y", "rx_z", "ry_x", "ry_y", "ry_z")
#: Every name allowed in a ``fix`` list.
COMPONENTS = (*MECHANICAL_COMPONENTS, "phi")
#: The named ``fix`` presets and the components they may hold (what a support holds
#: node by node, e.g. a clamp's slope components on a line or at a point, is decided in
#: ``supports.held_coordinates``).
FIX_PRESETS: dict[str, tuple[str, ...]] = {
    "clamp": ("ux", "uy", "uz", "rx_x", "rx_y", "rx_z", "ry_x", "ry_y", "ry_z"),
    "pin": ("ux", "uy", "uz"),
    "all": MECHANICAL_COMPONENTS,
    "ground": ("phi",),
}
PROBE_QUANTITIES = ("ux", "uy", "uz", "phi")
DEFAULT_PROBE_QUANTITIES: tuple[str, ...] = ("ux", "uy", "uz")
JOINT_KINDS = ("spherical",)
#: Keys each load kind accepts (``kind`` included).
LOAD_KEYS: dict[str, tuple[str, ...]] = {
    "surface_charge": ("kind", "value", "amplitude", "frequency", "phase", "region", "layer",
                       "steps"),
    "edge_traction": ("kind", "at", "traction", "steps"),
    "edge_force": ("kind", "at", "force", "steps"),
    "point_force": ("kind", "at", "force", "steps"),
    "gravity": ("kind", "g", "steps"),
    "voltage": ("kind", "value", "amplitude", "frequency", "phase", "region", "layer",
                "steps"),
    "edge_moment": ("kind", "at", "moment", "axis", "steps"),
    "base_acceleration": ("kind", "direction", "value", "amplitude", "frequency", "phase",
                          "steps"),
}
ELECTRIC_LOADS = ("surface_charge", "voltage")
EDGE_LOADS = ("edge_traction", "edge_force", "edge_moment")
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)

TOP_KEYS = (
    "name", "description", "analysis", "effects", "material", "plate", "layer",
    "bc", "joint", "load", "probe", "static", "dynamic", "output",
    "modal", "harmonic", "damping", "electrode", "circuit",
)
ELECTRODE_KEYS = ("name", "faces", "region")
CIRCUIT_KEYS = ("kind", "between", "value", "amplitude", "frequency", "phase",
                "initial_voltage")
#: the circuit elements: a ground and a voltage source hold a conductor (against ground);
#: a resistor and a capacitor connect a conductor to ground or to another conductor
CIRCUIT_KINDS = ("ground", "voltage", "resistor", "capacitor")
#: the circuit elements that carry current through a branch (passive, several per conductor)
PASSIVE_CIRCUITS = ("resistor", "capacitor")
PLATE_KEYS = ("length", "width", "thickness", "mesh", "quadrature", "origin", "reference")
MATERIAL_KEYS = (
    "name", "young", "poisson", "density", "d31", "d32", "d33", "rel_permittivity",
    "coercive_field", "breakdown_field",
)
#: an orthotropic ply's material (``[[layer]]`` only)
ORTHOTROPIC_KEYS = (
    "name", "young1", "young2", "shear12", "poisson12", "density", "d31", "d32", "d33",
    "rel_permittivity", "mode", "pitch", "coercive_field", "breakdown_field",
)
LAYER_KEYS = ("name", "material", "thickness", "poling", "angle")
POLINGS = {"up": 1, "down": -1}
REFERENCES = ("mid", "bottom", "top")
#: relative tolerance of plate.thickness against the sum of the layers
THICKNESS_RTOL = 1e-9
BC_KEYS = ("at", "fix")
JOINT_KEYS = ("kind", "at", "position")
PROBE_KEYS = ("name", "at", "quantities")
STATIC_KEYS = ("steps", "tolerance", "max_iterations", "newton")
DYNAMIC_KEYS = ("t_end", "dt", "rho_inf", "output_every", "newton", "tolerance")
NEWTON_VARIANTS = ("modified", "full")
OUTPUT_KEYS = ("energy", "fields", "plots")
MODAL_KEYS = ("modes", "circuit", "about", "shift")
MODAL_CIRCUITS = ("short", "open", "both", "as-wired")
ABOUT_STATES = ("reference", "static")
HARMONIC_KEYS = ("frequencies", "about", "excite", "method")
#: how a harmonic analysis solves its frequencies (solvers/harmonic.py)
HARMONIC_METHODS = ("reduced", "direct")
DAMPING_KEYS = ("alpha", "beta")
QUADRATURE_RANGE = (2, 7)
MAX_ELEMENTS = 1_000_000  # 1000×1000: the element Jacobians alone already need ~18 GB
#: Relative tolerance (times the plate size) for selections and probes on the plate.
BOUNDS_RTOL = 1e-9
#: no SI input of a plate simulation is this large; beyond it, set-up products overflow
MAX_MAGNITUDE = 1e30
#: plate dimensions (m): element areas, h^3 and the like stay in the float range
PLATE_SIZE_RANGE = (1e-9, 1e6)

# ============================================================== key descriptions
#: The documentation of every scene key, in one place: ``docs/scenes.md`` is generated
#: from it (``python -m piezoancf.tools.scene_reference``) together with the key lists, choices
#: and defaults above and in the dataclasses below, and a test fails when a key the parser
#: accepts has no entry here. Keys of array items are written ``bc[].at``; load keys
#: ``load[].<key>`` (which kinds take a key: :data:`LOAD_KEYS`). Each entry is
#: ``(type, unit, description)``; the unit is "" for a dimensionless or non-numeric key.
KEY_DOCS: dict[str, tuple[str, str, str]] = {
    "name": ("string", "", "the scene's name: the default results folder is "
             "results/<name>/"),
    "description": ("string", "", "one line, shown by piezoancf list"),
    "analysis": ("string", "", "what to solve: an equilibrium (static), a motion in time "
                 "(dynamic), the vibration modes (modal) or the steady response to a "
                 "sinusoidal load (harmonic)"),
    "effects": ("array of strings", "", "the physical effects to simulate; inferred from "
                "the scene when absent (piezoancf explain says which and why)"),
    "material": ("table or string", "", "a packaged material by name, or a [material] "
                 "table of datasheet constants"),
    "material.name": ("string", "", "a label for the material"),
    "material.young": ("number", "Pa", "Young's modulus E (> 0)"),
    "material.poisson": ("number", "", "Poisson's ratio ν (-1 < ν < 0.5)"),
    "material.density": ("number", "kg/m^3", "mass density ρ (needed by dynamics and "
                         "gravity)"),
    "material.d31": ("number", "C/N", "piezoelectric strain constant: in-plane strain along "
                     "x per unit field along the normal"),
    "material.d32": ("number", "C/N", "the same along y"),
    "material.d33": ("number", "C/N", "thickness strain constant (written back, and used by "
                     "a d33-mode ply; a plate's d33 does not enter the thin-plate model, and "
                     "a run warns that it is unused)"),
    "material.coercive_field": ("number", "V/m", "the field against the poling that "
                                "depolarises the material: a run warns beyond it"),
    "material.breakdown_field": ("number", "V/m", "the dielectric strength: a run warns "
                                 "when a field exceeds it"),
    "material.rel_permittivity": ("number", "", "relative permittivity ε_r at constant "
                                  "stress; d31, d32 and rel_permittivity together make the "
                                  "material piezoelectric"),
    "plate.length": ("number", "m", "size along x"),
    "plate.width": ("number", "m", "size along y"),
    "plate.thickness": ("number", "m", "thickness h (smaller than length "
                        "and width)"),
    "plate.mesh": ("array of 2 integers", "", "elements along x and y, [nx, ny]"),
    "plate.quadrature": ("integer", "", "Gauss points per direction in each element"),
    "plate.origin": ("array of 3 numbers", "m", "where the corner (x, y) = (0, 0) sits; the "
                     "reference plane is z = origin[2]"),
    "plate.reference": ("string or number", "m", "where the reference surface (the plate's "
                        "kinematic surface, z = 0) lies in a [[layer]] stack: \"mid\", "
                        "\"bottom\", \"top\", or a height above the stack's bottom face"),
    "layer": ("array of tables", "", "a layered section, bottom to top (instead of "
              "[material]): each layer's material, thickness and, if piezoelectric, poling"),
    "layer[].name": ("string", "", "the layer's name (unique; default layer<i>): names its "
                     "potential difference phi:<name>"),
    "layer[].material": ("table or string", "", "a packaged material by name, or a table: "
                         "isotropic (the [material] keys) or orthotropic (young1, young2, "
                         "shear12, poisson12, density, d31, d32, rel_permittivity; mode, "
                         "d33, pitch for a d33-mode ply)"),
    "layer[].thickness": ("number", "m", "the layer's thickness (> 0)"),
    "layer[].poling": ("string", "", "a piezoelectric layer's poling direction"),
    "layer[].angle": ("number", "deg", "an orthotropic ply's fibre angle from x, "
                      "counter-clockwise"),
    "electrode": ("array of tables", "", "electrodes on faces of the stack; touching ones are "
                  "one conductor with one potential"),
    "electrode[].name": ("string", "", "the electrode's name (unique; a terminal's name in "
                         "summary.json)"),
    "electrode[].faces": ("array of integers", "", "the faces it covers: 0 = the bottom of the "
                          "stack … N = its top (a plate of one [material]: 0 and 1); a "
                          "conductive layer's two faces make one electrode"),
    "electrode[].region": ("\"all\" or selection", "", "where it covers the faces (elements "
                           "whose centre lies inside)"),
    "circuit": ("array of tables", "", "what holds each conductor's potential or connects "
                "it (resistors, capacitors); an electrode with no element floats (zero net "
                "charge)"),
    "circuit[].kind": ("string", "", "the circuit element"),
    "circuit[].between": ("array of strings", "", "one electrode, or an electrode and "
                          "\"ground\"; a voltage source, resistor or capacitor also two "
                          "electrodes [a, b] (a source: P_a = P_b + V)"),
    "circuit[].value": ("number", "V, Ω or F", "a voltage source's potential against ground "
                        "or against its second electrode (static runs grow it over the "
                        "load steps), a resistor's resistance "
                        "(Ω, > 0), a capacitor's capacitance (F, > 0)"),
    "circuit[].amplitude": ("number", "V", "a sine voltage source V(t) = amplitude sin(2π "
                            "frequency t + phase) (dynamic runs; instead of value)"),
    "circuit[].frequency": ("number", "Hz", "the sine source's frequency"),
    "circuit[].phase": ("number", "rad", "the sine source's phase (default 0)"),
    "circuit[].initial_voltage": ("number", "V", "a resistor's or capacitor's conductor "
                                  "potential at t = 0 of a dynamic run (a charged device; "
                                  "default 0: uncharged), elements to ground only"),
    "load[].layer": ("string", "", "the piezoelectric layer the charge or the electrodes "
                     "act on (needed when the stack has more than one)"),
    "bc[].at": ("selection", "", "the nodes held"),
    "bc[].fix": ("string or array of strings", "", "what is held there: a preset or a list "
                 "of nodal components"),
    "joint[].kind": ("string", "", "the joint"),
    "joint[].at": ("selection of one node", "", "the node held"),
    "joint[].position": ("array of 3 numbers", "m", "where the node is held"),
    "load[].kind": ("string", "", "the kind of load; the keys each kind takes are in "
                    "the table above"),
    "load[].value": ("number", "C/m^2, V or m/s^2", "a constant surface charge density, "
                     "voltage or base acceleration (exactly one of value and amplitude)"),
    "load[].direction": ("array of 3 numbers", "", "the base's direction of motion "
                         "(normalised)"),
    "load[].amplitude": ("number", "C/m^2, V or m/s^2", "amplitude of a sine in time (dynamic "
                         "analyses only)"),
    "load[].frequency": ("number", "Hz", "frequency of the sine (with amplitude)"),
    "load[].phase": ("number", "rad", "phase of the sine"),
    "load[].region": ("\"all\" or selection", "", "where the charge or the electrodes are "
                      "(elements inside the selection)"),
    "load[].steps": ("integer", "", "load increments of a static solve (the largest of "
                     "this and static.steps is used)"),
    "load[].at": ("selection", "", "an edge (edge loads) or one node (point_force)"),
    "load[].traction": ("array of 3 numbers", "Pa", "dead traction on the edge face; line "
                        "force = traction × thickness"),
    "load[].force": ("array of 3 numbers", "N", "dead force: the total over the edge "
                     "(edge_force) or at the node (point_force)"),
    "load[].g": ("array of 3 numbers", "m/s^2", "gravitational acceleration"),
    "load[].moment": ("number", "N m", "total bending moment over the edge"),
    "load[].axis": ("array of 3 numbers", "", "the moment's axis (normalised; right-hand "
                    "rule), along the edge or the normal"),
    "probe[].name": ("string", "", "the probe's name in summary.json (unique, "
                     "not \"t\")"),
    "probe[].at": ("{ x = number, y = number }", "m", "any point of the plate, reference "
                   "coordinates"),
    "probe[].quantities": ("array of strings", "", "what to report there"),
    "static.steps": ("integer", "", "load increments (each load grows linearly to its value)"),
    "static.tolerance": ("number", "", "Newton tolerance on the increments, per field in "
                         "its own scale"),
    "static.max_iterations": ("integer", "", "Newton iterations per load increment before "
                              "the increment is halved"),
    "static.newton": ("string", "", "full Newton refactorizes every iteration; modified "
                      "keeps or refreshes a factorization by measured cost"),
    "dynamic.t_end": ("number", "s", "end time"),
    "dynamic.dt": ("number", "s", "time step (<= t_end; the last step is shorter "
                   "when t_end is not a multiple of dt)"),
    "dynamic.rho_inf": ("number", "", "generalized-α spectral radius at infinity, in [0, 1] "
                        "(1: no numerical damping)"),
    "dynamic.output_every": ("integer", "", "record probes, energies and the result files' "
                             "steps every n-th step (and t = 0 and the last)"),
    "dynamic.newton": ("string", "", "as static.newton"),
    "dynamic.tolerance": ("number", "", "as static.tolerance, for each time step's Newton "
                          "solve"),
    "output.energy": ("boolean", "", "report the energies (kinetic, gravity, elastic, "
                      "electric, total) in summary.json and energy.png"),
    "output.fields": ("boolean", "", "write results.xdmf and results.h5 (every step)"),
    "output.plots": ("boolean", "", "write the PNG figures"),
    "modal.modes": ("integer", "", "how many modes to compute, the lowest (or those "
                    "nearest modal.shift)"),
    "modal.circuit": ("string", "", "the electric condition of the modes"),
    "modal.about": ("string", "", "the state the analysis is linearised about"),
    "modal.shift": ("number", "Hz", "look for the modes nearest this frequency (default: "
                    "the lowest modes)"),
    "harmonic.frequencies": ("array of numbers or table", "Hz", "the frequencies: a list, "
                             "or { start, stop, count } evenly spaced, both ends included"),
    "harmonic.about": ("string", "", "as modal.about"),
    "harmonic.excite": ("array of integers and strings", "", "the loads (indices into "
                        "[[load]]) and voltage sources (\"circuit.j\") that drive the "
                        "response with their value as amplitude; default all. With about = "
                        "\"static\" the others make the static state"),
    "harmonic.method": ("string", "", "how the frequencies are solved (default "
                        "\"reduced\")"),
    "damping.alpha": ("number", "1/s", "mass-proportional Rayleigh coefficient α (C = α M + "
                      "β K0)"),
    "damping.beta": ("number", "s", "stiffness-proportional Rayleigh coefficient β (K0: the "
                     "mechanical stiffness at the reference, potentials grounded)"),
}
#: One line per allowed value of the keys with a fixed set of choices.
CHOICE_DOCS: dict[str, dict[str, str]] = {
    "analysis": {"static": "equilibrium under the loads, in load increments",
                 "dynamic": "motion from rest in the reference state, generalized-α "
                            "(Rayleigh damping with [damping])",
                 "modal": "natural frequencies, mode shapes and coupling factors, "
                          "linearised about a state ([modal])",
                 "harmonic": "steady response to the loads as sinusoidal amplitudes, "
                             "linearised about a state ([harmonic], [damping])"},
    "modal.circuit": {"short": "every potential held at 0 (electrodes shorted): the "
                               "resonances",
                      "open": "the potentials free as the scene has them (no charge "
                              "flows; with [[electrode]]s: floating conductors at zero "
                              "charge, held ones held, the scene's wiring): the "
                              "antiresonances",
                      "both": "short and open, and the coupling factor k_eff of each mode",
                      "as-wired": "the scene's own circuit: grounds, sources, capacitors "
                                  "and floating electrodes as wired (real modes; refused with "
                                  "a resistor, whose modes are complex: see harmonic)"},
    "harmonic.method": {"reduced": "each frequency solved in the span of the solutions "
                                   "found so far, kept when its backward error is ≤ "
                                   "1e-12; factorized (and added to the span) where not",
                        "direct": "one complex factorization per frequency"},
    "about": {"reference": "the unloaded reference state",
              "static": "the static solution of the scene's static loads (prestress, "
                        "large deformation)"},
    "fix": {"clamp": "position and orientation (the strain at the support stays free)",
            "pin": "position only",
            "all": "all 9 mechanical coordinates (position, both slopes: the strain too)",
            "ground": "the potential difference, φ = 0"},
    "joint.kind": {"spherical": "the node's position held by a Lagrange multiplier, its "
                                "slopes free"},
    "load.kind": {
        "surface_charge": "free charge density on the top electrode surface (minus it on "
                          "the bottom)",
        "edge_traction": "dead traction on an edge face",
        "edge_force": "a dead force spread uniformly along an edge",
        "point_force": "a dead force at one node",
        "gravity": "body force ρ g over the plate",
        "voltage": "electrodes on top and bottom over the region, held at a potential "
                   "difference",
        "base_acceleration": "the supports accelerate along direction; the results are the "
                             "motion relative to them",
        "edge_moment": "a conservative bending moment on an edge (follows the edge's "
                       "rotation, exact past half a turn)"},
    "probe.quantities": {"ux": "displacement along x", "uy": "displacement along y",
                         "uz": "displacement along z",
                         "phi": "potential difference top − bottom, V (of the only "
                                "piezoelectric layer; a stack's layers: phi:<layer>)"},
    "circuit.kind": {"ground": "the conductor at 0 V",
                     "voltage": "the conductor at value V (or a sine) against ground, or "
                                "against the second electrode of between",
                     "resistor": "value Ω between its ends: a short in statics, current "
                                 "(V/R) in dynamic and harmonic runs",
                     "capacitor": "value F between its ends (charge C V; uncharged at the "
                                  "start)"},
    "layer.poling": {"up": "poled along +n (the reference normal)",
                     "down": "poled along −n"},
    "plate.reference": {"mid": "the middle of the stack (default)",
                        "bottom": "the stack's bottom face", "top": "the stack's top face"},
    "newton": {"full": "a fresh factorization every iteration",
               "modified": "keeps or refreshes a factorization by measured cost"},
}

Vec3 = tuple[float, float, float]
Coord = float | tuple[float, float]


# =========================================================================== model
@dataclass(frozen=True)
class Selection:
    """Nodes selected by reference coordinates; ``None`` means any value of that coordinate.

    ``x``/``y`` are a number (the line x = value) or a ``(lo, hi)`` range.
    """

    x: Coord | None = None
    y: Coord | None = None

    def __post_init__(self) -> None:
        if self.x is None and self.y is None:
            raise SceneError("at", "a selection needs x, y or both", "{ x = ... }, { y = ... }")

    @property
    def is_node(self) -> bool:
        """Both coordinates given as single numbers: one node."""
        return _is_scalar(self.x) and _is_scalar(self.y)

    @property
    def is_edge(self) -> bool:
        """Exactly one coordinate given, as a single number: a whole line across the plate."""
        return (self.x is None) != (self.y is None) and _is_scalar(
            self.x if self.x is not None else self.y
        )


@dataclass(frozen=True)
class Plate:
    """The reference rectangle: ``length`` along x, ``width`` along y, ``thickness`` (m)."""

    length: float
    width: float
    thickness: float
    mesh: tuple[int, int]
    quadrature: int = 5
    origin: Vec3 = (0.0, 0.0, 0.0)
    #: where the reference surface lies in a layer stack: "mid", "bottom", "top" or a height
    #: (m) above the stack's bottom face
    reference: str | float = "mid"

    @property
    def element_size(self) -> tuple[float, float]:
        """``(length / mesh[0], width / mesh[1])``."""
        return (self.length / self.mesh[0], self.width / self.mesh[1])


@dataclass(frozen=True)
class Layer:
    """One ply of a stack, bottom to top: ``poling`` +1 (up, along +n), −1 (down) or None
    (an elastic layer); ``angle`` the fibre angle in degrees (orthotropic plies)."""

    name: str
    material: Material | OrthotropicMaterial
    thickness: float
    poling: int | None = None
    angle: float | None = None

    @property
    def is_piezoelectric(self) -> bool:
        return self.material.is_piezoelectric


@dataclass(frozen=True)
class BoundaryCondition:
    """``fix`` is ``"clamp"``, ``"pin"``, ``"all"``, ``"ground"`` or a tuple of component
    names (what each holds: :mod:`piezoancf.fem.supports`)."""

    at: Selection
    fix: str | tuple[str, ...]

    @property
    def components(self) -> tuple[str, ...]:
        """The fixed components (presets expanded), in the order of :data:`COMPONENTS`."""
        names = FIX_PRESETS[self.fix] if isinstance(self.fix, str) else self.fix
        return tuple(c for c in COMPONENTS if c in names) + \
            tuple(c for c in names if c.startswith("phi:"))

    def holds_potential(self, layer: str = "") -> bool:
        """Whether it holds the potential difference of ``layer`` ("": a single-layer
        plate's; "phi" holds every layer's)."""
        names = self.components
        return "phi" in names or (bool(layer) and f"phi:{layer}" in names)

    @property
    def mechanical_fix(self) -> str | tuple[str, ...]:
        """``fix`` without the layers' potentials ("phi:<layer>"), which the supports
        module does not know (a preset as it is)."""
        return self.fix if isinstance(self.fix, str) else \
            tuple(c for c in self.fix if not c.startswith("phi:"))

    @property
    def holds_any_potential(self) -> bool:
        return any(c == "phi" or c.startswith("phi:") for c in self.components)


@dataclass(frozen=True)
class Joint:
    """A joint; ``"spherical"``: the node's position held at ``position`` by a multiplier.

    ``position`` ``None`` means the node's reference position (origin included).
    """

    kind: str
    at: Selection
    position: Vec3 | None = None


@dataclass(frozen=True)
class Load:
    """One ``[[load]]``; only the fields of its kind (see :data:`LOAD_KEYS`) are set.

    Time-varying sine (``surface_charge``, ``voltage``):
    ``amplitude · sin(2π frequency t + phase)``; ``phase`` is filled with 0.0 when
    absent. ``gravity``'s ``g`` is filled with :data:`DEFAULT_GRAVITY`; an
    ``edge_moment``'s ``axis`` is normalised. ``region`` ``None`` means all.
    """

    kind: str
    value: float | None = None
    region: Selection | None = None
    steps: int | None = None
    at: Selection | None = None
    traction: Vec3 | None = None
    force: Vec3 | None = None
    g: Vec3 | None = None
    amplitude: float | None = None
    frequency: float | None = None
    phase: float | None = None
    moment: float | None = None
    axis: Vec3 | None = None
    layer: str | None = None  # an electric load's piezoelectric layer (stacks)
    direction: Vec3 | None = None  # a base acceleration's (unit) direction

    @property
    def is_electric(self) -> bool:
        return self.kind in ELECTRIC_LOADS

    @property
    def is_time_varying(self) -> bool:
        return self.amplitude is not None


@dataclass(frozen=True)
class Electrode:
    """An electrode on ``faces`` of the stack (0 = bottom … N = top) over ``region``
    (None: the whole face); touching electrodes are one conductor."""

    name: str
    faces: tuple[int, ...]
    region: Selection | None = None


@dataclass(frozen=True)
class Circuit:
    """A circuit element ``between`` an electrode and ground (or two electrodes, all but
    ``ground``): ``ground`` (P = 0), a ``voltage`` source (P = value, V, or a sine of
    ``amplitude``, ``frequency``, ``phase``; between electrodes a and b, P_a = P_b + V), a
    ``resistor`` (value Ω) or a ``capacitor`` (value F). ``initial_voltage``: a passive
    element's conductor potential at t = 0."""

    kind: str
    between: tuple[str, ...]
    value: float | None = None
    amplitude: float | None = None
    frequency: float | None = None
    phase: float | None = None
    initial_voltage: float | None = None

    @property
    def is_passive(self) -> bool:
        return self.kind in PASSIVE_CIRCUITS

    def voltage(self, t: float | None) -> float:
        """A source's voltage at time ``t`` (a sine's is 0 when ``t`` is None: statics)."""
        if self.amplitude is None:
            return float(self.value or 0.0)
        if t is None:
            return 0.0
        return self.amplitude * math.sin(2.0 * math.pi * (self.frequency or 0.0) * t +
                                         (self.phase or 0.0))


@dataclass(frozen=True)
class Probe:
    """A named point ``at = (x, y)`` (reference coordinates) and what to report there."""

    name: str
    at: tuple[float, float]
    quantities: tuple[str, ...] = DEFAULT_PROBE_QUANTITIES


@dataclass(frozen=True)
class StaticSettings:
    steps: int = 1
    tolerance: float = 1e-10
    max_iterations: int = 30
    newton: str = "full"  # "modified": keep or refresh the factorization by cost


@dataclass(frozen=True)
class DynamicSettings:
    t_end: float
    dt: float
    rho_inf: float = 0.8
    output_every: int = 1
    newton: str = "modified"  # "modified": keep or refresh the factorization by cost
    tolerance: float = 1e-10  # Newton's, on the increments per field in its own scale

    @property
    def n_steps(self) -> int:
        """Steps of the grid: ``dt`` each, the last one shorter when ``t_end`` is not a
        multiple of ``dt`` (so the run ends exactly at ``t_end``)."""
        return max(1, math.ceil(self.t_end / self.dt * (1.0 - 1e-9)))

    def step_time(self, k: int) -> float:
        """The time at the end of step ``k`` (``k dt``; ``t_end`` for the last step)."""
        return self.t_end if k >= self.n_steps else k * self.dt


@dataclass(frozen=True)
class OutputSettings:
    energy: bool = False
    fields: bool = True
    plots: bool = True


@dataclass(frozen=True)
class ModalSettings:
    """``[modal]``: how many modes, in which electric condition, about which state;
    ``shift`` (Hz) ``None``: the lowest modes."""

    modes: int = 6
    circuit: str = "both"
    about: str = "reference"
    shift: float | None = None


@dataclass(frozen=True)
class HarmonicSettings:
    """``[harmonic]``: the frequencies (Hz), the state, the exciting loads (``None``: all)."""

    frequencies: tuple[float, ...]
    about: str = "reference"
    #: load indices and "circuit.j" of voltage sources (None: all of both)
    excite: tuple[int | str, ...] | None = None
    method: str = "reduced"


@dataclass(frozen=True)
class DampingSettings:
    """``[damping]``: Rayleigh ``C = alpha M + beta K0`` (FORMULATION §15)."""

    alpha: float = 0.0
    beta: float = 0.0


@dataclass(frozen=True)
class Scene:
    """A validated scene. ``source`` (file path or ``"<dict>"``) is not part of equality."""

    name: str
    description: str
    analysis: str
    effects: tuple[str, ...] | None
    material: Material | None  # None when the plate is a [[layer]] stack
    plate: Plate
    layers: tuple[Layer, ...] = ()
    bcs: tuple[BoundaryCondition, ...] = ()
    joints: tuple[Joint, ...] = ()
    loads: tuple[Load, ...] = ()
    probes: tuple[Probe, ...] = ()
    static: StaticSettings = field(default_factory=StaticSettings)
    dynamic: DynamicSettings | None = None
    output: OutputSettings = field(default_factory=OutputSettings)
    modal: ModalSettings | None = None
    harmonic: HarmonicSettings | None = None
    damping: DampingSettings | None = None
    electrodes: tuple[Electrode, ...] = ()
    circuits: tuple[Circuit, ...] = ()
    source: str = field(default="<dict>", compare=False)

    @property
    def is_piezoelectric(self) -> bool:
        """The plate has a potential field: a piezoelectric material or layer."""
        return bool(potential_layers(self.material, self.layers))

    @property
    def piezo_layers(self) -> tuple[str, ...]:
        """The names of the piezoelectric layers of a stack, bottom to top (() without
        [[layer]])."""
        return tuple(layer.name for layer in self.layers if layer.is_piezoelectric)

    @property
    def voltage_sources(self) -> tuple[str, ...]:
        """The voltage sources' load-scale keys ("circuit.j"), which excite a harmonic
        analysis like loads."""
        return tuple(f"circuit.{j}" for j, c in enumerate(self.circuits) if c.kind == "voltage")


def potential_layers(material: Material | None, layers: Sequence[Layer]) -> tuple[str, ...]:
    """The potential fields a plate has: ("",) for one piezoelectric [material], the
    piezoelectric layers' names for a stack, () for an elastic plate."""
    if layers:
        return tuple(layer.name for layer in layers if layer.is_piezoelectric)
    return ("",) if material is not None and material.is_piezoelectric else ()


def phi_components(layers: tuple[str, ...]) -> tuple[str, ...]:
    """The names that hold or report a potential difference: "phi" (every layer's, or the
    only one's) and "phi:<layer>" per piezoelectric layer of a stack."""
    if not layers:
        return ()
    return ("phi", *(f"phi:{name}" for name in layers if name))


# ================================================================ value checkers
def _is_scalar(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _leaf(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def _a(word: str) -> str:
    return ("an " if word[:1] in "aeiou" else "a ") + word


def _join(prefix: str, name: str | int) -> str:
    return f"{prefix}.{name}" if prefix else str(name)


def _show(value: Any) -> str:
    """A value as TOML-ish text, for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, Mapping):
        inner = ", ".join(f"{k} = {_show(v)}" for k, v in value.items())
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    return repr(value)


def _describe(value: Any) -> str:
    kind = {
        bool: "boolean", str: "string", int: "integer", float: "float",
        dict: "table", list: "array", tuple: "array",
    }.get(type(value), type(value).__name__)
    return f"{kind} {_show(value)}"


def _suggest(name: str, allowed: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(allowed), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _table(value: Any, key: str, what: str = "a table") -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise SceneError(key, f"expected {what}, got {_describe(value)}", what)
    return dict(value)


def _array_of_tables(value: Any, key: str) -> list[dict[str, Any]]:
    if isinstance(value, Mapping) or not isinstance(value, (list, tuple)):
        raise SceneError(key, f"expected an array of tables ([[{key}]]), got {_describe(value)}",
                         f"one [[{key}]] section per item")
    return [_table(item, _join(key, i)) for i, item in enumerate(value)]


def _check_keys(table: Mapping[str, Any], allowed: Sequence[str], prefix: str) -> None:
    for name in table:
        if name not in allowed:
            raise SceneError(_join(prefix, str(name)),
                             f"unknown key {str(name)!r}{_suggest(str(name), allowed)}",
                             ", ".join(allowed))


def _require(table: Mapping[str, Any], name: str, prefix: str, allowed: str) -> Any:
    if name not in table:
        raise SceneError(_join(prefix, name), "missing (required)", allowed)
    return table[name]


def _float(value: Any, key: str, allowed: str = "a finite number") -> float:
    if not _is_scalar(value):
        raise SceneError(key, f"expected a number, got {_describe(value)}", allowed)
    try:
        result = float(value)
    except OverflowError:  # an integer beyond the float range
        result = math.inf
    if not math.isfinite(result):
        raise SceneError(key, f"{_leaf(key)} = {_show(value)} is not finite", allowed)
    if abs(result) > MAX_MAGNITUDE:
        raise SceneError(key, f"{_leaf(key)} = {_show(value)} is too large (products of such "
                         "numbers overflow)", f"{allowed}, |value| <= {MAX_MAGNITUDE:g}")
    return result


def _positive(value: Any, key: str, unit: str = "") -> float:
    allowed = f"a number > 0{(' ' + unit) if unit else ''}"
    result = _float(value, key, allowed)
    if not result > 0.0:
        raise SceneError(key, f"{_leaf(key)} = {_show(value)} is not positive", allowed)
    return result


def _int(value: Any, key: str, lo: int = 1, hi: int | None = None) -> int:
    allowed = f"an integer >= {lo}" if hi is None else f"an integer in {lo}..{hi}"
    if isinstance(value, bool) or not isinstance(value, int):
        raise SceneError(key, f"expected an integer, got {_describe(value)}", allowed)
    if value < lo or (hi is not None and value > hi):
        raise SceneError(key, f"{_leaf(key)} = {value} is out of range", allowed)
    return int(value)


def _bool(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise SceneError(key, f"expected a boolean, got {_describe(value)}", "true or false")
    return value


def _str(value: Any, key: str, allowed: str = "a string") -> str:
    if not isinstance(value, str):
        raise SceneError(key, f"expected a string, got {_describe(value)}", allowed)
    return value


def _choice(value: Any, key: str, choices: Sequence[str], what: str) -> str:
    allowed = ", ".join(repr(c) for c in choices)
    text = _str(value, key, allowed)
    if text not in choices:
        raise SceneError(key, f"unknown {what} {text!r}{_suggest(text, choices)}", allowed)
    return text


def _vec3(value: Any, key: str, allowed: str = "an array of 3 numbers") -> Vec3:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 3
        or not all(map(_is_scalar, value))
    ):
        raise SceneError(key, f"expected 3 numbers, got {_describe(value)}", allowed)
    x, y, z = (_float(v, key, allowed) for v in value)
    return (x, y, z)


# ================================================================ section parsers
def _coordinate(value: Any, key: str, size: float, axis: str) -> Coord:
    tol = BOUNDS_RTOL * size
    span = f"{axis} in [0, {size:g}]"
    allowed = f"a number or [lo, hi] with {span} (reference coordinates)"
    if _is_scalar(value):
        c = _float(value, key, allowed)
        if not -tol <= c <= size + tol:
            raise SceneError(key, f"{axis} = {_show(value)} is outside the plate", allowed)
        return c
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(map(_is_scalar, value)):
        lo, hi = (_float(v, key, allowed) for v in value)
        if lo > hi:
            raise SceneError(key, f"range {_show(value)} has lo > hi", allowed)
        if lo < -tol or hi > size + tol:
            raise SceneError(key, f"range {axis} = {_show(value)} reaches outside the plate",
                             allowed)
        return (lo, hi)
    raise SceneError(key, f"expected a number or [lo, hi], got {_describe(value)}", allowed)


def _selection(value: Any, key: str, plate: Plate) -> Selection:
    allowed = "{ x = ... }, { y = ... } or { x = ..., y = ... }; numbers or [lo, hi] ranges"
    table = _table(value, key, "a selection table such as { x = 0.0 }")
    _check_keys(table, ("x", "y"), key)
    if not table:
        raise SceneError(key, "empty selection", allowed)
    x = _coordinate(table["x"], f"{key}.x", plate.length, "x") if "x" in table else None
    y = _coordinate(table["y"], f"{key}.y", plate.width, "y") if "y" in table else None
    return Selection(x=x, y=y)


def _region(value: Any, key: str, plate: Plate) -> Selection | None:
    if value == "all":
        return None
    if isinstance(value, str):
        raise SceneError(key, f"unknown region {value!r}",
                         '"all" or a selection such as { x = [0.0, 0.05] }')
    return _selection(value, key, plate)


def _material(value: Any, key: str) -> Material:
    """The plate's [material]: isotropic (an orthotropic ply needs a [[layer]] stack)."""
    found = _any_material(value, key)
    if not isinstance(found, Material):
        raise SceneError(key, f"{found.name!r} is an orthotropic ply: it needs a [[layer]] "
                         "stack (with its fibre angle)",
                         "an isotropic material here, or [[layer]] material = "
                         f"{found.name!r}")
    return found


def _any_material(value: Any, key: str) -> Material | OrthotropicMaterial:
    if isinstance(value, str):
        return get_material(value, key)
    table = _table(value, key, 'a [material] table or a packaged name such as "pvdf"')
    if any(k in table for k in ("young1", "young2", "shear12", "poisson12")):
        _check_keys(table, ORTHOTROPIC_KEYS, key)
        for name in ("young1", "young2", "shear12", "poisson12"):
            _require(table, name, key, "a finite number")
        for name, v in table.items():
            if name not in ("name", "mode") and _is_scalar(v):
                _float(v, f"{key}.{name}")
        return _keyed(key, lambda: OrthotropicMaterial(**table))
    _check_keys(table, MATERIAL_KEYS, key)
    for name in ("young", "poisson"):
        _require(table, name, key, "a finite number")
    for name, v in table.items():
        if name != "name" and _is_scalar(v):
            _float(v, f"{key}.{name}")  # finite and not absurdly large (the rest: Material)
    return _keyed(key, lambda: Material(**table))


def _keyed(key: str, make: Any) -> Any:
    """``make()``, with a material's own "material.<name>" error keys put under ``key``."""
    try:
        return make()
    except SceneError as exc:
        if key == "material" or not exc.key.startswith("material"):
            raise
        raise SceneError(key + exc.key[len("material"):], exc.message, exc.allowed) from None


def _plate(value: Any, stack: float | None = None) -> Plate:
    """The [plate] table; ``stack``: the sum of the [[layer]] thicknesses, if any."""
    key = "plate"
    table = _table(value, key, "a [plate] table")
    _check_keys(table, PLATE_KEYS, key)
    length = _positive(_require(table, "length", key, "a number > 0 m"), "plate.length", "m")
    width = _positive(_require(table, "width", key, "a number > 0 m"), "plate.width", "m")
    if stack is None:
        thickness = _positive(_require(table, "thickness", key, "a number > 0 m"),
                              "plate.thickness", "m")
        if "reference" in table:
            raise SceneError("plate.reference", "a reference surface needs a [[layer]] "
                             "stack (a plate of one [material] is its own mid-surface)",
                             "no plate.reference, or [[layer]] tables")
    else:
        thickness = stack
        if "thickness" in table:
            given = _positive(table["thickness"], "plate.thickness", "m")
            if abs(given - stack) > THICKNESS_RTOL * stack:
                raise SceneError("plate.thickness", f"thickness = {_show(table['thickness'])} "
                                 f"m disagrees with the sum of the layers, {stack:.6g} m",
                                 f"{stack:.6g} m, or no plate.thickness (the layers' sum)")
    lo, hi = PLATE_SIZE_RANGE
    # a stack's thickness is the sum of its layers: its errors name the stack
    thickness_key, shown = ("plate.thickness", _show(table["thickness"])) if stack is None \
        else ("layer", f"{thickness:.6g} (the sum of the layers)")
    for name, v in (("length", length), ("width", width), ("thickness", thickness)):
        if not lo <= v <= hi:
            what = shown if name == "thickness" else _show(table[name])
            raise SceneError(thickness_key if name == "thickness" else f"plate.{name}",
                             f"{name} = {what} m is out of range",
                             f"{lo:g} m <= {name} <= {hi:g} m")
    if thickness >= min(length, width):
        raise SceneError(thickness_key, f"thickness = {shown} m is not "
                         f"smaller than the plate's length ({_show(table['length'])} m) and "
                         f"width ({_show(table['width'])} m): not a thin plate",
                         "thickness < min(length, width) (the Kirchhoff-Love plate needs "
                         "thickness << length)")
    mesh_allowed = "two positive integers [nx, ny] (elements along x, y)"
    mesh_raw = _require(table, "mesh", key, mesh_allowed)
    if (
        not isinstance(mesh_raw, (list, tuple))
        or len(mesh_raw) != 2
        or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in mesh_raw)
    ):
        raise SceneError("plate.mesh", f"mesh = {_show(mesh_raw)} is not two positive integers",
                         mesh_allowed)
    mesh = (int(mesh_raw[0]), int(mesh_raw[1]))
    if mesh[0] * mesh[1] > MAX_ELEMENTS:
        raise SceneError("plate.mesh", f"mesh = {_show(mesh_raw)} has {mesh[0] * mesh[1]} "
                         "elements, more than piezoancf accepts",
                         f"at most {MAX_ELEMENTS} elements (e.g. [1000, 1000])")
    quadrature = _int(table.get("quadrature", 5), "plate.quadrature", *QUADRATURE_RANGE)
    origin = _vec3(table.get("origin", (0.0, 0.0, 0.0)), "plate.origin")
    reference = _reference(table.get("reference", "mid"), thickness)
    return Plate(length=length, width=width, thickness=thickness, mesh=mesh,
                 quadrature=quadrature, origin=origin, reference=reference)


def _reference(value: Any, thickness: float) -> str | float:
    allowed = '"mid", "bottom", "top", or a height in [0, H] m above the stack\'s bottom face'
    if isinstance(value, str):
        return _choice(value, "plate.reference", REFERENCES, "reference surface")
    z = _float(value, "plate.reference", allowed)
    if not -BOUNDS_RTOL * thickness <= z <= thickness * (1 + BOUNDS_RTOL):
        raise SceneError("plate.reference", f"reference = {_show(value)} m lies outside the "
                         f"stack (H = {thickness:.6g} m)", allowed)
    return z


def _layers(value: Any) -> tuple[Layer, ...]:
    """The [[layer]] stack, bottom to top."""
    tables = _array_of_tables(value, "layer")
    if not tables:
        raise SceneError("layer", "an empty stack", "one [[layer]] table per layer, bottom "
                         "to top")
    layers: list[Layer] = []
    seen: dict[str, int] = {}
    for i, table in enumerate(tables):
        key = _join("layer", i)
        _check_keys(table, LAYER_KEYS, key)
        name = _str(table.get("name", f"layer{i}"), f"{key}.name", "a non-empty string")
        if not name.strip() or any(c in name for c in ":/\\ "):
            raise SceneError(f"{key}.name", f"{name!r} cannot name a layer",
                             "a non-empty string without spaces, ':', '/' or '\\'")
        if name in seen:
            raise SceneError(f"{key}.name", f"duplicate layer name {name!r} (also "
                             f"layer.{seen[name]}.name)", "unique layer names")
        seen[name] = i
        material = _any_material(_require(table, "material", key, "a packaged name or a "
                                          "material table"), f"{key}.material")
        h = _positive(_require(table, "thickness", key, "a number > 0 m"), f"{key}.thickness",
                      "m")
        poling: int | None = None
        if "poling" in table:
            if not material.is_piezoelectric:
                raise SceneError(f"{key}.poling", f"layer {name!r} is elastic "
                                 f"({material.name!r} has no d31, rel_permittivity): it has "
                                 "no poling", "no poling key on an elastic layer")
            poling = POLINGS[_choice(table["poling"], f"{key}.poling", tuple(POLINGS),
                                     "poling")]
        elif material.is_piezoelectric:
            poling = POLINGS["up"]
        angle: float | None = None
        if "angle" in table:
            if not isinstance(material, OrthotropicMaterial):
                raise SceneError(f"{key}.angle", f"layer {name!r} is isotropic: a ply angle "
                                 "changes nothing", "angle only on an orthotropic ply "
                                 "(young1, young2, shear12, poisson12)")
            angle = _float(table["angle"], f"{key}.angle", "a number (degrees)")
        layers.append(Layer(name=name, material=material, thickness=h, poling=poling,
                            angle=angle))
    return tuple(layers)


@dataclass(frozen=True)
class _Body:
    """What the [[bc]], [[load]] and [[probe]] loaders need to know of the plate's
    materials: its potential fields (``potential_layers``), whether every material has a
    density, and how to name the plate in a message."""

    potentials: tuple[str, ...]
    has_density: bool
    what: str
    density_key: str  # the key a missing density is reported under

    @classmethod
    def of(cls, material: Material | None, layers: tuple[Layer, ...]) -> _Body:
        if layers:
            return cls(potential_layers(None, layers),
                       all(layer.material.density is not None for layer in layers),
                       "the layer stack (no piezoelectric layer)", "layer")
        assert material is not None
        return cls(potential_layers(material, ()), material.density is not None,
                   f"material {material.name!r} (not piezoelectric)", "material.density")

    def layer(self, value: Any, key: str, kind: str) -> str | None:
        """The piezoelectric layer an electric load names (``layer`` key), checked."""
        named = tuple(n for n in self.potentials if n)
        if value is None:
            if len(named) > 1:
                raise SceneError(key, f"missing: the stack has {len(named)} piezoelectric "
                                 f"layers, so {_a(kind)} load must name one",
                                 ", ".join(named))
            return None
        name = _str(value, key)
        if not named:
            raise SceneError(key, "layer names a layer of a [[layer]] stack; this plate has "
                             "no stack", "no layer key (the plate's one potential)")
        if name not in named:
            raise SceneError(key, f"{name!r} is not a piezoelectric layer" +
                             _suggest(name, named), ", ".join(named))
        return name


def _bc(value: dict[str, Any], key: str, plate: Plate, body: _Body) -> BoundaryCondition:
    _check_keys(value, BC_KEYS, key)
    allowed_components = (*COMPONENTS, *phi_components(body.potentials)[1:])
    fix_allowed = ('"clamp", "pin", "all", "ground" or a list of components from: '
                   + ", ".join(allowed_components))
    at = _selection(_require(value, "at", key, "a selection such as { x = 0.0 }"),
                    f"{key}.at", plate)
    raw = _require(value, "fix", key, fix_allowed)
    fix: str | tuple[str, ...]
    fkey = f"{key}.fix"
    if isinstance(raw, str):
        fix = _choice(raw, fkey, tuple(FIX_PRESETS), "fix preset")
    elif isinstance(raw, (list, tuple)):
        if not raw:
            raise SceneError(fkey, "empty list of components", fix_allowed)
        names = [_choice(c, fkey, allowed_components, "component") for c in raw]
        duplicates = sorted({c for c in names if names.count(c) > 1})
        if duplicates:
            raise SceneError(fkey, f"duplicate component {duplicates[0]!r}", fix_allowed)
        fix = tuple(names)
    else:
        raise SceneError(fkey, f"expected a string or a list, got {_describe(raw)}", fix_allowed)
    bc = BoundaryCondition(at=at, fix=fix)
    if bc.holds_any_potential and not body.potentials:
        raise SceneError(fkey, f"fix = {_show(raw)} fixes the potential but {body.what} has "
                         "none",
                         "mechanical components only, or a material with d31, d32, "
                         "rel_permittivity")
    return bc


def _joint(value: dict[str, Any], key: str, plate: Plate) -> Joint:
    _check_keys(value, JOINT_KEYS, key)
    kind = _choice(_require(value, "kind", key, ", ".join(JOINT_KINDS)), f"{key}.kind",
                   JOINT_KINDS, "joint kind")
    at = _selection(_require(value, "at", key, "one node, { x = ..., y = ... }"),
                    f"{key}.at", plate)
    if not at.is_node:
        raise SceneError(f"{key}.at", f"{_a(kind)} joint needs one node, got "
                         f"{_show(value['at'])}", "{ x = number, y = number }")
    position = _vec3(value["position"], f"{key}.position") if "position" in value else None
    return Joint(kind=kind, at=at, position=position)


def _edge(at: Selection, raw: Any, key: str, kind: str, plate: Plate) -> None:
    allowed = (f"an edge of the plate: {{ x = 0.0 }}, {{ x = {plate.length:g} }}, "
               f"{{ y = 0.0 }} or {{ y = {plate.width:g} }}")
    if not at.is_edge:
        raise SceneError(key, f"{_a(kind)} load needs an edge (exactly one of x, y, as a "
                         f"single number), got {_show(raw)}", allowed)
    coord, size = (at.x, plate.length) if at.x is not None else (at.y, plate.width)
    assert isinstance(coord, float)
    tol = BOUNDS_RTOL * size
    if not (abs(coord) <= tol or abs(coord - size) <= tol):
        raise SceneError(key, f"{_show(raw)} is a line inside the plate, not an edge", allowed)


def _load(value: dict[str, Any], key: str, plate: Plate, body: _Body,
          analysis: str) -> Load:
    kinds = ", ".join(LOAD_KEYS)
    kind = _choice(_require(value, "kind", key, kinds), f"{key}.kind", tuple(LOAD_KEYS),
                   "load kind")
    allowed_keys = LOAD_KEYS[kind]
    for name in value:
        if name not in allowed_keys:
            known = any(name in keys for keys in LOAD_KEYS.values())
            what = (f"key {name!r} does not apply to {_a(kind)} load" if known
                    else f"unknown key {name!r}")
            raise SceneError(_join(key, name), what + _suggest(name, allowed_keys),
                             f"for kind = {kind!r}: " + ", ".join(allowed_keys))
    kw: dict[str, Any] = {"kind": kind}

    def get(name: str, needed: str) -> Any:
        return _require(value, name, key, needed)

    if "steps" in value:
        kw["steps"] = _int(value["steps"], f"{key}.steps", 1)

    if kind in ELECTRIC_LOADS:
        unit = "C/m^2" if kind == "surface_charge" else "V"
        if not body.potentials:
            raise SceneError(f"{key}.kind", f"{_a(kind)} load needs a piezoelectric material; "
                             f"{body.what} has no d31, d32, rel_permittivity",
                             "mechanical loads only, or a piezoelectric material")
        kw["layer"] = body.layer(value.get("layer"), f"{key}.layer", kind)
        _value_or_sine(value, key, kind, unit, analysis, kw)
        if "region" in value:
            kw["region"] = _region(value["region"], f"{key}.region", plate)
    elif kind in EDGE_LOADS:
        raw_at = get("at", "an edge such as { x = 0.1 }")
        kw["at"] = _selection(raw_at, f"{key}.at", plate)
        _edge(kw["at"], raw_at, f"{key}.at", kind, plate)
        if kind == "edge_traction":
            kw["traction"] = _vec3(get("traction", "[tx, ty, tz] Pa"), f"{key}.traction",
                                   "[tx, ty, tz] Pa")
        elif kind == "edge_force":
            kw["force"] = _vec3(get("force", "[fx, fy, fz] N"), f"{key}.force",
                                "[fx, fy, fz] N")
        else:
            kw["moment"] = _float(get("moment", "a number, N m over the edge"),
                                  f"{key}.moment", "a number, N m over the edge")
            axis_allowed = "a nonzero vector [ax, ay, az]"
            axis = _vec3(get("axis", axis_allowed), f"{key}.axis", axis_allowed)
            norm = math.sqrt(sum(a * a for a in axis))
            if norm == 0.0:
                raise SceneError(f"{key}.axis", f"axis = {_show(value['axis'])} is zero",
                                 axis_allowed)
            if abs(norm - 1.0) > 1e-14:
                axis = (axis[0] / norm, axis[1] / norm, axis[2] / norm)
            kw["axis"] = axis
    elif kind == "point_force":
        raw_at = get("at", "one node, { x = ..., y = ... }")
        kw["at"] = _selection(raw_at, f"{key}.at", plate)
        if not kw["at"].is_node:
            raise SceneError(f"{key}.at", f"a point_force load needs one node, got "
                             f"{_show(raw_at)}", "{ x = number, y = number }")
        kw["force"] = _vec3(get("force", "[fx, fy, fz] N"), f"{key}.force", "[fx, fy, fz] N")
    elif kind == "base_acceleration":
        allowed = "a nonzero vector [dx, dy, dz]"
        direction = _vec3(get("direction", allowed), f"{key}.direction", allowed)
        norm = math.sqrt(sum(c * c for c in direction))
        if norm == 0.0:
            raise SceneError(f"{key}.direction", "the direction is zero", allowed)
        kw["direction"] = (direction[0] / norm, direction[1] / norm, direction[2] / norm)
        _value_or_sine(value, key, kind, "m/s^2", analysis, kw)
        if not body.has_density:
            raise SceneError(body.density_key, f"missing: the base acceleration ({key}) "
                             "needs the density of every material", "density > 0 kg/m^3")
    else:  # gravity
        kw["g"] = _vec3(value.get("g", DEFAULT_GRAVITY), f"{key}.g", "[gx, gy, gz] m/s^2")
        if not body.has_density:
            raise SceneError(body.density_key, f"missing: the gravity load ({key}) needs "
                             "the density of every material", "density > 0 kg/m^3")
    return Load(**kw)


def _electrodes(value: Any, plate: Plate, body: _Body) -> tuple[Electrode, ...]:
    out: list[Electrode] = []
    seen: dict[str, int] = {}
    for i, table in enumerate(_array_of_tables(value, "electrode")):
        key = _join("electrode", i)
        _check_keys(table, ELECTRODE_KEYS, key)
        if not body.potentials:
            raise SceneError("electrode", f"electrodes need a piezoelectric layer; "
                             f"{body.what} has none", "no [[electrode]], or a piezoelectric "
                             "material or layer")
        name = _str(_require(table, "name", key, "a non-empty string"), f"{key}.name")
        if not name.strip() or name == "ground":
            raise SceneError(f"{key}.name", f"{name!r} cannot name an electrode",
                             "a non-empty string other than \"ground\"")
        if name in seen:
            raise SceneError(f"{key}.name", f"duplicate electrode name {name!r} (also "
                             f"electrode.{seen[name]}.name)", "unique electrode names")
        seen[name] = i
        allowed = "a non-empty list of face numbers (0 = the bottom of the stack)"
        raw = _require(table, "faces", key, allowed)
        if not isinstance(raw, (list, tuple)) or not raw:
            raise SceneError(f"{key}.faces", f"expected {allowed}, got {_describe(raw)}",
                             allowed)
        faces = tuple(_int(f, f"{key}.faces", 0) for f in raw)
        if len(set(faces)) != len(faces):
            raise SceneError(f"{key}.faces", f"a face listed twice in {_show(raw)}", allowed)
        region = _region(table["region"], f"{key}.region", plate) if "region" in table \
            else None
        out.append(Electrode(name=name, faces=faces, region=region))
    return tuple(out)


def _circuits(value: Any, electrodes: tuple[Electrode, ...], analysis: str
              ) -> tuple[Circuit, ...]:
    out: list[Circuit] = []
    tables = _array_of_tables(value, "circuit")
    if tables and not electrodes:
        raise SceneError("circuit", "circuit elements connect electrodes; the scene has no "
                         "[[electrode]]", "[[electrode]] tables first")
    for i, table in enumerate(tables):
        key = _join("circuit", i)
        _check_keys(table, CIRCUIT_KEYS, key)
        kind = _choice(_require(table, "kind", key, ", ".join(CIRCUIT_KINDS)), f"{key}.kind",
                       CIRCUIT_KINDS, "circuit element")
        allowed = ("[electrode, \"ground\"] or [electrode, electrode]"
                   if kind in PASSIVE_CIRCUITS else
                   "[electrode], [electrode, \"ground\"] or [electrode, electrode]"
                   if kind == "voltage" else "[electrode] or [electrode, \"ground\"]")
        raw = _require(table, "between", key, allowed)
        if not isinstance(raw, (list, tuple)) or not 1 <= len(raw) <= 2 or \
                not all(isinstance(n, str) for n in raw) or len(set(raw)) != len(raw):
            raise SceneError(f"{key}.between", f"expected {allowed}, got {_describe(raw)}",
                             allowed)
        kw: dict[str, Any] = {}
        if kind == "voltage":
            _value_or_sine(table, key, "voltage source", "V", analysis, kw)
        elif kind in PASSIVE_CIRCUITS:
            unit = "Ω" if kind == "resistor" else "F"
            kw["value"] = _positive(_require(table, "value", key, f"a number > 0 ({unit})"),
                                    f"{key}.value", unit)
        for name in ("value", "amplitude", "frequency", "phase", "initial_voltage"):
            if name in table and name not in kw and not (
                    name == "initial_voltage" and kind in PASSIVE_CIRCUITS):
                raise SceneError(f"{key}.{name}", f"{_a(kind)} has no {name}",
                                 "no such key for this kind")
        if "initial_voltage" in table:
            if len([n for n in raw if n != "ground"]) != 1:
                raise SceneError(f"{key}.initial_voltage", "an initial voltage needs an "
                                 "element between an electrode and ground",
                                 "between = [electrode, \"ground\"]")
            kw["initial_voltage"] = _float(table["initial_voltage"], f"{key}.initial_voltage",
                                           "a number (V)")
        out.append(Circuit(kind=kind, between=tuple(raw), **kw))
    return tuple(out)


def _value_or_sine(value: dict[str, Any], key: str, kind: str, unit: str, analysis: str,
                   kw: dict[str, Any]) -> None:
    """A load's constant ``value`` or its sine ``amplitude``, ``frequency``, ``phase``
    (dynamic analyses only), into ``kw``."""
    one_of = f"exactly one of value ({unit}) or amplitude (+ frequency, phase)"
    if ("value" in value) == ("amplitude" in value):
        bad = "both value and amplitude given" if "value" in value else "missing"
        raise SceneError(f"{key}.value", f"{bad} for {_a(kind)} load", one_of)
    if "value" in value:
        kw["value"] = _float(value["value"], f"{key}.value", f"a number ({unit})")
        for name in ("frequency", "phase"):
            if name in value:
                raise SceneError(f"{key}.{name}", f"{name} without amplitude",
                                 "frequency and phase only with amplitude")
        return
    kw["amplitude"] = _float(value["amplitude"], f"{key}.amplitude", f"a number ({unit})")
    kw["frequency"] = _positive(_require(value, "frequency", key,
                                         "a number > 0 Hz, with amplitude"),
                                f"{key}.frequency", "Hz")
    kw["phase"] = _float(value.get("phase", 0.0), f"{key}.phase", "a number (rad)")
    if analysis == "static":  # harmonic: the amplitude and phase; modal: not applied
        raise SceneError(f"{key}.amplitude", f"a time-varying {kind} load needs "
                         f"analysis = 'dynamic' or 'harmonic' (analysis is {analysis!r})",
                         f"value = ... for a static {kind} load")


def _probe(value: dict[str, Any], key: str, plate: Plate, body: _Body) -> Probe:
    _check_keys(value, PROBE_KEYS, key)
    name = _str(_require(value, "name", key, "a non-empty string"), f"{key}.name",
                "a non-empty string")
    if not name.strip():
        raise SceneError(f"{key}.name", "empty probe name", "a non-empty string")
    if name == "t":
        raise SceneError(f"{key}.name", "probe name 't' is reserved for the times in "
                         "summary.json", "any other name")
    at_allowed = "{ x = number, y = number } on the plate"
    at_raw = _table(_require(value, "at", key, at_allowed), f"{key}.at", at_allowed)
    _check_keys(at_raw, ("x", "y"), f"{key}.at")
    coords: list[float] = []
    for axis, size in (("x", plate.length), ("y", plate.width)):
        ckey = f"{key}.at.{axis}"
        c = _float(_require(at_raw, axis, f"{key}.at", f"a number in [0, {size:g}]"), ckey,
                   f"a number in [0, {size:g}]")
        tol = BOUNDS_RTOL * size
        if not -tol <= c <= size + tol:
            raise SceneError(ckey, f"probe {name!r} at {axis} = {_show(at_raw[axis])} is "
                             "outside the plate", f"{axis} in [0, {size:g}]")
        coords.append(c)
    quantities: tuple[str, ...] = DEFAULT_PROBE_QUANTITIES
    qkey = f"{key}.quantities"
    named = tuple(n for n in body.potentials if n)
    # "phi" alone is the only potential's; a stack's layers are "phi:<layer>"
    allowed_q = (*PROBE_QUANTITIES, *(f"phi:{n}" for n in named))
    q_allowed = "a non-empty list from: " + ", ".join(allowed_q)
    if "quantities" in value:
        raw = value["quantities"]
        if not isinstance(raw, (list, tuple)) or not raw:
            raise SceneError(qkey, f"expected a non-empty list, got {_describe(raw)}", q_allowed)
        names = [_choice(q, qkey, allowed_q, "probe quantity") for q in raw]
        duplicates = sorted({q for q in names if names.count(q) > 1})
        if duplicates:
            raise SceneError(qkey, f"duplicate quantity {duplicates[0]!r}", q_allowed)
        quantities = tuple(names)
    if "phi" in quantities and not body.potentials:
        raise SceneError(qkey, f"probe {name!r} asks for 'phi' but {body.what} has no "
                         "potential", "ux, uy, uz, or a piezoelectric material")
    if "phi" in quantities and len(named) > 1:
        raise SceneError(qkey, f"probe {name!r} asks for 'phi', but the stack has "
                         f"{len(named)} piezoelectric layers", ", ".join(f"phi:{n}" for n in named))
    return Probe(name=name, at=(coords[0], coords[1]), quantities=quantities)


def _static(value: Any) -> StaticSettings:
    table = _table(value, "static", "a [static] table")
    _check_keys(table, STATIC_KEYS, "static")
    return StaticSettings(
        steps=_int(table.get("steps", 1), "static.steps", 1),
        tolerance=_positive(table.get("tolerance", 1e-10), "static.tolerance"),
        max_iterations=_int(table.get("max_iterations", 30), "static.max_iterations", 1),
        newton=_choice(table.get("newton", "full"), "static.newton", NEWTON_VARIANTS,
                       "Newton variant"),
    )


def _dynamic(value: Any) -> DynamicSettings:
    table = _table(value, "dynamic", "a [dynamic] table")
    _check_keys(table, DYNAMIC_KEYS, "dynamic")
    t_end = _positive(_require(table, "t_end", "dynamic", "a number > 0 s"), "dynamic.t_end",
                      "s")
    dt = _positive(_require(table, "dt", "dynamic", "a number > 0 s"), "dynamic.dt", "s")
    if dt > t_end:
        raise SceneError("dynamic.dt", f"dt = {_show(table['dt'])} is larger than t_end = "
                         f"{_show(table['t_end'])}", "0 < dt <= t_end")
    rho_inf = _float(table.get("rho_inf", 0.8), "dynamic.rho_inf", "a number in [0, 1]")
    if not 0.0 <= rho_inf <= 1.0:
        raise SceneError("dynamic.rho_inf", f"rho_inf = {_show(table['rho_inf'])} is out of range",
                         "a number in [0, 1]")
    output_every = _int(table.get("output_every", 1), "dynamic.output_every", 1)
    newton = _choice(table.get("newton", "modified"), "dynamic.newton", NEWTON_VARIANTS,
                     "Newton variant")
    tolerance = _positive(table.get("tolerance", 1e-10), "dynamic.tolerance")
    return DynamicSettings(t_end=t_end, dt=dt, rho_inf=rho_inf, output_every=output_every,
                           newton=newton, tolerance=tolerance)


def _output(value: Any) -> OutputSettings:
    table = _table(value, "output", "an [output] table")
    _check_keys(table, OUTPUT_KEYS, "output")
    return OutputSettings(**{k: _bool(table.get(k, d), f"output.{k}")
                             for k, d in (("energy", False), ("fields", True), ("plots", True))})


def _about(table: Mapping[str, Any], key: str) -> str:
    return _choice(table.get("about", "reference"), key, ABOUT_STATES, "state")


def _modal(value: Any) -> ModalSettings:
    table = _table(value, "modal", "a [modal] table")
    _check_keys(table, MODAL_KEYS, "modal")
    circuit = _choice(table.get("circuit", "both"), "modal.circuit", MODAL_CIRCUITS, "circuit")
    shift = _float(table["shift"], "modal.shift", "a number >= 0 Hz") \
        if "shift" in table else None
    if shift is not None and shift < 0.0:
        raise SceneError("modal.shift", f"shift = {_show(table['shift'])} is negative",
                         "a number >= 0 Hz")
    return ModalSettings(modes=_int(table.get("modes", 6), "modal.modes", 1, 500),
                         circuit=circuit, about=_about(table, "modal.about"), shift=shift)


def _frequencies(value: Any) -> tuple[float, ...]:
    key = "harmonic.frequencies"
    allowed = "a non-empty list of numbers > 0 Hz, or { start, stop, count }"
    if isinstance(value, Mapping):
        _check_keys(value, ("start", "stop", "count"), key)
        start = _positive(_require(value, "start", key, "a number > 0 Hz"), f"{key}.start",
                          "Hz")
        stop = _positive(_require(value, "stop", key, "a number > 0 Hz"), f"{key}.stop", "Hz")
        count = _int(_require(value, "count", key, "an integer >= 1"), f"{key}.count", 1,
                     100_000)
        if stop < start:
            raise SceneError(f"{key}.stop", f"stop = {_show(value['stop'])} is below start = "
                             f"{_show(value['start'])}", "stop >= start")
        if count == 1:
            return (start,)
        step = (stop - start) / (count - 1)
        return tuple(start + i * step for i in range(count - 1)) + (stop,)
    if not isinstance(value, (list, tuple)) or not value:
        raise SceneError(key, f"expected a list or a table, got {_describe(value)}", allowed)
    return tuple(_positive(f, key, "Hz") for f in value)


def _harmonic(value: Any, n_loads: int, sources: tuple[int, ...] = ()) -> HarmonicSettings:
    """``sources``: the indices of the ``voltage`` [[circuit]] elements, which may excite
    (named ``"circuit.j"`` in ``excite``) like loads."""
    table = _table(value, "harmonic", "a [harmonic] table")
    _check_keys(table, HARMONIC_KEYS, "harmonic")
    frequencies = _frequencies(_require(table, "frequencies", "harmonic",
                                        "a list of numbers > 0 Hz, or { start, stop, count }"))
    about = _about(table, "harmonic.about")
    names = tuple(f"circuit.{j}" for j in sources)
    excite: tuple[int | str, ...] | None = None
    parts = ([f"load indices 0..{n_loads - 1}"] if n_loads else []) + \
        ([", ".join(f'"{n}"' for n in names) + " (voltage sources)"] if names else [])
    allowed = "a non-empty list of " + " and ".join(parts) if parts else \
        "nothing in the scene to excite: add a [[load]] or a voltage [[circuit]]"
    if "excite" in table:
        raw = table["excite"]
        if not isinstance(raw, (list, tuple)) or not raw:
            raise SceneError("harmonic.excite", f"expected a non-empty list, got "
                             f"{_describe(raw)}", allowed)
        items: list[int | str] = []
        for item in raw:
            if isinstance(item, str):
                if item not in names:
                    raise SceneError("harmonic.excite", f"{item!r} is not a voltage source "
                                     "of the scene", allowed)
                items.append(item)
            else:
                items.append(_int(item, "harmonic.excite", 0, max(n_loads - 1, 0)))
                if n_loads == 0:
                    raise SceneError("harmonic.excite", "the scene has no [[load]]", allowed)
        excite = tuple(items)
        if len(set(excite)) != len(excite):
            raise SceneError("harmonic.excite", f"excite = {_show(raw)} names a load or "
                             "source twice", allowed)
    if n_loads == 0 and not names:
        raise SceneError("load", "a harmonic analysis needs a [[load]] or a voltage "
                         "[[circuit]]: its value is the amplitude of the excitation",
                         "a force, charge or voltage load, or a voltage source")
    if about == "static" and (excite is None or len(excite) == n_loads + len(names)):
        raise SceneError("harmonic.excite", "about = 'static' needs the loads that make the "
                         "static state: list in excite only the loads and sources that drive "
                         "the response", "a list of some of the load indices and sources")
    method = _choice(table.get("method", "reduced"), "harmonic.method", HARMONIC_METHODS,
                     "method")
    return HarmonicSettings(frequencies=frequencies, about=about, excite=excite,
                            method=method)


def _damping(value: Any) -> DampingSettings:
    table = _table(value, "damping", "a [damping] table")
    _check_keys(table, DAMPING_KEYS, "damping")
    out = {}
    for name in DAMPING_KEYS:
        v = _float(table.get(name, 0.0), f"damping.{name}", "a number >= 0")
        if v < 0.0:
            raise SceneError(f"damping.{name}", f"{name} = {_show(table[name])} is negative "
                             "(it would feed energy in)", "a number >= 0")
        out[name] = v
    return DampingSettings(**out)


def _default_name(source: str) -> str:
    if source.startswith("<"):
        return "scene"
    return Path(source).stem or "scene"


# =================================================================== public API
def load_scene_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scene:
    """Validate a parsed scene (the dict ``tomllib`` gives) into a :class:`Scene`.

    Raises :class:`SceneError` naming the dotted key of the first problem found.
    ``source`` is recorded on the scene and gives the default ``name`` (its stem).
    """
    data = _table(data, source, "a scene table")
    _check_keys(data, TOP_KEYS, "")

    name = _str(data.get("name", _default_name(source)), "name", "a non-empty string")
    if not name.strip() or any(c in name for c in "/\\") or name in (".", ".."):
        raise SceneError("name", f"{name!r} cannot name a results folder",
                         "a non-empty string without / or \\")
    description = _str(data.get("description", ""), "description")
    analysis = _choice(data.get("analysis", "static"), "analysis", ANALYSES, "analysis")

    effects: tuple[str, ...] | None = None
    if "effects" in data:
        raw = data["effects"]
        e_allowed = "a non-empty list from: " + ", ".join(EFFECTS)
        if not isinstance(raw, (list, tuple)) or not raw:
            raise SceneError("effects", f"expected a non-empty list, got {_describe(raw)}",
                             e_allowed)
        names = [_choice(e, "effects", EFFECTS, "effect") for e in raw]
        duplicates = sorted({e for e in names if names.count(e) > 1})
        if duplicates:
            raise SceneError("effects", f"duplicate effect {duplicates[0]!r}", e_allowed)
        effects = tuple(names)

    layers: tuple[Layer, ...] = ()
    material: Material | None = None
    if "layer" in data:
        if "material" in data:
            raise SceneError("material", "a [material] and a [[layer]] stack: the layers "
                             "carry the materials", "either [material] (one layer) or "
                             "[[layer]] tables with their own material")
        layers = _layers(data["layer"])
        plate = _plate(_require(data, "plate", "", "a [plate] table"),
                       sum(layer.thickness for layer in layers))
    else:
        material = _material(_require(data, "material", "",
                                      'a [material] table, "pvdf", or [[layer]] tables'),
                             "material")
        plate = _plate(_require(data, "plate", "", "a [plate] table"))
    body = _Body.of(material, layers)

    bcs = tuple(_bc(t, _join("bc", i), plate, body)
                for i, t in enumerate(_array_of_tables(data.get("bc", []), "bc")))
    joints = tuple(_joint(t, _join("joint", i), plate)
                   for i, t in enumerate(_array_of_tables(data.get("joint", []), "joint")))
    loads = tuple(_load(t, _join("load", i), plate, body, analysis)
                  for i, t in enumerate(_array_of_tables(data.get("load", []), "load")))
    probes = tuple(_probe(t, _join("probe", i), plate, body)
                   for i, t in enumerate(_array_of_tables(data.get("probe", []), "probe")))
    electrodes = _electrodes(data.get("electrode", []), plate, body)
    circuits = _circuits(data.get("circuit", []), electrodes, analysis)
    seen: dict[str, int] = {}
    for i, probe in enumerate(probes):
        if probe.name in seen:
            raise SceneError(f"probe.{i}.name", f"duplicate probe name {probe.name!r} "
                             f"(also probe.{seen[probe.name]}.name)", "unique probe names")
        seen[probe.name] = i

    static = _static(data.get("static", {}))
    dynamic = _dynamic(data["dynamic"]) if "dynamic" in data else None
    if analysis == "dynamic":
        if dynamic is None:
            raise SceneError("dynamic", "missing: analysis = 'dynamic' needs a [dynamic] "
                             "section", "[dynamic] with t_end and dt (s)")
        if not body.has_density:
            raise SceneError(body.density_key, "missing: analysis = 'dynamic' needs the "
                             "density of every material", "density > 0 kg/m^3")
    output = _output(data.get("output", {}))
    modal = _modal(data["modal"]) if "modal" in data else None
    sources = tuple(j for j, c in enumerate(circuits) if c.kind == "voltage")
    harmonic = _harmonic(data["harmonic"], len(loads), sources) if "harmonic" in data \
        else None
    damping = _damping(data["damping"]) if "damping" in data else None
    if analysis in LINEARISED:
        if not body.has_density:
            raise SceneError(body.density_key, f"missing: analysis = {analysis!r} needs "
                             "the density of every material (the mass matrix)",
                             "density > 0 kg/m^3")
        if analysis == "modal" and modal is None:
            modal = ModalSettings()
        if analysis == "harmonic" and harmonic is None:
            raise SceneError("harmonic", "missing: analysis = 'harmonic' needs a [harmonic] "
                             "section", "[harmonic] with frequencies (Hz)")

    return Scene(name=name, description=description, analysis=analysis, effects=effects,
                 material=material, plate=plate, layers=layers, bcs=bcs, joints=joints,
                 loads=loads, probes=probes, static=static, dynamic=dynamic, output=output,
                 modal=modal, harmonic=harmonic, damping=damping, electrodes=electrodes,
                 circuits=circuits, source=source)


def packaged_scenes() -> dict[str, Path]:
    """The scenes shipped with the package: name (file stem) → path, sorted by name."""
    return {p.stem: p for p in sorted(SCENES_DIR.glob("*.toml"))}


def resolve_scene_path(path_or_name: str | Path) -> Path:
    """An existing ``.toml`` file, else the packaged scene of that name; SceneError if neither."""
    path = Path(path_or_name)
    if path.is_file():
        return path
    packaged = packaged_scenes()
    name = path.name[:-5] if path.name.endswith(".toml") else path.name
    if str(path_or_name) in (name, f"{name}.toml") and name in packaged:
        return packaged[name]
    hint = _suggest(name, packaged) if not path.parent.parts else ""
    raise SceneError(str(path_or_name), f"no such scene file or packaged scene{hint}",
                     "a path to a .toml file or one of: " + ", ".join(packaged))


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise SceneError(str(path), f"cannot read the file: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise SceneError(str(path), f"not UTF-8 text: {exc}") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(path), f"invalid TOML: {exc}") from exc


def load_scene_file(path_or_name: str | Path, overrides: Sequence[str] = ()) -> Scene:
    """Load a scene file (a path, or a packaged name such as ``"paper-4.1"``).

    ``overrides`` are ``KEY=VALUE`` strings applied before validation
    (see :func:`apply_overrides`). The scene's default name is the file stem.
    """
    path = resolve_scene_path(path_or_name)
    data = _read_toml(path)
    if overrides:
        data = apply_overrides(data, list(overrides))
    return load_scene_dict(data, source=str(path))


def _parse_override_value(text: str) -> Any:
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    if set(parsed) != {"v"}:
        return text
    return parsed["v"]


_KEY_ALLOWED = "a dotted path such as plate.mesh or load.0.value"


def apply_overrides(data: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """A copy of ``data`` with each ``KEY=VALUE`` applied, in order.

    ``KEY`` is a dotted path, list items by 0-based index (``load.0.value``).
    ``VALUE`` is a TOML value (``[8, 8]``, ``1e-4``, ``"x"``, ``true``); text that is
    not valid TOML is taken as a bare string (``analysis=dynamic``). New keys, and
    new tables on the way (``dynamic.dt`` with no ``[dynamic]``), are created;
    validation catches misspellings later. A packaged material name is expanded
    into its table when a key inside it is set (``material.young=3e9``) and then
    is a custom material. Raises SceneError (key: the override's KEY) for a
    malformed override, an index out of range, or a path through a non-table.
    """
    result: dict[str, Any] = copy.deepcopy(dict(data))
    for override in overrides:
        if not isinstance(override, str) or "=" not in override:
            raise SceneError(str(override), "malformed override (no '=')",
                             "KEY=VALUE, e.g. plate.mesh=[8,8] or load.0.value=0.02")
        raw_key, raw_value = override.split("=", 1)
        if not raw_key.strip():
            raise SceneError(override, "malformed override key", _KEY_ALLOWED)
        set_key(result, raw_key, _parse_override_value(raw_value.strip()))
    return result


def set_key(data: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` of the scene table ``data`` to ``value``, in place: the path
    walk of :func:`apply_overrides` (same rules, same SceneErrors), for a parsed value."""
    key = key.strip()
    parts = [p.strip() for p in key.split(".")]
    if not key or any(not p for p in parts):
        raise SceneError(key or repr(key), "malformed override key", _KEY_ALLOWED)
    current: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        here = ".".join(parts[: i + 1])
        if isinstance(current, dict):
            if last:
                current[part] = value
                break
            nxt = current.get(part)
            if nxt is None:
                if parts[i + 1].isdigit():
                    raise SceneError(key, f"{here} does not exist, so {parts[i + 1]} "
                                     "cannot index it", "indices of existing arrays")
                nxt = current[part] = {}
            elif part == "material" and isinstance(nxt, str) and \
                    (i == 0 or (i == 2 and parts[0] == "layer")):
                nxt = current[part] = dict(get_material(nxt, "material").to_dict())
            current = nxt
        elif isinstance(current, list):
            parent = ".".join(parts[:i])
            if not part.isdigit():
                raise SceneError(key, f"{parent} is an array; {part!r} is not an index",
                                 f"0..{len(current) - 1}" if current else "no index")
            index = int(part)
            if index >= len(current):
                raise SceneError(key, f"index {index} out of range: {parent} has "
                                 f"{len(current)} item(s)",
                                 f"0..{len(current) - 1}" if current else "no index")
            if last:
                current[index] = value
                break
            current = current[index]
        else:
            parent = ".".join(parts[:i])
            raise SceneError(key, f"{parent} is {_describe(current)}, not a table",
                             f"set {parent} itself")


# ================================================================ writing back
def _coord_out(c: Coord) -> float | list[float]:
    return [c[0], c[1]] if isinstance(c, tuple) else c


def _selection_out(s: Selection) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if s.x is not None:
        out["x"] = _coord_out(s.x)
    if s.y is not None:
        out["y"] = _coord_out(s.y)
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, Selection):
        return _selection_out(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _material_out(mat: Material | OrthotropicMaterial) -> str | dict[str, Any]:
    """A packaged material by name, any other as a table."""
    if MATERIALS.get(mat.name) == mat:
        return mat.name
    table: dict[str, Any] = {"name": mat.name} if mat.name != "custom" else {}
    table.update(mat.to_dict())
    return table


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The scene as a plain TOML-ready dict (lists, no None): ``load_scene_dict`` inverts it.

    Everything is written explicitly (defaults included); a packaged material is
    written by name, any other as a table.
    """
    out: dict[str, Any] = {
        "name": scene.name,
        "description": scene.description,
        "analysis": scene.analysis,
    }
    if scene.effects is not None:
        out["effects"] = list(scene.effects)
    if scene.material is not None:
        out["material"] = _material_out(scene.material)
    p = scene.plate
    out["plate"] = {
        "length": p.length, "width": p.width, "thickness": p.thickness,
        "mesh": list(p.mesh), "quadrature": p.quadrature, "origin": list(p.origin),
    }
    if scene.layers:
        out["plate"]["reference"] = p.reference
        out["layer"] = []
        for layer in scene.layers:
            entry: dict[str, Any] = {"name": layer.name,
                                    "material": _material_out(layer.material),
                                    "thickness": layer.thickness}
            if layer.poling is not None:
                entry["poling"] = "up" if layer.poling > 0 else "down"
            if layer.angle is not None:
                entry["angle"] = layer.angle
            out["layer"].append(entry)
    if scene.bcs:
        out["bc"] = [{"at": _selection_out(b.at), "fix": _plain(b.fix)} for b in scene.bcs]
    if scene.joints:
        out["joint"] = [
            {"kind": j.kind, "at": _selection_out(j.at),
             **({"position": list(j.position)} if j.position is not None else {})}
            for j in scene.joints
        ]
    if scene.loads:
        loads = []
        for load in scene.loads:
            item: dict[str, Any] = {}
            for name in LOAD_KEYS[load.kind]:
                v = getattr(load, name)
                if v is not None:
                    item[name] = _plain(v)
            loads.append(item)
        out["load"] = loads
    if scene.electrodes:
        out["electrode"] = [{"name": e.name, "faces": list(e.faces),
                             **({"region": _selection_out(e.region)} if e.region else {})}
                            for e in scene.electrodes]
    if scene.circuits:
        out["circuit"] = [{"kind": c.kind, "between": list(c.between),
                           **{k: getattr(c, k) for k in CIRCUIT_KEYS[2:]
                              if getattr(c, k) is not None}}
                          for c in scene.circuits]
    if scene.probes:
        out["probe"] = [
            {"name": pr.name, "at": {"x": pr.at[0], "y": pr.at[1]},
             "quantities": list(pr.quantities)}
            for pr in scene.probes
        ]
    out["static"] = {f.name: getattr(scene.static, f.name) for f in fields(scene.static)}
    if scene.dynamic is not None:
        out["dynamic"] = {f.name: getattr(scene.dynamic, f.name) for f in fields(scene.dynamic)}
    out["output"] = {f.name: getattr(scene.output, f.name) for f in fields(scene.output)}
    for name in ("modal", "harmonic", "damping"):
        settings = getattr(scene, name)
        if settings is not None:
            out[name] = {f.name: _plain(getattr(settings, f.name)) for f in fields(settings)
                         if getattr(settings, f.name) is not None}
    return out
