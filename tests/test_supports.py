"""What each support holds (FORMULATION §12), node by node and in the solved physics."""

from __future__ import annotations

import numpy as np
import pytest

import piezoancf as pz
from piezoancf.fem.assembly import Problem
from piezoancf.fem.mesh import PlateMesh
from piezoancf.fem.supports import COORDINATES, held_coordinates
from piezoancf.scene.schema import Plate, Selection, load_scene_dict
from piezoancf.solvers.static import solve_static

MESH = PlateMesh.from_plate(Plate(length=0.1, width=0.1, thickness=1e-3, mesh=(4, 4)))


def held(sel: Selection, fix) -> dict[tuple[float, float], set[str]]:
    nodes = MESH.select_nodes(sel, "at")
    mask = held_coordinates(MESH, nodes, fix)
    return {tuple(np.round(MESH.nodes[n], 12)): {COORDINATES[c] for c in np.flatnonzero(m)}
            for n, m in zip(nodes, mask, strict=True)}


def test_point_clamp_holds_position_and_orientation():
    [(_, names)] = held(Selection(x=0.0, y=0.0), "clamp").items()
    # r_x·e_y = r_x·e_z = r_y·e_z = 0: no rotation; r_x·e_x, r_y·e_x, r_y·e_y (the strain) free
    assert names == {"ux", "uy", "uz", "rx_y", "rx_z", "ry_z"}


def test_line_clamp_holds_seven_per_node():
    along_y = held(Selection(x=0.0), "clamp")
    assert len(along_y) == 5
    for names in along_y.values():  # r, r_y (the tangent), r_x·e_z (no rotation about y)
        assert names == {"ux", "uy", "uz", "ry_x", "ry_y", "ry_z", "rx_z"}
    for names in held(Selection(y=0.1), "clamp").values():
        assert names == {"ux", "uy", "uz", "rx_x", "rx_y", "rx_z", "ry_z"}


def test_partial_line_holds_the_tangent_only_along_fully_held_edges():
    # y = [0, 0.05] on x = 0: the nodes y = 0, 0.025, 0.05 and the two element edges between
    part = held(Selection(x=0.0, y=(0.0, 0.05)), "pin")
    assert sorted(part) == [(0.0, 0.0), (0.0, 0.025), (0.0, 0.05)]
    for names in part.values():
        assert names == {"ux", "uy", "uz", "ry_x", "ry_y", "ry_z"}
    # a range that catches one node holds no derivative: it is a point
    [(_, single)] = held(Selection(x=0.0, y=(0.01, 0.03)), "pin").items()
    assert single == {"ux", "uy", "uz"}


def test_region_clamp_holds_everything_and_presets():
    for names in held(Selection(x=(0.0, 0.025), y=(0.0, 0.025)), "clamp").values():
        assert names == set(COORDINATES[:9])
    for names in held(Selection(x=0.0, y=0.05), "all").values():
        assert names == set(COORDINATES[:9])
    for names in held(Selection(y=0.0), "ground").values():
        assert names == {"phi", "phi_x"}
    for names in held(Selection(x=0.1), ("uz",)).values():
        assert names == {"uz", "ry_z"}


def square_plate(bc: dict, load: dict, mesh=(4, 4)) -> dict:
    return {"material": {"young": 1e7, "poisson": 0.3},
            "plate": {"length": 0.1, "width": 0.1, "thickness": 1e-3, "mesh": list(mesh)},
            "bc": [bc], "load": [load]}


def test_a_partial_line_clamp_holds_its_whole_segment():
    """A clamp on part of an edge holds the plate all along the segment, between the nodes
    too (the Hermite interpolant would bulge there if the tangent were free); beyond the
    segment the edge moves."""
    scene = load_scene_dict(square_plate(
        {"at": {"x": 0.0, "y": [0.0, 0.05]}, "fix": "clamp"},
        {"kind": "edge_force", "at": {"x": 0.1}, "force": [0.0, 0.0, 1e-4]}))
    problem = Problem(scene)
    x = solve_static(problem).steps[-1].x
    q, _ = problem.nodal(x)
    ref = problem.mesh.reference_coordinates()
    scale = np.max(np.abs(q - ref)[:, 2])
    for y in np.linspace(0.0, 0.05, 11):
        elem, xi, eta = problem.mesh.locate(0.0, y)
        u = problem.mesh.evaluate(q, elem, xi, eta) - problem.mesh.evaluate(ref, elem, xi, eta)
        assert np.max(np.abs(u)) <= 1e-12 * scale, y
    elem, xi, eta = problem.mesh.locate(0.0, 0.0875)
    u = problem.mesh.evaluate(q, elem, xi, eta) - problem.mesh.evaluate(ref, elem, xi, eta)
    assert abs(u[2]) > 1e-3 * scale


def test_line_clamp_leaves_the_strain_free_and_fix_all_pins_it():
    """Under an in-plane traction with ν > 0 the plate contracts across; a line clamp leaves
    the stretch across the wall free (r_x·e_x ≠ 1 on x = 0), `all` holds it at 1."""
    load = {"kind": "edge_traction", "at": {"x": 0.1}, "traction": [1e5, 0.0, 0.0]}
    stretch = {}
    for fix in ("clamp", "all"):
        problem = Problem(load_scene_dict(square_plate({"at": {"x": 0.0}, "fix": fix}, load)))
        q, _ = problem.nodal(solve_static(problem).steps[-1].x)
        wall = np.isclose(problem.mesh.nodes[:, 0], 0.0)
        stretch[fix] = q[wall, 3] - 1.0  # r_x·e_x − 1 ≈ ε_xx at the wall
    # the wall holds ε_yy = 0, so ε_xx = σ_xx (1 − ν²)/E there: 9.1e-3 for σ_xx equal to the
    # mean traction; measured 8.6e-3 in the middle, where σ_xx is a few % below the mean
    # (it concentrates at the corners)
    middle = stretch["clamp"][stretch["clamp"].size // 2]
    assert middle == pytest.approx(1e5 * (1 - 0.3**2) / 1e7, rel=0.1)
    np.testing.assert_array_equal(stretch["all"], 0.0)


def test_model_api_clamp_and_fix_all():
    model = pz.Model()
    plate = model.add_plate(size=(0.1, 0.1), thickness=1e-3, mesh=(2, 2),
                            material={"young": 1e7, "poisson": 0.3})
    model.clamp(plate.node(0.0, 0.0))
    model.fix_all(plate.edge(x=0.1))
    model.fix(plate.edge(y=0.1), "all")
    bcs = model.to_dict()["bc"]
    assert [bc["fix"] for bc in bcs] == ["clamp", "all", "all"]
    with pytest.raises(pz.SceneError, match="'all'"):
        model.fix(plate.node(0.0, 0.0), "everything")
