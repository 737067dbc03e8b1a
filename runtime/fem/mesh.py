"""Structured rectangular plate meshes: nodes, elements, selections, point location."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..errors import SceneError
from ..generated import catalog, shape
from ..scene.schema import Plate, Selection

# Local element edges: name -> (local node pair, running local coordinate)
LOCAL_EDGES = {"eta0": (0, 1), "xi1": (1, 2), "eta1": (3, 2), "xi0": (0, 3)}


@dataclass(frozen=True)
class PlateMesh:
    """nx × ny equal elements over [0, length] × [0, width] (reference coordinates).

    Nodes are numbered along the shorter side first, so the half-bandwidth of the global
    matrix stays about (shorter side nodes + 1) × unknowns per node.
    """

    length: float
    width: float
    thickness: float
    nx: int
    ny: int
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_plate(cls, plate: Plate) -> PlateMesh:
        return cls(plate.length, plate.width, plate.thickness, plate.mesh[0], plate.mesh[1],
                   tuple(plate.origin))

    @property
    def dx(self) -> float:
        return self.length / self.nx

    @property
    def dy(self) -> float:
        return self.width / self.ny

    @property
    def n_nodes(self) -> int:
        return (self.nx + 1) * (self.ny + 1)

    @property
    def n_elements(self) -> int:
        return self.nx * self.ny

    def node_id(self, i: np.ndarray | int, j: np.ndarray | int) -> np.ndarray:
        """Node at grid position (i along x, j along y)."""
        if self.ny <= self.nx:
            return np.asarray(j) + (self.ny + 1) * np.asarray(i)
        return np.asarray(i) + (self.nx + 1) * np.asarray(j)

    @cached_property
    def grid_index(self) -> np.ndarray:
        """(n_nodes, 2) grid position (i, j) of each node."""
        ii, jj = np.meshgrid(np.arange(self.nx + 1), np.arange(self.ny + 1), indexing="ij")
        out = np.zeros((self.n_nodes, 2), dtype=int)
        out[self.node_id(ii.ravel(), jj.ravel())] = np.stack([ii.ravel(), jj.ravel()], axis=1)
        return out

    @cached_property
    def nodes(self) -> np.ndarray:
        """(n_nodes, 2) reference coordinates x, y."""
        return self.grid_index * np.array([self.dx, self.dy])

    @cached_property
    def elements(self) -> np.ndarray:
        """(n_elements, 4) node ids, local order (0,0), (1,0), (1,1), (0,1)."""
        ii, jj = np.meshgrid(np.arange(self.nx), np.arange(self.ny), indexing="ij")
        i, j = ii.ravel(), jj.ravel()
        return np.stack([self.node_id(i, j), self.node_id(i + 1, j),
                         self.node_id(i + 1, j + 1), self.node_id(i, j + 1)], axis=1)

    @cached_property
    def element_grid(self) -> np.ndarray:
        ii, jj = np.meshgrid(np.arange(self.nx), np.arange(self.ny), indexing="ij")
        return np.stack([ii.ravel(), jj.ravel()], axis=1)

    def nested_dissection(self, leaf: int = 3) -> np.ndarray:
        """Node ids in geometric nested-dissection order (separator lines last).

        A fill-reducing ordering for the sparse factorization: measured on 4.1 at 40×40,
        SuperLU's own COLAMD ordering fills 12 M entries (2.3 s), this one 5.8 M (0.23 s).
        """
        order: list[tuple[int, int]] = []

        def split(i0: int, i1: int, j0: int, j1: int) -> None:
            if i1 - i0 + 1 <= leaf or j1 - j0 + 1 <= leaf:
                order.extend((i, j) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1))
            elif i1 - i0 >= j1 - j0:
                m = (i0 + i1) // 2
                split(i0, m - 1, j0, j1)
                split(m + 1, i1, j0, j1)
                order.extend((m, j) for j in range(j0, j1 + 1))
            else:
                m = (j0 + j1) // 2
                split(i0, i1, j0, m - 1)
                split(i0, i1, m + 1, j1)
                order.extend((i, m) for i in range(i0, i1 + 1))

        split(0, self.nx, 0, self.ny)
        grid = np.array(order)
        return self.node_id(grid[:, 0], grid[:, 1])

    def reference_coordinates(self) -> np.ndarray:
        """(n_nodes, mechanical coordinates) of the flat reference: r, r_x = e_x, r_y = e_y."""
        names = catalog.FIELDS["mechanical"]
        q = np.zeros((self.n_nodes, len(names)))
        q[:, names.index("ux")] = self.origin[0] + self.nodes[:, 0]
        q[:, names.index("uy")] = self.origin[1] + self.nodes[:, 1]
        q[:, names.index("uz")] = self.origin[2]
        q[:, names.index(catalog.ALONG["x"]["ux"])] = 1.0
        q[:, names.index(catalog.ALONG["y"]["uy"])] = 1.0
        return q

    @property
    def tolerance(self) -> float:
        return 1e-6 * min(self.dx, self.dy)

    def _match(self, values: np.ndarray, coord, size: float) -> np.ndarray:
        if coord is None:
            return np.ones(values.shape, dtype=bool)
        tol = 1e-6 * size
        if isinstance(coord, (tuple, list)):
            return (values >= coord[0] - tol) & (values <= coord[1] + tol)
        return np.abs(values - coord) <= tol

    def select_nodes(self, sel: Selection, key: str) -> np.ndarray:
        """Node ids matching a selection; no match is an error naming ``key``."""
        mask = self._match(self.nodes[:, 0], sel.x, self.dx) & \
            self._match(self.nodes[:, 1], sel.y, self.dy)
        ids = np.flatnonzero(mask)
        if ids.size == 0:
            raise SceneError(key, f"selection {describe(sel)} matches no node of the "
                             f"{self.nx}×{self.ny} mesh",
                             f"node lines at x = k·{self.dx:g}, y = k·{self.dy:g}")
        return ids

    def select_elements(self, region: Selection | None, key: str) -> np.ndarray:
        """Elements whose centre lies in the region (``None``: all)."""
        if region is None:
            return np.arange(self.n_elements)
        centres = (self.element_grid + 0.5) * np.array([self.dx, self.dy])

        def inside(values, coord, h):
            if coord is None:
                return np.ones(values.shape, dtype=bool)
            lo, hi = coord if isinstance(coord, (tuple, list)) else (coord, coord)
            return (values >= lo - 0.5 * h) & (values <= hi + 0.5 * h) if lo == hi else \
                (values >= lo) & (values <= hi)

        mask = inside(centres[:, 0], region.x, self.dx) & inside(centres[:, 1], region.y, self.dy)
        ids = np.flatnonzero(mask)
        if ids.size == 0:
            raise SceneError(key, f"region {describe(region)} contains no element centre",
                             "a range covering at least one element")
        return ids

    def edge_elements(self, sel: Selection, key: str) -> tuple[np.ndarray, str]:
        """Elements along a boundary edge and the local edge name they share with it."""
        tol_x, tol_y = 1e-6 * self.dx, 1e-6 * self.dy
        g = self.element_grid
        if sel.x is not None and sel.y is None:
            if abs(sel.x) <= tol_x:
                return np.flatnonzero(g[:, 0] == 0), "xi0"
            if abs(sel.x - self.length) <= tol_x:
                return np.flatnonzero(g[:, 0] == self.nx - 1), "xi1"
        if sel.y is not None and sel.x is None:
            if abs(sel.y) <= tol_y:
                return np.flatnonzero(g[:, 1] == 0), "eta0"
            if abs(sel.y - self.width) <= tol_y:
                return np.flatnonzero(g[:, 1] == self.ny - 1), "eta1"
        raise SceneError(key, f"{describe(sel)} is not a boundary edge of the plate",
                         f"{{ x = 0 }}, {{ x = {self.length:g} }}, {{ y = 0 }} or "
                         f"{{ y = {self.width:g} }}")

    @lru_cache(maxsize=256)  # noqa: B019 (meshes are few, immutable and long-lived)
    def _point_table(self, xi: float, eta: float) -> np.ndarray:
        """Shape table (6, 12) at one point; probes ask for the same points every step."""
        return shape.table(np.array([xi]), np.array([eta]), self.dx, self.dy)[0]

    def locate(self, x: float, y: float, key: str = "probe") -> tuple[int, float, float]:
        """(element, xi, eta) of a reference point; outside the plate is an error."""
        tol = 1e-9 * max(self.length, self.width)
        if not (-tol <= x <= self.length + tol and -tol <= y <= self.width + tol):
            raise SceneError(key, f"point ({x:g}, {y:g}) is outside the plate",
                             f"x in [0, {self.length:g}], y in [0, {self.width:g}]")
        i = min(max(int(np.floor(x / self.dx)), 0), self.nx - 1)
        j = min(max(int(np.floor(y / self.dy)), 0), self.ny - 1)
        element = int(np.flatnonzero((self.element_grid[:, 0] == i) &
                                     (self.element_grid[:, 1] == j))[0])
        return element, x / self.dx - i, y / self.dy - j

    def evaluate(self, field: np.ndarray, element: int, xi: float, eta: float,
                 row: int = 0) -> np.ndarray:
        """Interpolate nodal coordinates (n_nodes, 3k) at a point: value (row 0) or derivative."""
        tab = self._point_table(xi, eta)[row]
        nodal = field[self.elements[element]]  # (nodes, slots × k): node by node
        coeffs = nodal.reshape(catalog.SHAPE_FUNCTIONS, -1)  # (shape functions, k)
        return tab @ coeffs


def describe(sel: Selection) -> str:
    parts = []
    for name in ("x", "y"):
        value = getattr(sel, name)
        if value is None:
            continue
        parts.append(f"{name} = [{value[0]:g}, {value[1]:g}]" if isinstance(value, (tuple, list))
                     else f"{name} = {value:g}")
    return "{ " + ", ".join(parts) + " }"
