"""Effect registry: what each effect needs, and which effects a scene calls for (and why).

A scene pays only for the effects it calls for, but dropping one must never change its
physics silently: every decision carries a reason that ``piezoancf explain`` prints.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import SceneError
from .scene import Scene

# kernels: the generated element kernels the effect calls (constant matrices have none).
# fields: the unknowns it needs ("mechanical", "electric").
EFFECTS: dict[str, dict] = {
    "membrane": {"kernels": ("membrane",), "fields": ("mechanical",)},
    "bending": {"kernels": ("bending",), "fields": ("mechanical",)},
    "piezo": {"kernels": ("piezo",), "fields": ("mechanical", "electric")},
    "dielectric": {"kernels": ("dielectric",), "fields": ("electric",)},
    "inertia": {"kernels": (), "fields": ("mechanical",)},  # constant mass matrix
    "gravity": {"kernels": (), "fields": ("mechanical",)},  # constant force vector
}
ORDER = tuple(EFFECTS)


@dataclass(frozen=True)
class EffectPlan:
    effects: tuple[str, ...]
    reasons: dict[str, str]  # effect -> why it is on, or why it is off
    in_plane: bool  # out-of-plane unknowns dropped (flat scene, in-plane loads only)
    electric: bool  # electric unknowns exist

    def kernels(self) -> tuple[str, ...]:
        return tuple(k for e in self.effects for k in EFFECTS[e]["kernels"])


def _out_of_plane_reasons(scene: Scene) -> list[str]:
    reasons = []
    for i, load in enumerate(scene.loads):
        for name in ("traction", "force", "g"):
            vec = getattr(load, name)
            if vec is not None and vec[2] != 0.0:
                reasons.append(f"load.{i} ({load.kind}) has an out-of-plane {name}")
        if load.kind == "edge_moment":
            reasons.append(f"load.{i} is a bending moment")
    for i, joint in enumerate(scene.joints):
        if joint.position is not None and joint.position[2] != scene.plate.origin[2]:
            reasons.append(f"joint.{i} holds a node off the reference plane")
    return reasons


def plan_effects(scene: Scene) -> EffectPlan:
    """The effects a scene calls for (SCENES.md 'Effects'), or its explicit ``effects``."""
    reasons: dict[str, str] = {}
    on: set[str] = {"membrane"}
    reasons["membrane"] = "on: the plate's in-plane stiffness (always)"

    bending_why = _out_of_plane_reasons(scene)
    if bending_why:
        on.add("bending")
        reasons["bending"] = "on: " + "; ".join(bending_why)
    else:
        reasons["bending"] = ("off (exact): flat plate with in-plane loads only, so the "
                              "deformation stays in its plane, the curvature is zero and the "
                              "out-of-plane unknowns are dropped (in-plane model)")

    material = scene.material
    electric_why = []
    if material.is_piezoelectric:
        for i, load in enumerate(scene.loads):
            if load.is_electric:
                electric_why.append(f"load.{i} is {load.kind}")
        for i, bc in enumerate(scene.bcs):
            if "phi" in bc.components:
                electric_why.append(f"bc.{i} grounds the potential")
        for probe in scene.probes:
            if "phi" in probe.quantities:
                electric_why.append(f"probe {probe.name} reports the potential")
        if not electric_why:
            electric_why.append("the material is piezoelectric and the plate is open-circuit: "
                                "the induced potential stiffens it (open-circuit stiffening)")
    if electric_why:
        on |= {"piezo", "dielectric"}
        reasons["piezo"] = reasons["dielectric"] = "on: " + "; ".join(electric_why)
    else:
        reasons["piezo"] = reasons["dielectric"] = "off: the material is not piezoelectric"

    if scene.analysis == "dynamic":
        on.add("inertia")
        reasons["inertia"] = "on: dynamic analysis"
    else:
        reasons["inertia"] = "off: static analysis"
    if any(load.kind == "gravity" for load in scene.loads):
        on.add("gravity")
        reasons["gravity"] = "on: a gravity load"
    else:
        reasons["gravity"] = "off: no gravity load"

    if scene.effects is not None:
        explicit = set(scene.effects)
        _check_explicit(scene, explicit)
        for effect in ORDER:
            if effect in explicit and effect not in on:
                reasons[effect] = "on: asked for in effects = [...]"
            elif effect not in explicit and effect in on:
                reasons[effect] = "off: left out of effects = [...] (the scene's choice)"
        on = explicit

    effects = tuple(e for e in ORDER if e in on)
    in_plane = "bending" not in on
    if in_plane and bending_why:
        # asked for explicitly without bending, but the scene has out-of-plane loads
        in_plane = False
    return EffectPlan(effects, reasons, in_plane=in_plane, electric="dielectric" in on)


def _check_explicit(scene: Scene, explicit: set[str]) -> None:
    if "membrane" not in explicit:
        raise SceneError("effects", "membrane is required: without it the plate has no "
                         "in-plane stiffness", "effects including 'membrane'")
    if ("piezo" in explicit) != ("dielectric" in explicit):
        raise SceneError("effects", "piezo and dielectric go together: the potential needs "
                         "Gauss's law (dielectric) and the coupling (piezo) to mean anything",
                         "both or neither")
    if "piezo" in explicit and not scene.material.is_piezoelectric:
        raise SceneError("effects", "piezo needs a piezoelectric material (d31, d32, "
                         "rel_permittivity)", "effects without piezo/dielectric")
    electric = [i for i, load in enumerate(scene.loads) if load.is_electric]
    if electric and "dielectric" not in explicit:
        raise SceneError("effects", f"load.{electric[0]} is electric but dielectric is not "
                         "in effects: the potential would have no equation",
                         "add 'piezo' and 'dielectric'")
    if scene.analysis == "dynamic" and "inertia" not in explicit:
        raise SceneError("effects", "a dynamic analysis needs inertia", "add 'inertia'")
    if any(load.kind == "gravity" for load in scene.loads) and "gravity" not in explicit:
        raise SceneError("effects", "a gravity load needs the gravity effect", "add 'gravity'")
