"""The state a modal or harmonic analysis is linearised about, and its matrices (FORMULATION §16).

About the reference (the unloaded plate) or about the static solution of the scene's static
loads (``about = "static"``). The stiffness is the generated exact Jacobian of the residual
there (``Problem.residual_and_jacobian``: the coupled tangent with the electric rows and the
joints' multiplier rows, the loads' own stiffness included); the mass is the constant mass
matrix on the same unknowns, zero on the potentials and the multipliers.
"""

from __future__ import annotations

import time
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from ..errors import SceneError, SolveError
from ..fem.assembly import Problem
from .static import StaticResult, solve_static


@dataclass
class Linearisation:
    """K and M over the Newton unknowns (the free ones, then the multipliers) at a state."""

    problem: Problem
    about: str  # "reference" or "static"
    x: np.ndarray  # the state (full coordinates), prescribed potentials applied
    lam: np.ndarray  # its multipliers
    scales: dict[int, float]  # the loads' values at the state
    stiffness: sps.csr_matrix
    mass: sps.csr_matrix
    electric: np.ndarray  # per Newton unknown: a potential (bool)
    static: StaticResult | None = None  # the static solve of about = "static"
    seconds: float = 0.0

    @property
    def size(self) -> int:
        return self.stiffness.shape[0]

    def full(self, v: np.ndarray) -> np.ndarray:
        """A vector of Newton unknowns (real or complex) as an increment of the full
        coordinates (tied coordinates following their masters, prescribed ones 0)."""
        p = self.problem
        if np.iscomplexobj(v):
            return self.full(v.real) + 1j * self.full(v.imag)
        return p.constraints.expand(np.zeros(p.n_full), v[:p.free.size])


def free_mass(problem: Problem) -> sps.csr_matrix:
    """The mass matrix on the Newton unknowns: the free coordinates' block, zero rows and
    columns for the multipliers (and the potentials, which carry no mass)."""
    from .genalpha import mass_matrix

    if problem.constraints.has_ties and \
            np.any(~problem.is_electric_dof[problem.constraints.dependent]):
        raise SolveError("linearised set-up", "mechanical coordinates tied to global "
                         "unknowns carry mass the linearised analyses do not reduce")
    full = mass_matrix(problem).tocsr()
    free = problem.free
    m = full[free][:, free]
    if problem.n_mult:
        m = sps.block_diag([m, sps.csr_matrix((problem.n_mult, problem.n_mult))])
    m = sps.csr_matrix(m)
    m.sort_indices()
    return m


def linearise(problem: Problem, about: str, static_loads: Collection[int] | None = None,
              quiet_sources: Collection[str] = ()) -> Linearisation:
    """K and M about the reference or (``about = "static"``) about the static solution of
    the loads ``static_loads`` (default: all of the scene's loads) and of the voltage
    sources except ``quiet_sources`` ("circuit.j", held at 0 V there: they excite)."""
    start = time.perf_counter()
    loads = range(len(problem.scene.loads))
    applied = set(loads if static_loads is None else static_loads)
    static = None
    if about == "static":
        net = problem.network
        if net is not None and net.has_resistors:  # its conductor would float at DC
            j = net.branches[int(net.resistors[0])].index
            raise SceneError(f"circuit.{j}", "a linearisation about the static state with a "
                             "resistor is not modelled (the resistor's short at equilibrium "
                             "would need another set of held potentials)",
                             "about = \"reference\", or the resistor left out")
        static = solve_static(problem, only=applied, quiet_sources=quiet_sources)
        x, lam = static.steps[-1].x, static.steps[-1].lam
        scales = problem.load_scales(1.0, only=applied, quiet=quiet_sources)
    else:
        scales = {i: 0.0 for i in loads}
        x = problem.prescribed(problem.reference_state(), scales)
        lam = np.zeros(problem.n_mult)
    x = problem.prescribed(x.copy(), scales)
    _, k = problem.residual_and_jacobian(x, lam, scales)
    electric = np.concatenate([problem.free_is_electric, np.zeros(problem.n_mult, bool)])
    return Linearisation(problem, about, x, lam, scales, k, free_mass(problem), electric,
                         static, time.perf_counter() - start)


def restrict(matrix: sps.csr_matrix, keep: np.ndarray) -> sps.csr_matrix:
    """The rows and columns ``keep`` (a mask) of a square matrix."""
    index = np.flatnonzero(keep)
    out = matrix[index][:, index].tocsr()
    out.sort_indices()
    return out


def restrict_ordering(ordering: np.ndarray | None, keep: np.ndarray) -> np.ndarray | None:
    """A fill-reducing ordering of all unknowns, restricted to ``keep`` and renumbered."""
    if ordering is None:
        return None
    new = np.cumsum(keep) - 1
    return new[ordering[keep[ordering]]]
