"""Effect registry: what each effect needs, and which effects a scene calls for (and why).

Each effect declares, as data, the unknowns it needs, the kernels it calls and the scene
ingredients that call for it (SCENES.md 'Effects'); :func:`plan_effects` reads the registry
and ``piezoancf explain`` prints it. A scene pays only for the effects it calls for, but
dropping one must never change its physics silently: every decision carries a reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

from ..errors import SceneError
from ..generated import catalog
from ..scene.schema import LAMINATE_ONLY_EFFECTS, Scene
from .section import Section, section_of

#: the kernels each effect calls on a laminate (FORMULATION §13): the generated laminate
#: kernels, per piezoelectric layer for piezo and dielectric (piezo_bending only for a
#: layer off the reference surface)
LAMINATE_KERNELS: dict[str, tuple[str, ...]] = {
    "membrane": ("laminate_membrane",),
    "bending": ("laminate_bending",),
    "membrane_bending": ("membrane_bending",),
    "piezo": ("laminate_piezo", "piezo_bending"),
    "dielectric": ("laminate_dielectric",),
}
if {k for ks in LAMINATE_KERNELS.values() for k in ks} != set(catalog.LAMINATE_PHYSICS):
    raise ImportError("LAMINATE_KERNELS does not cover the catalog's laminate kernels "
                      f"{tuple(catalog.LAMINATE_PHYSICS)}: run make codegen, or map them here")


@lru_cache(maxsize=64)
def scene_section(scene: Scene) -> Section:
    """The section of a scene's plate (cached: scenes are immutable)."""
    return section_of(scene)

#: Unknown groups per node, with their sizes from the catalog's fields: the in-plane
#: mechanical coordinates (x, y of r, r_x, r_y), the out-of-plane ones (z of r, r_x, r_y)
#: and the electric ones (φ, φ_x, φ_y).
UNKNOWN_GROUPS: dict[str, int] = {
    "in-plane": len(catalog.FIELDS["mechanical"]) - len(catalog.OUT_OF_PLANE["mechanical"]),
    "out-of-plane": len(catalog.OUT_OF_PLANE["mechanical"]),
    "electric": len(catalog.FIELDS["electric"]),
}


def _out_of_plane_reasons(scene: Scene) -> list[str]:
    """Ingredients that move the plate out of its plane (and so call for bending)."""
    reasons = []
    for i, load in enumerate(scene.loads):
        for name in ("traction", "force", "g", "direction"):
            vec = getattr(load, name)
            if vec is not None and vec[2] != 0.0:
                reasons.append(f"load.{i} ({load.kind}) has an out-of-plane {name}")
        if load.kind == "edge_moment":
            reasons.append(f"load.{i} is a bending moment")
    for i, joint in enumerate(scene.joints):
        if joint.position is not None and joint.position[2] != scene.plate.origin[2]:
            reasons.append(f"joint.{i} holds a node off the reference plane")
    return reasons


def _bending_reasons(scene: Scene) -> list[str]:
    """What calls for bending: out-of-plane ingredients, and any laminate (its B coupling or
    a layer off the reference surface bends it; the in-plane model is single-layer only)."""
    reasons = _out_of_plane_reasons(scene)
    section = scene_section(scene)
    if section.is_laminate:
        if section.coupled:
            reasons.append("an asymmetric stack (B ≠ 0): membrane strain bends it")
        bending = [f"layer {p.name}'s voltage bends it (z̄ ≠ 0)" for p in section.piezo
                   if section.off_reference(p)]
        reasons += bending
        if not section.coupled and not bending:
            reasons.append("a layered section (the in-plane model is single-layer only)")
    return reasons


def _membrane_bending_reasons(scene: Scene) -> list[str]:
    section = scene_section(scene)
    return ["an asymmetric stack: membrane–bending coupling (B ≠ 0)"] if section.coupled \
        else []


def _membrane_bending_off(scene: Scene) -> str:
    if scene_section(scene).is_laminate:
        return "off (exact): the stack is symmetric about the reference surface, B = 0"
    return "off (exact): a single-layer section, B = 0"


def _electric_reasons(scene: Scene) -> list[str]:
    """Ingredients that call for the electric field (piezo + dielectric)."""
    if not scene.is_piezoelectric:
        return []
    why = [f"load.{i} is {load.kind}" for i, load in enumerate(scene.loads) if load.is_electric]
    why += [f"bc.{i} grounds the potential" for i, bc in enumerate(scene.bcs)
            if bc.holds_any_potential]
    why += [f"probe {p.name} reports the potential" for p in scene.probes
            if any(q.startswith("phi") for q in p.quantities)]
    why += [f"electrode {e.name}" for e in scene.electrodes]
    if not why:
        # kept although nothing electric is asked for: dropping it would change the answer
        why.append("the material is piezoelectric and the plate is open-circuit: "
                   "the induced potential stiffens it (open-circuit stiffening), so dropping "
                   "the electric field would change the displacements")
    return why


def _linearised_reasons(scene: Scene) -> list[str]:
    """A modal or harmonic analysis: its modes and responses move the plate out of its
    plane, so it calls for bending (and the out-of-plane unknowns)."""
    if scene.analysis in ("modal", "harmonic"):
        return [f"{scene.analysis} analysis (out-of-plane modes and responses)"]
    return []


@dataclass(frozen=True)
class Effect:
    name: str
    unknowns: tuple[str, ...]  # unknown groups it needs (UNKNOWN_GROUPS)
    kernels: tuple[str, ...]  # generated element kernels it calls (constant matrices: none)
    called_for_by: str  # the scene ingredients that call for it, in words (SCENES.md)
    ingredients: Callable[[Scene], list[str]]  # this scene's ingredients that call for it
    off: Callable[[Scene], str]  # why it is off when the scene has none of them

    @property
    def fields(self) -> tuple[str, ...]:
        """The fields it acts on: "mechanical" and/or "electric"."""
        mech = ("mechanical",) if {"in-plane", "out-of-plane"} & set(self.unknowns) else ()
        return mech + (("electric",) if "electric" in self.unknowns else ())

    def __getitem__(self, key: str):  # EFFECTS[name]["kernels"], as before the dataclass
        return getattr(self, key)


_NOT_PIEZO = "off: no material is piezoelectric (no electric unknowns)"


def _kernels(effect: str) -> tuple[str, ...]:
    """The generated kernel an effect calls (the catalog's), none for a constant matrix."""
    kernel = catalog.PHYSICS[effect]["kernel"]
    return () if kernel is None else (kernel,)


EFFECTS: dict[str, Effect] = {e.name: e for e in (
    Effect("membrane", ("in-plane",), _kernels("membrane"), "always (the plate's in-plane stiffness)",
           lambda s: ["the plate's in-plane stiffness (always)"], lambda s: "off"),
    Effect("bending", ("in-plane", "out-of-plane"), _kernels("bending"),
           "out-of-plane loads, bending moments, a non-flat reference, a layer stack, a modal "
           "or harmonic analysis",
           lambda s: _bending_reasons(s) + _linearised_reasons(s),
           lambda s: ("off (exact): flat plate with in-plane loads only, so the deformation "
                      "stays in its plane, the curvature is zero and the out-of-plane unknowns "
                      "are dropped (in-plane model)")),
    Effect("membrane_bending", ("in-plane", "out-of-plane"), (),
           "an asymmetric layer stack (B ≠ 0: unimorphs, films on substrates)",
           _membrane_bending_reasons, _membrane_bending_off),
    Effect("piezo", ("in-plane", "electric"), _kernels("piezo"),
           "a piezoelectric material with an electric load, an electrode, a grounded "
           "potential, a potential probe, or open circuit (stiffening)",
           _electric_reasons, lambda s: _NOT_PIEZO),
    Effect("dielectric", ("electric",), _kernels("dielectric"),
           "the same as piezo (Gauss's law for the potential)",
           _electric_reasons, lambda s: _NOT_PIEZO),
    Effect("inertia", ("in-plane",), _kernels("inertia"),
           "a dynamic, modal or harmonic analysis (constant mass matrix)",
           lambda s: [f"{s.analysis} analysis"] if s.analysis in ("dynamic", "modal",
                                                                  "harmonic") else [],
           lambda s: "off: static analysis (no mass matrix)"),
    Effect("gravity", ("in-plane",), _kernels("gravity"), "a gravity load (constant force vector)",
           lambda s: ["a gravity load"] if any(ld.kind == "gravity" for ld in s.loads) else [],
           lambda s: "off: no gravity load"),
)}
# the scene logic above covers the catalog's list (and the laminate-only effects)
if tuple(e for e in EFFECTS if e not in LAMINATE_ONLY_EFFECTS) != tuple(catalog.PHYSICS):
    raise ImportError(f"effect registry {tuple(EFFECTS)} differs from the generated catalog's "
                      f"{tuple(catalog.PHYSICS)}: run make codegen, or add the effect here")
ORDER = tuple(EFFECTS)


@dataclass(frozen=True)
class EffectPlan:
    effects: tuple[str, ...]
    reasons: dict[str, str]  # effect -> why it is on, or why it is off
    in_plane: bool  # out-of-plane unknowns dropped (flat scene, in-plane loads only)
    electric: bool  # electric unknowns exist
    section: Section | None = None  # the plate's section (None: a plan made by hand)

    @property
    def laminate(self) -> bool:
        return self.section is not None and self.section.is_laminate

    def kernels(self) -> tuple[str, ...]:
        """The kernels the effects call, once each (a laminate calls its per-layer kernels
        once per piezoelectric layer: ``Problem`` makes those calls)."""
        if not self.laminate:
            return tuple(k for e in self.effects for k in EFFECTS[e].kernels)
        assert self.section is not None
        out = []
        for e in self.effects:
            for k in LAMINATE_KERNELS.get(e, EFFECTS[e].kernels):
                if k == "piezo_bending" and not any(self.section.off_reference(p)
                                                    for p in self.section.piezo):
                    continue
                out.append(k)
        return tuple(out)

    def unknown_groups(self) -> tuple[str, ...]:
        """The unknown groups per node (UNKNOWN_GROUPS) that exist in this plan."""
        groups = {"in-plane"} | ({"electric"} if self.electric else set()) | \
            (set() if self.in_plane else {"out-of-plane"})
        return tuple(g for g in UNKNOWN_GROUPS if g in groups)


def plan_effects(scene: Scene) -> EffectPlan:
    """The effects a scene calls for (SCENES.md 'Effects'), or its explicit ``effects``."""
    reasons: dict[str, str] = {}
    on: set[str] = set()
    for name, effect in EFFECTS.items():
        why = effect.ingredients(scene)
        if why:
            on.add(name)
            reasons[name] = "on: " + "; ".join(why)
        else:
            reasons[name] = effect.off(scene)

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
    groups = {g for e in effects for g in EFFECTS[e].unknowns}
    # out-of-plane ingredients need the out-of-plane unknowns even with bending left out
    # explicitly (a membrane under an out-of-plane load)
    in_plane = "out-of-plane" not in groups and not _bending_reasons(scene)
    return EffectPlan(effects, reasons, in_plane=in_plane, electric="electric" in groups,
                      section=scene_section(scene))


def _check_explicit(scene: Scene, explicit: set[str]) -> None:
    if "membrane" not in explicit:
        raise SceneError("effects", "membrane is required: without it the plate has no "
                         "in-plane stiffness", "effects including 'membrane'")
    if ("piezo" in explicit) != ("dielectric" in explicit):
        raise SceneError("effects", "piezo and dielectric go together: the potential needs "
                         "Gauss's law (dielectric) and the coupling (piezo) to mean anything",
                         "both or neither")
    if "membrane_bending" in explicit and not scene_section(scene).coupled:
        raise SceneError("effects", "membrane_bending is the coupling of an asymmetric "
                         "layer stack (B ≠ 0); this plate has B = 0",
                         "effects without membrane_bending")
    if "membrane_bending" in explicit and "bending" not in explicit:
        raise SceneError("effects", "membrane_bending couples the membrane to bending, "
                         "which effects = [...] leaves out", "add 'bending'")
    if "piezo" in explicit and not scene.is_piezoelectric:
        raise SceneError("effects", "piezo needs a piezoelectric material (d31, d32, "
                         "rel_permittivity)", "effects without piezo/dielectric")
    electric = [i for i, load in enumerate(scene.loads) if load.is_electric]
    if electric and "dielectric" not in explicit:
        raise SceneError("effects", f"load.{electric[0]} is electric but dielectric is not "
                         "in effects: the potential would have no equation",
                         "add 'piezo' and 'dielectric'")
    if scene.analysis in ("dynamic", "modal", "harmonic") and "inertia" not in explicit:
        raise SceneError("effects", f"a {scene.analysis} analysis needs inertia",
                         "add 'inertia'")
    if any(load.kind == "gravity" for load in scene.loads) and "gravity" not in explicit:
        raise SceneError("effects", "a gravity load needs the gravity effect", "add 'gravity'")
    if "dielectric" not in explicit:
        # without the electric field there are no potential unknowns to hold or report
        for i, bc in enumerate(scene.bcs):
            if bc.holds_any_potential:
                raise SceneError(f"bc.{i}.fix", f"bc.{i} holds the potential (phi), but "
                                 "effects = [...] leaves out the electric field (piezo, "
                                 "dielectric): there is no potential to hold",
                                 "add 'piezo' and 'dielectric' to effects, or fix mechanical "
                                 "components only")
        for i, probe in enumerate(scene.probes):
            if any(q.startswith("phi") for q in probe.quantities):
                raise SceneError(f"probe.{i}.quantities", f"probe {probe.name!r} reports the "
                                 "potential (phi), but effects = [...] leaves out the electric "
                                 "field (piezo, dielectric): there is no potential to report",
                                 "add 'piezo' and 'dielectric' to effects, or ux, uy, uz only")
