"""Element states shared by the kernel tests: reference, random, stretched, rotated."""

from __future__ import annotations

import numpy as np

from piezoancf.fem.kernels import EFFECT_INFO

L, W_ = 0.1, 0.05  # element size (m): deliberately not square
H = 1e-3
PVDF = {"young": 2.0e9, "poisson": 0.29, "d31": 23e-12, "d32": 3e-12, "rel_permittivity": 12.0}

PARAMS = {
    "membrane": [H, PVDF["young"], PVDF["poisson"]],
    "bending": [H, PVDF["young"], PVDF["poisson"]],
    "piezo": [PVDF["young"], PVDF["poisson"], PVDF["d31"], PVDF["d32"]],
    "dielectric": [H, PVDF["rel_permittivity"], PVDF["young"], PVDF["poisson"], PVDF["d31"],
                   PVDF["d32"]],
    # m, (cx, cy), t0, b0 = a × t0 with a = e_y, t0 = e_x: b0 = -e_z
    "edge_moment": [2.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0],
}
# fused kernels: parameters by name, in the order the catalogue gives
_VALUES = {"h": H, **PVDF}
for _name, _info in EFFECT_INFO.items():
    if _info.fused:
        PARAMS[_name] = [_VALUES[p] for p in _info.params]
NODES = np.array([[0.0, 0.0], [L, 0.0], [L, W_], [0.0, W_]])


def affine_state(f: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
    """e_P of the affine map r = F [x, y, 0] + c (slopes are F's first two columns)."""
    c = np.zeros(3) if c is None else c
    e = np.zeros((4, 3, 3))
    for j, (x, y) in enumerate(NODES):
        e[j, 0] = f[:, 0] * x + f[:, 1] * y + c
        e[j, 1] = f[:, 0]
        e[j, 2] = f[:, 1]
    return e.reshape(36)


def reference_state() -> np.ndarray:
    return affine_state(np.eye(3))


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def states(n: int = 6, seed: int = 1) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Named batches (eP (n,36), eE (n,12)): random, large stretch, rigid rotations > 90°."""
    rng = np.random.default_rng(seed)
    ref = reference_state()
    random_p = ref + 0.03 * rng.standard_normal((n, 36))
    stretch = np.array([affine_state(np.diag([1.8, 0.6, 1.0]) + 0.2 * rng.standard_normal((3, 3)))
                        + 0.01 * rng.standard_normal(36) for _ in range(n)])
    rotated = np.array([affine_state(rotation(rng.standard_normal(3), ang)) + 0.005 *
                        rng.standard_normal(36) for ang in np.linspace(1.7, 3.1, n)])
    ee = 300.0 * rng.standard_normal((n, 12))
    return {"random": (random_p, ee), "stretch": (stretch, ee), "rotated": (rotated, ee)}
