"""Physical-validity warnings: results the model computes but the device would not survive,
or that lie outside what its laws are meant for; and inputs it accepts but does not use.

They are warnings, not errors: the computed state is the model's exact answer, and a user
studying the model (a voltage far beyond breakdown to curl a strip, say) may want it.

- **Field against the poling beyond the coercive field**: the layer would depolarise (the
  model keeps the poling). **Any field beyond the breakdown field**: the layer would arc.
  The field of a d31 layer is `E3 = −p φ/h` along its poling axis; of a d33-mode ply,
  `−φ/pitch` along the fibres. Limits come from the material keys `coercive_field` and
  `breakdown_field`.
- **Membrane strain beyond STRAIN_LIMIT** at a node: the Saint Venant–Kirchhoff and
  linear piezoelectric laws are meant for moderate strains (the bending strain at the
  faces is not included).
- **Accepted but unused**: a `d33` given for a d31-mode material (no thickness strain in
  a thin plate; a packaged material's datasheet value is not reported).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..fem.dofs import nodal_slots
from ..scene.materials import MATERIALS, Material, OrthotropicMaterial
from ..scene.schema import Scene

if TYPE_CHECKING:
    from ..fem.assembly import Problem

#: the membrane strain beyond which a warning says the material laws are stretched
STRAIN_LIMIT = 0.02


def input_warnings(scene: Scene) -> list[str]:
    """Keys the scene gives that the model does not use."""
    out = []
    materials: list[tuple[str, Material | OrthotropicMaterial]] = (
        [("material", scene.material)] if scene.material is not None else
        [(f"layer.{k}.material", layer.material) for k, layer in enumerate(scene.layers)])
    for key, material in materials:
        d33_mode = isinstance(material, OrthotropicMaterial) and material.mode == "d33"
        packaged = MATERIALS.get(material.name) == material  # its datasheet lists d33
        if material.d33 is not None and not d33_mode and not packaged:
            out.append(f"{key}.d33 is accepted but unused: a thin plate has no thickness "
                       "strain (only a d33-mode ply uses d33)")
    return out


def _layers(problem: Problem) -> list[tuple[str, Material | OrthotropicMaterial, int, float]]:
    """(name, material, poling, the length the potential drops over) per potential field."""
    scene, out = problem.scene, []
    for layer in problem.section.piezo:
        if not scene.layers:
            assert scene.material is not None
            out.append(("", scene.material, 1, scene.plate.thickness))
            continue
        ply = scene.layers[layer.index]
        material = ply.material
        if isinstance(material, OrthotropicMaterial) and material.mode == "d33":
            out.append((layer.name, material, 1, material.pitch or ply.thickness))
        else:
            out.append((layer.name, material, ply.poling or 1, ply.thickness))
    return out


def state_warnings(problem: Problem, states: list[np.ndarray]) -> list[str]:
    """Fields and strains beyond the limits, over the given states (worst values)."""
    out = []
    per_state = [layer_fields(problem, x) for x in states]
    for name, material, _, _ in _layers(problem):
        if not per_state or name not in per_state[0]:
            continue
        fields = np.array([f[name] for f in per_state])
        which = f"layer {name}" if name else "the plate"
        worst = float(np.max(np.abs(fields)))
        if material.breakdown_field is not None and worst > material.breakdown_field:
            out.append(f"{which}: a field of {worst / 1e6:.4g} MV/m exceeds the breakdown field "
                       f"of {material.name} ({material.breakdown_field / 1e6:.4g} MV/m): the "
                       "layer would arc through")
        against = float(np.max(-fields))
        if material.coercive_field is not None and against > material.coercive_field:
            out.append(f"{which}: a field of {against / 1e6:.4g} MV/m against the poling exceeds "
                       f"the coercive field of {material.name} "
                       f"({material.coercive_field / 1e6:.4g} MV/m): the layer would "
                       "depolarise (the model keeps its poling)")
    strain = max((_membrane_strain(problem, x) for x in states), default=0.0)
    if strain > STRAIN_LIMIT:
        out.append(f"a membrane strain of {100 * strain:.3g} % exceeds {100 * STRAIN_LIMIT:g} %: "
                   "the linear material laws are meant for moderate strains")
    return out


def layer_fields(problem: Problem, x: np.ndarray) -> dict[str, np.ndarray]:
    """Each potential field's electric field along its poling axis at the nodes (V/m),
    by layer name ("" for a plate of one [material]): E3 = −p φ/h, or −φ/pitch along the
    fibres of a d33-mode ply."""
    potentials = problem.layer_potentials(x)
    return {name: -poling * potentials[name][:, 0] / length
            for name, _, poling, length in _layers(problem) if name in potentials}


def membrane_strains(problem: Problem, x: np.ndarray) -> np.ndarray:
    """(n_nodes, 3) Green–Lagrange membrane strain of the reference surface at the nodes:
    ε_xx = ½(r_x·r_x − 1), ε_yy = ½(r_y·r_y − 1), γ_xy = r_x·r_y."""
    q, _ = problem.nodal(x)
    _, r_x, r_y = nodal_slots(q)
    return np.column_stack([0.5 * (np.einsum("ij,ij->i", r_x, r_x) - 1.0),
                            0.5 * (np.einsum("ij,ij->i", r_y, r_y) - 1.0),
                            np.einsum("ij,ij->i", r_x, r_y)])


def _membrane_strain(problem: Problem, x: np.ndarray) -> float:
    """The largest membrane strain component at the nodes."""
    return float(np.max(np.abs(membrane_strains(problem, x))))
