"""Derived fields (physics/derived.py) against closed forms: a free and a clamped patch
under a voltage, a bimorph cantilever against beam theory; in the result files (read by
meshio's XDMF reader, what ParaView reads) and through Result's vectorised evaluation."""

from __future__ import annotations

import numpy as np
import pytest

import piezoancf as pz
from piezoancf.fem.assembly import Problem
from piezoancf.io.results import Result
from piezoancf.io.run import run_scene
from piezoancf.scene.schema import load_scene_dict
from piezoancf.solvers.static import solve_static

EPS0 = 8.8541878128e-12
YOUNG, NU, D31, EPS_R = 2e9, 0.3, 2e-11, 12.0
MATERIAL = {"young": YOUNG, "poisson": NU, "d31": D31, "d32": D31, "rel_permittivity": EPS_R}
H, VOLTS = 1e-3, 100.0


def patch(fix: list[dict]) -> dict:
    """A 0.1 m square, 1 mm plate under 100 V over all of it."""
    return {"material": MATERIAL,
            "plate": {"length": 0.1, "width": 0.1, "thickness": H, "mesh": [2, 2]},
            "bc": fix, "load": [{"kind": "voltage", "value": VOLTS}],
            "output": {"plots": False}}


def xdmf_fields(folder) -> dict[str, np.ndarray]:
    import meshio

    with meshio.xdmf.TimeSeriesReader(folder / "results.xdmf") as reader:
        reader.read_points_cells()
        _, point_data, _ = reader.read_data(reader.num_steps - 1)
    return point_data


def test_free_patch(tmp_path):
    """Corner-clamped (free to expand) under V: E3 = −V/h; the free strain ε = d31 E3 in
    both directions; no curvature, membrane force or moment; D = ε^T E3 (the stress is zero,
    so D = d σ + ε^T E = ε^T E), and the top electrode's charge density is −D."""
    run_scene(load_scene_dict(patch([{"at": {"x": 0.0, "y": 0.0}, "fix": "clamp"}])),
              tmp_path / "run")
    fields = xdmf_fields(tmp_path / "run")
    field = -VOLTS / H
    np.testing.assert_allclose(fields["electric_field"], field, rtol=1e-12)
    strain = fields["membrane_strain"]
    np.testing.assert_allclose(strain[:, :2], D31 * field, rtol=1e-6)
    assert np.max(np.abs(strain[:, 2])) < 1e-6 * abs(D31 * field)
    force_scale = YOUNG * H * abs(D31 * field)  # 4 N/m: the force that strain would take
    assert np.max(np.abs(fields["membrane_force"])) < 1e-8 * force_scale
    assert np.max(np.abs(fields["curvature"])) == 0.0  # flat: no out-of-plane unknowns
    assert np.max(np.abs(fields["bending_moment"])) == 0.0
    np.testing.assert_allclose(fields["electric_displacement"], EPS_R * EPS0 * field, rtol=1e-6)
    np.testing.assert_allclose(fields["charge_density"], -EPS_R * EPS0 * field, rtol=1e-6)
    # the result evaluates the same at any points, as arrays
    result = pz.Result.load(tmp_path / "run")
    xs, ys = np.meshgrid(np.linspace(0, 0.1, 5), np.linspace(0, 0.1, 4))
    sigma = result.charge_density(xs, ys)
    assert sigma.shape == (4, 5)
    np.testing.assert_allclose(sigma, -EPS_R * EPS0 * field, rtol=1e-6)
    assert result.membrane_force(xs, ys).shape == (4, 5, 3)


def test_clamped_patch():
    """Every edge held: ε = 0 (the uniform blocked state is in equilibrium), so the charge density is χ̄33 V/h (C V / A with the blocked
    capacitance C = χ̄33 A/h) and the membrane force is the blocked force ē31 V per unit
    width, with ē31 = E (d31 + ν d32)/(1 − ν²) and χ̄33 = ε^T − (d31 ē31 + d32 ē32)."""
    edges = [{"x": 0.0}, {"x": 0.1}, {"y": 0.0}, {"y": 0.1}]
    scene = load_scene_dict(patch([{"at": at, "fix": "clamp"} for at in edges]))
    problem = Problem(scene)
    result = Result.from_static(problem, solve_static(problem))
    e31 = YOUNG * D31 * (1 + NU) / (1 - NU**2)
    chi33 = EPS_R * EPS0 - 2 * D31 * e31
    xs = np.array([0.0, 0.03, 0.05, 0.1])
    np.testing.assert_allclose(result.charge_density(xs, xs), chi33 * VOLTS / H, rtol=1e-9)
    force = result.membrane_force(xs, xs[::-1])
    np.testing.assert_allclose(force[:, :2], e31 * VOLTS, rtol=1e-9)
    assert np.max(np.abs(force[:, 2])) < 1e-9 * e31 * VOLTS


def bimorph(volts: float) -> dict:
    """A series bimorph cantilever (ν = 0, d32 = 0: beam theory's one-dimensional bending),
    each layer at V/2."""
    material = {"young": YOUNG, "poisson": 0.0, "density": 1780.0, "d31": D31, "d32": 0.0,
                "rel_permittivity": EPS_R}
    return {"plate": {"length": 0.1, "width": 0.005, "mesh": [10, 2]},
            "layer": [{"name": "bot", "material": material, "thickness": H / 2},
                      {"name": "top", "material": material, "thickness": H / 2,
                       "poling": "down"}],
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
            "load": [{"kind": "voltage", "layer": "bot", "value": volts / 2},
                     {"kind": "voltage", "layer": "top", "value": volts / 2}]}


def test_bimorph_against_beam_theory(tmp_path):
    """Beam theory (FORMULATION §13): κ = −3 d31 V/H² (the tip bends down), uniform; a
    cantilever under voltage alone carries no membrane force and no moment. Each layer's
    charge density is χ̄33 φ_k/h_k − ē31 ε(z̄_k) at the layer's mid-height strain
    ε(z̄_k) = −z̄_k κ, z̄ = ∓H/4 (the closed form's own state, not the solver's)."""
    volts = 10.0
    run_scene(load_scene_dict(bimorph(volts)), tmp_path / "run")  # the run's files, read back
    result = pz.Result.load(tmp_path / "run")
    xs, ys = np.meshgrid(np.linspace(0.0, 0.1, 7), np.linspace(0.0, 0.005, 3))
    kappa = result.curvature(xs, ys)
    exact = -3 * D31 * volts / H**2
    np.testing.assert_allclose(kappa[..., 0], exact, rtol=1e-6)
    assert np.max(np.abs(kappa[..., 1:])) < 1e-6 * abs(exact)
    a11, d11 = YOUNG * H, YOUNG * H**3 / 12
    assert np.max(np.abs(result.membrane_force(xs, ys))) < 1e-6 * a11 * abs(exact) * H
    assert np.max(np.abs(result.bending_moment(xs, ys))) < 1e-6 * d11 * abs(exact)
    chi33 = EPS_R * EPS0 - D31 * YOUNG * D31
    for name, zbar, poling in (("bot", -H / 4, 1), ("top", H / 4, -1)):
        e31 = poling * YOUNG * D31
        expected = chi33 * (volts / 2) / (H / 2) - e31 * (-zbar * exact)
        np.testing.assert_allclose(result.charge_density(xs, ys, layer=name), expected,
                                   rtol=1e-6)
        np.testing.assert_allclose(result.electric_field(xs, ys, layer=name),
                                   -poling * volts / H, rtol=1e-12)
    # vectorised evaluation is the point-by-point one
    one = np.array([result.displacement(float(x), float(y)) for x, y in
                    zip(xs.ravel(), ys.ravel(), strict=True)])
    np.testing.assert_allclose(result.displacement(xs, ys).reshape(-1, 3), one, rtol=1e-14,
                               atol=1e-20)
    with pytest.raises(pz.SceneError, match="layer"):
        result.charge_density(0.0, 0.0, layer="middle")
    # plots of the deformed plate: the run's (u_z, it bends out of its plane) and the
    # result's, coloured by the curvature
    png = b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "run" / "deformed.png").read_bytes()[:8] == png
    path = result.plot(tmp_path / "kappa.png", "curvature", component=0)
    assert path.read_bytes()[:8] == png
