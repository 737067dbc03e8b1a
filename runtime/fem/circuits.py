"""The passive branches of a scene's circuit: resistors and capacitors (FORMULATION §14).

Each branch j runs from conductor a to conductor b (or ground) and sees the voltage
``v_j = P_a − P_b``: ``v = A x`` with A the branch–coordinate incidence (+1 at P_a, −1 at
P_b). Let ``s_j`` be the charge that has passed through branch j from a to b since t = 0.
Kirchhoff's current law at a conductor c, with its charge ``Q_c = −∂Π/∂P_c``, is
``Q_c + (Aᵀ s)_c = Q_c(0)``, and so its Newton row is ``∂Π/∂P_c − (Aᵀ s)_c + Q_c(0) = 0``.

- A **capacitor** holds ``s_j = C_j v_j``: its row term is the gradient of the enthalpy
  ``−½ C_j v_j²``, a dielectric in all but location. It is assembled with the device
  (statics, dynamics, linearised analyses alike) and its stored energy ``½ C v²`` is booked
  with the electric energy.
- A **resistor** passes ``ṡ_j = v_j / R_j``: a first-order equation in time. Statics have no
  current, so a resistor to ground holds its conductor at 0 V (``electrodes.wire``); the
  dynamic integrator advances ``s`` with the generalized-α velocity update
  (``genalpha``); a harmonic analysis adds the admittance ``1/R`` as ``−Aᵀ A/(iωR)``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps

from .dofs import DofMap
from .electrodes import Wiring


class Network:
    """The branches of ``wiring`` over the full coordinate vector."""

    def __init__(self, wiring: Wiring, dofs: DofMap, n_full: int) -> None:
        self.branches = wiring.branches
        dof = [dofs.global_dof(c.unknown) for c in wiring.conductors]
        rows, cols, vals = [], [], []
        for j, br in enumerate(self.branches):
            rows.append(j)
            cols.append(dof[br.a])
            vals.append(1.0)
            if br.b is not None:
                rows.append(j)
                cols.append(dof[br.b])
                vals.append(-1.0)
        #: v = A x, the branch voltages (n_branches, n_full)
        self.incidence = sps.csr_matrix((vals, (rows, cols)),
                                        shape=(len(self.branches), n_full))
        kinds = np.array([br.kind for br in self.branches])
        values = np.array([br.value for br in self.branches], dtype=float)
        self.resistors = np.flatnonzero(kinds == "resistor")
        self.capacitors = np.flatnonzero(kinds == "capacitor")
        #: 1/R per resistor, C per capacitor (in the order of ``resistors``, ``capacitors``)
        self.conductance = 1.0 / values[self.resistors]
        self.capacitance = values[self.capacitors]
        a_c = self.incidence[self.capacitors]
        #: the capacitors' enthalpy Hessian −Aᵀ C A over the full coordinates
        self.capacitor_matrix = (-(a_c.T @ sps.diags(self.capacitance) @ a_c)).tocsr()
        #: the resistors' incidence A_R (n_resistors, n_full) and Aᵀ G A (G = diag 1/R)
        self.resistor_incidence = self.incidence[self.resistors].tocsr()
        self._resistor_incidence_t = self.resistor_incidence.T.tocsr()
        self.resistor_laplacian = (self.resistor_incidence.T @ sps.diags(self.conductance)
                                   @ self.resistor_incidence).tocsr()
        #: the conductors a passive branch touches (their full coordinates)
        self.conductor_dofs = np.unique(self.incidence.indices)
        #: the conductors a resistor touches, whose charge moves in time (full coordinates)
        self.resistor_dofs = np.unique(self.resistor_incidence.indices)

    @property
    def has_capacitors(self) -> bool:
        return self.capacitors.size > 0

    @property
    def has_resistors(self) -> bool:
        return self.resistors.size > 0

    def voltages(self, x: np.ndarray) -> np.ndarray:
        """Each branch's voltage v = P_a − P_b (V)."""
        return self.incidence @ x

    def capacitor_force(self, x: np.ndarray) -> np.ndarray:
        """The capacitors' term of ∂Π/∂x over the full coordinates: −Aᵀ C A x."""
        return self.capacitor_matrix @ x

    def capacitor_enthalpy(self, x: np.ndarray) -> float:
        """−½ Σ C v²: the capacitors' part of Π (their stored energy is its negative)."""
        v = self.voltages(x)[self.capacitors]
        return -0.5 * float(self.capacitance @ (v * v))

    def resistor_currents(self, x: np.ndarray) -> np.ndarray:
        """ṡ = v/R per resistor (A, from a to b)."""
        return self.conductance * (self.resistor_incidence @ x)

    def resistor_charge_force(self, s: np.ndarray) -> np.ndarray:
        """The resistors' term of the conductors' rows, −A_Rᵀ s, over the full coordinates."""
        return -(self._resistor_incidence_t @ s)
