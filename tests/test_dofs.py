"""The unknowns' numbering from the generated catalog's fields (runtime/dofs.py), and the
catalog as the one source of the effect list and the layer constants."""

from __future__ import annotations

import numpy as np
import pytest

from piezoancf.fem.dofs import ALL_COMPONENTS, DofMap
from piezoancf.fem.mesh import PlateMesh
from piezoancf.generated import catalog
from piezoancf.physics.effects import ORDER
from piezoancf.scene.materials import EPSILON_0, PVDF
from piezoancf.scene.schema import EFFECTS, LAMINATE_ONLY_EFFECTS, Plate

MESH = PlateMesh.from_plate(Plate(length=0.2, width=0.1, thickness=1e-3, mesh=(3, 2)))


def test_fields_interleave_node_by_node():
    """A node's 9 position coordinates (r, r_x, r_y) then its 3 potential ones; an element's
    e_P is its 4 nodes' 9 in local order, e_E their 3 (FORMULATION §1)."""
    assert ALL_COMPONENTS == ("ux", "uy", "uz", "rx_x", "rx_y", "rx_z", "ry_x", "ry_y", "ry_z",
                              "phi", "phi_x", "phi_y")
    both = DofMap(MESH.n_nodes, MESH.elements, ("electric", "mechanical"))
    assert both.fields == ("mechanical", "electric") and both.per_node == 12
    nodes = MESH.elements
    expected_mech = (12 * nodes[:, :, None] + np.arange(9)).reshape(-1, 36)
    expected_elec = (12 * nodes[:, :, None] + 9 + np.arange(3)).reshape(-1, 12)
    np.testing.assert_array_equal(both.element_dofs("mechanical"), expected_mech)
    np.testing.assert_array_equal(both.element_dofs("electric"), expected_elec)
    assert both.dofs(5, "phi_y") == 5 * 12 + 11
    mech = DofMap(MESH.n_nodes, MESH.elements, ("mechanical",))
    assert mech.per_node == 9 and not mech.has("electric")
    np.testing.assert_array_equal(mech.element_dofs("mechanical"),
                                  (9 * nodes[:, :, None] + np.arange(9)).reshape(-1, 36))
    x = np.arange(both.size, dtype=float)
    np.testing.assert_array_equal(both.nodal(x, "electric")[3], 12 * 3 + 9 + np.arange(3))
    with pytest.raises(ValueError, match="unknown field"):
        DofMap(MESH.n_nodes, MESH.elements, ("thermal",))


def test_catalog_declares_the_slopes_of_each_value():
    assert catalog.ALONG["x"] == {"ux": "rx_x", "uy": "rx_y", "uz": "rx_z", "phi": "phi_x"}
    assert catalog.ALONG["y"] == {"ux": "ry_x", "uy": "ry_y", "uz": "ry_z", "phi": "phi_y"}
    assert catalog.OUT_OF_PLANE["mechanical"] == ("uz", "rx_z", "ry_z")
    assert catalog.NODES_PER_ELEMENT * len(catalog.NODAL_SLOTS) == catalog.SHAPE_FUNCTIONS


def test_effect_list_has_one_source():
    """The catalog's effects, with the laminate-only ones (membrane_bending) after bending."""
    assert EFFECTS == ORDER
    assert tuple(e for e in EFFECTS if e not in LAMINATE_ONLY_EFFECTS) == tuple(catalog.PHYSICS)
    assert EFFECTS.index("membrane_bending") == EFFECTS.index("bending") + 1


def test_layer_constants_are_the_formulation_s():
    """FORMULATION §4, written out here: ē31 = E(d31 + ν d32)/(1−ν²), ē32 likewise,
    χ^T = ε_r ε_0, χ̄33 = χ^T − (d31 ē31 + d32 ē32); the runtime's Material reads the
    catalog's generated expressions (the kernels' own)."""
    m = PVDF
    c = m.young / (1 - m.poisson**2)
    e31, e32 = c * (m.d31 + m.poisson * m.d32), c * (m.d32 + m.poisson * m.d31)
    chi_t = m.rel_permittivity * 8.8541878128e-12
    assert EPSILON_0 == 8.8541878128e-12
    assert m.e31 == pytest.approx(e31, rel=1e-15) and m.e32 == pytest.approx(e32, rel=1e-15)
    assert m.chi_T == pytest.approx(chi_t, rel=1e-15)
    assert m.chi33_bar == pytest.approx(chi_t - (m.d31 * e31 + m.d32 * e32), rel=1e-14)
