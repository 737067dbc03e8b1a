"""The peer problems in Exudyn (``ObjectANCFThinPlate``), written from Exudyn's public docs.

Each builder makes a flat rectangular plate [0, L] × [0, W] in the xy-plane from
``NodePointSlope12`` nodes (position, slope x, slope y) and ``ObjectANCFThinPlate``
elements (full 5×5 Gauss integration, ``useReducedOrderIntegration=0``), with
plane-stress membrane and bending coefficient matrices E h/(1−ν²)·C and
E h³/(12(1−ν²))·C. Supports are ``CoordinateConstraint`` objects to ground (Exudyn keeps
them as Lagrange multipliers; piezoancf eliminates clamped coordinates). Edge forces are
the work-consistent line load: per edge element, half the element's share at each of the
two Gauss points of the edge (exact for the cubic edge interpolation), as piezoancf's
``EdgeForce``. The sparse solver (``EigenSparse``) and one thread are used throughout.

Importing this module imports Exudyn's ``exudynCPPfast`` build (no range checks, AVX2),
the fastest one the wheel ships, unless ``EXUDYN_MODULE`` is already set.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

if "exudyn" not in sys.modules and "EXUDYN_MODULE" not in os.environ:
    sys.exudynFast = True  # type: ignore[attr-defined]  # documented switch in exudyn/__init__.py

import exudyn as exu  # noqa: E402
from exudyn import itemInterface as eii  # noqa: E402

GAUSS2 = (-1.0 / np.sqrt(3.0), 1.0 / np.sqrt(3.0))


@dataclass
class Plate:
    """An Exudyn plate mesh: node and element numbers in row-major order (x fastest)."""

    SC: Any
    mbs: Any
    length: float
    width: float
    nx: int
    ny: int
    nodes: list[int] = field(default_factory=list)
    elements: list[int] = field(default_factory=list)
    ground_marker: int | None = None

    def node(self, i: int, j: int) -> int:
        return self.nodes[i + j * (self.nx + 1)]

    def element(self, i: int, j: int) -> int:
        return self.elements[i + j * self.nx]

    def locate(self, x: float, y: float) -> tuple[int, list[float]]:
        """The element holding (x, y) and its unit local coordinates in [-1, 1]²."""
        dx, dy = self.length / self.nx, self.width / self.ny
        i = min(int(x / dx), self.nx - 1)
        j = min(int(y / dy), self.ny - 1)
        xi = 2.0 * (x - i * dx) / dx - 1.0
        eta = 2.0 * (y - j * dy) / dy - 1.0
        return self.element(i, j), [xi, eta, 0.0]

    def displacement(self, x: float, y: float) -> np.ndarray:
        elem, local = self.locate(x, y)
        return np.asarray(self.mbs.GetObjectOutputBody(elem, exu.OutputVariableType.Displacement,
                                                       localPosition=local), dtype=float)

    def position(self, x: float, y: float) -> np.ndarray:
        elem, local = self.locate(x, y)
        return np.asarray(self.mbs.GetObjectOutputBody(elem, exu.OutputVariableType.Position,
                                                       localPosition=local), dtype=float)


def build_plate(length: float, width: float, thickness: float, nx: int, ny: int, young: float,
                poisson: float, density: float = 0.0) -> Plate:
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    plate = Plate(SC, mbs, length, width, nx, ny)
    for j in range(ny + 1):
        for i in range(nx + 1):
            x, y = length * i / nx, width * j / ny
            plate.nodes.append(mbs.AddNode(eii.NodePointSlope12(
                referenceCoordinates=[x, y, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0])))
    c = np.array([[1.0, poisson, 0.0], [poisson, 1.0, 0.0], [0.0, 0.0, (1.0 - poisson) / 2.0]])
    d_strain = exu.Matrix3DList()
    d_strain.Append(young * thickness / (1.0 - poisson**2) * c)
    d_curv = exu.Matrix3DList()
    d_curv.Append(young * thickness**3 / (12.0 * (1.0 - poisson**2)) * c)
    for j in range(ny):
        for i in range(nx):
            n0 = plate.node(i, j)
            n1 = plate.node(i + 1, j)
            n2 = plate.node(i + 1, j + 1)
            n3 = plate.node(i, j + 1)
            plate.elements.append(mbs.AddObject(eii.ObjectANCFThinPlate(
                nodeNumbers=[n0, n1, n2, n3], thickness=[thickness], density=density,
                strainCoefficients=d_strain, curvatureCoefficients=d_curv,
                useReducedOrderIntegration=0)))
    return plate


def _ground_marker(plate: Plate) -> int:
    if plate.ground_marker is None:
        g = plate.mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        plate.ground_marker = plate.mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=g,
                                                                           coordinate=0))
    return plate.ground_marker


def fix_coordinates(plate: Plate, node: int, coordinates: range | list[int]) -> None:
    """Hold node coordinates (0-2 position, 3-5 slope x, 6-8 slope y) at their reference."""
    mg = _ground_marker(plate)
    for k in coordinates:
        m = plate.mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=int(k)))
        plate.mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[mg, m]))


def clamp_edge_x0(plate: Plate) -> None:
    for j in range(plate.ny + 1):
        fix_coordinates(plate, plate.node(0, j), range(9))


def edge_force_x_end(plate: Plate, force: tuple[float, float, float]) -> None:
    """Total force spread uniformly along x = L (consistent line load, 2 Gauss points)."""
    f = np.asarray(force, dtype=float) / (2.0 * plate.ny)
    for j in range(plate.ny):
        elem = plate.element(plate.nx - 1, j)
        for eta in GAUSS2:
            m = plate.mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=elem,
                                                           localPosition=[1.0, eta, 0.0]))
            plate.mbs.AddLoad(eii.LoadForceVector(markerNumber=m, loadVector=f.tolist()))


def gravity(plate: Plate, g: tuple[float, float, float]) -> None:
    for elem in plate.elements:
        m = plate.mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=elem))
        plate.mbs.AddLoad(eii.LoadMassProportional(markerNumber=m, loadVector=list(g)))


def settings(threads: int = 1) -> Any:
    s = exu.SimulationSettings()
    s.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    s.parallel.numberOfThreads = threads
    s.solution.file.write = False
    s.solution.sensors.writePeriod = 1e10
    return s


def _quiet(s: Any) -> None:
    s.staticSolver.verboseMode = 0
    s.timeIntegration.verboseMode = 0


def solve_static(plate: Plate, load_steps: int = 1, tolerance: float = 1e-8,
                 threads: int = 1) -> dict[str, Any]:
    """Full Newton (Jacobian every iteration), ``load_steps`` equal load increments.

    ``tolerance``: Exudyn's relative residual tolerance (its default, 1e-8; 1e-10 does not
    converge: the residual stalls at ~1e-9 of its start), absolute tolerance 1e-10 (default).
    """
    mbs = plate.mbs
    mbs.Assemble()
    s = settings(threads)
    _quiet(s)
    st = s.staticSolver
    st.numberOfLoadSteps = load_steps
    st.loadStepGeometric = False
    st.adaptiveStep = True
    st.newton.useModifiedNewton = False
    st.newton.relativeTolerance = tolerance
    st.newton.absoluteTolerance = 1e-10
    st.newton.maxIterations = 50
    st.newton.numericalDifferentiation.forODE2 = False
    start = time.perf_counter()
    ok = mbs.SolveStatic(s)
    wall = time.perf_counter() - start
    solver = mbs.sys["staticSolver"]
    it = solver.it
    return {"converged": bool(ok), "wall_s": wall, "newton_iterations": int(it.newtonStepsCount),
            "jacobians": int(it.newtonJacobiCount), "load_steps": load_steps,
            "coordinates": int(mbs.systemData.NumberOfCoordinates()[0]) if hasattr(
                mbs.systemData, "NumberOfCoordinates") else None}


def solve_dynamic(plate: Plate, t_end: float, dt: float, rho_inf: float, probe: tuple[float, float],
                  sample_every: float = 0.1, tolerance: float = 1e-8, modified: bool = False,
                  threads: int = 1) -> dict[str, Any]:
    """Generalized-α (index 3), ``dt`` fixed; the probe position sampled every ``sample_every``.

    ``modified``: Exudyn's default modified Newton (Jacobian kept across steps while the
    iteration contracts); otherwise full Newton (Jacobian every iteration).
    """
    mbs = plate.mbs
    elem, local = plate.locate(*probe)
    samples = max(1, int(round(t_end / sample_every)))
    times: list[float] = []
    positions: list[list[float]] = []
    sens = mbs.AddSensor(eii.SensorBody(bodyNumber=elem, localPosition=local, storeInternal=True,
                                        outputVariableType=exu.OutputVariableType.Position,
                                        writeToFile=False))
    mbs.Assemble()
    s = settings(threads)
    _quiet(s)
    ti = s.timeIntegration
    ti.endTime = t_end
    ti.numberOfSteps = int(round(t_end / dt))
    ti.generalizedAlpha.spectralRadius = rho_inf
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.useModifiedNewton = modified
    ti.newton.relativeTolerance = tolerance
    ti.newton.absoluteTolerance = 1e-12
    ti.newton.numericalDifferentiation.forODE2 = False
    ti.adaptiveStep = False
    s.solution.sensors.writePeriod = dt
    start = time.perf_counter()
    ok = mbs.SolveDynamic(s)
    wall = time.perf_counter() - start
    solver = mbs.sys["dynamicSolver"]
    data = np.asarray(mbs.GetSensorStoredData(sens))
    for k in range(samples + 1):
        t = k * sample_every
        row = int(np.argmin(np.abs(data[:, 0] - t)))
        times.append(float(data[row, 0]))
        positions.append(data[row, 1:4].tolist())
    it = solver.it
    return {"converged": bool(ok), "wall_s": wall, "steps": int(round(t_end / dt)),
            "newton_iterations": int(it.newtonStepsCount), "jacobians": int(it.newtonJacobiCount),
            "times": times, "positions": positions}


def cantilever(length: float, width: float, thickness: float, nx: int, ny: int, young: float,
               poisson: float, force: float, load_steps: int = 1,
               tolerance: float = 1e-8) -> dict[str, Any]:
    """Clamped at x = 0, total force ``force`` along +z on x = L; tip at (L, W/2)."""
    t0 = time.perf_counter()
    plate = build_plate(length, width, thickness, nx, ny, young, poisson)
    clamp_edge_x0(plate)
    edge_force_x_end(plate, (0.0, 0.0, force))
    setup = time.perf_counter() - t0
    out = solve_static(plate, load_steps, tolerance)
    out["setup_s"] = setup
    out["tip"] = plate.displacement(length, width / 2.0).tolist()
    out["corner"] = plate.displacement(length, width).tolist()
    out["version"] = exu.__version__
    return out


def pendulum(size: float, thickness: float, n: int, young: float, poisson: float,
             density: float, t_end: float, dt: float, rho_inf: float,
             modified: bool = False, tolerance: float = 1e-8,
             sample_every: float = 0.1) -> dict[str, Any]:
    """Corner (0, 0) on a spherical joint (position held, slopes free), gravity −z;
    ``tolerance``: Newton's relative residual tolerance (Exudyn's default 1e-8)."""
    t0 = time.perf_counter()
    plate = build_plate(size, size, thickness, n, n, young, poisson, density)
    fix_coordinates(plate, plate.node(0, 0), range(3))
    gravity(plate, (0.0, 0.0, -9.81))
    setup = time.perf_counter() - t0
    out = solve_dynamic(plate, t_end, dt, rho_inf, probe=(size, size), modified=modified,
                        tolerance=tolerance, sample_every=sample_every)
    out["newton"] = "modified" if modified else "full"
    out["setup_s"] = setup
    out["version"] = exu.__version__
    return out
