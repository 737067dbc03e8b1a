"""What a support holds: the nodal coordinates a ``[[bc]]`` fixes, node by node.

A support holds what the physical support holds and nothing more. Holding a node's slope
vectors ``r_x, r_y`` whole also fixes the membrane strain there (``ε0 = ½(r_α·r_β − δ_αβ)``),
which no real clamp does, so the presets hold (reference frame e_x, e_y, e_z of the flat
plate):

========================  ===========================================================
``pin``                   the position r
``clamp`` at a point      r, and the orientation: ``r_x·e_y = r_x·e_z = r_y·e_z = 0``
                          (stretches and shear at the point stay free)
``clamp`` along a line    r along the line (so also its tangential slope ``r_t``) and
                          no rotation about the line: ``r_m·e_z = 0``, ``m`` the in-plane
                          normal (``r_m·t``, shear at the wall, and ``r_m·m``, the
                          stretch across it, stay free)
``all``                   all 9 mechanical coordinates (strain held too)
``ground``                the potential φ = 0
a list                    the named components
========================  ===========================================================

A value held along a line is held between the nodes too only if its derivative along
the line is held, otherwise the Hermite interpolant bulges between the nodes. A node
holds the derivative along x (``r_x``, ``φ_x``) of a held value exactly when its x
neighbour is selected too, i.e. along a fully held element edge; the same along y. So a
partial line ``{ x = 0, y = [0, 0.05] }`` holds ``r_y`` on its nodes (its edges are held
whole) and a single node holds no derivative. For the flat rectangular reference every
condition above is a fixed value of one coordinate, so supports are eliminated.
"""

from __future__ import annotations

import numpy as np

from ..generated import catalog
from .dofs import ALL_COMPONENTS
from .mesh import PlateMesh

#: a node's coordinates, every field (the catalog's): r, r_x, r_y, then φ, φ_x, φ_y
COORDINATES = ALL_COMPONENTS
_SLOT = {name: i for i, name in enumerate(COORDINATES)}
#: the derivative along x / along y of each value coordinate (a slot -> a slot)
_ALONG_X = {_SLOT[v]: _SLOT[d] for v, d in catalog.ALONG["x"].items()}
_ALONG_Y = {_SLOT[v]: _SLOT[d] for v, d in catalog.ALONG["y"].items()}
_MECHANICAL = [_SLOT[c] for c in catalog.FIELDS["mechanical"]]


def selected_neighbours(mesh: PlateMesh, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each node of ``nodes``: is a neighbour along x (along y) selected too?"""
    grid = np.zeros((mesh.nx + 3, mesh.ny + 3), dtype=bool)  # padded by one on each side
    ij = mesh.grid_index[nodes] + 1
    grid[ij[:, 0], ij[:, 1]] = True
    along_x = grid[ij[:, 0] - 1, ij[:, 1]] | grid[ij[:, 0] + 1, ij[:, 1]]
    along_y = grid[ij[:, 0], ij[:, 1] - 1] | grid[ij[:, 0], ij[:, 1] + 1]
    return along_x, along_y


def held_coordinates(mesh: PlateMesh, nodes: np.ndarray, fix: str | tuple[str, ...]) -> np.ndarray:
    """(len(nodes), len(COORDINATES)) mask of the coordinates a support ``fix`` holds at
    ``nodes``."""
    along_x, along_y = selected_neighbours(mesh, nodes)
    held = np.zeros((nodes.size, len(COORDINATES)), dtype=bool)
    if fix == "all":
        held[:, _MECHANICAL] = True
        return held
    if fix == "clamp":
        values: tuple[str, ...] = ("ux", "uy", "uz")
        # orientation: no rotation about the in-plane axes, and about the normal at a point
        # (on a line, the held tangential slope already stops that rotation)
        held[:, _SLOT["rx_z"]] = held[:, _SLOT["ry_z"]] = True
        held[:, _SLOT["rx_y"]] = ~(along_x | along_y)
    elif fix == "pin":
        values = ("ux", "uy", "uz")
    elif fix == "ground":
        values = ("phi",)
    else:
        values = fix
    for name in values:
        slot = _SLOT[name]
        held[:, slot] = True
        if slot in _ALONG_X:
            held[along_x, _ALONG_X[slot]] = True
            held[along_y, _ALONG_Y[slot]] = True
    return held
