"""Modal analysis (FORMULATION §16) against closed forms and an independent dense route.

Each expected number comes from plate or beam theory, or from a dense eigen-solve written
here; the test says which.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.materials import EPSILON_0, PVDF
from piezoancf.scene.model import Model
from piezoancf.scene.schema import load_scene_dict, scene_to_dict
from piezoancf.solvers.linearised import linearise
from piezoancf.solvers.modal import solve_modal

L, H = 0.1, 1e-3  # the 0.1 m square PVDF plate, 1 mm thick (FORMULATION §16)


def cantilever(mesh=(6, 6), **modal) -> dict:
    return {"name": "cantilever", "analysis": "modal", "material": "pvdf",
            "plate": {"length": L, "width": L, "thickness": H, "mesh": list(mesh)},
            "bc": [{"at": {"x": 0.0}, "fix": "clamp"}], "modal": modal}


def modes(scene: dict):
    return solve_modal(Problem(load_scene_dict(scene)))


def test_cantilever_plate_against_leissa():
    """Leissa's cantilever square plate (C-F-F-F, a/b = 1): ω = (λ/a²) sqrt(D/(ρh)) with
    λ = 3.4917, 8.5246, 21.429 (tabulated for ν = 0.3; D carries the plate's own ν = 0.29,
    which gives 17.77 Hz for the first). The series are Ritz values a little above the
    converged ones (3D bricks: 17.70 Hz): 1 % on a 6×6 mesh (measured −0.51, +0.39, +0.13 %).
    Bending modes of a symmetric single layer strain no membrane at first order, so they do
    not couple: open = short, k_eff ≈ 0."""
    result = modes(cantilever(modes=3, circuit="both"))
    d = PVDF.young * H**3 / (12 * (1 - PVDF.poisson**2))
    expected = [lam / L**2 * math.sqrt(d / (PVDF.density * H)) / (2 * math.pi)
                for lam in (3.4917, 8.5246, 21.429)]
    assert expected[0] == pytest.approx(17.77, abs=0.01)
    np.testing.assert_allclose(result.frequencies["short"], expected, rtol=0.01)
    assert np.all(result.k_eff < 1e-4)


@pytest.mark.parametrize("ratio", [1.0, -0.5])
def test_prestressed_strip_frequency_shift(ratio):
    """A strip on simple supports (pinned at x = 0, u_z held at x = L, long edges free, ν = 0
    so that the plate's mode w = sin(πx/L) is the beam's exactly), tensioned by an edge force
    T at x = L and linearised about that static state: the beam with axial force,
    ω² = (π/L)⁴ EI/(ρA) + (π/L)² T/(ρA), i.e. f² = f0² + T/(4 L² ρ A). T = ratio × the Euler
    load π²EI/L² (tension doubles f², compression halves it)."""
    e, rho, b = 2e9, 1780.0, 0.01
    area, inertia = b * H, b * H**3 / 12
    tension = ratio * math.pi**2 * e * inertia / L**2

    def strip(about: str) -> float:
        scene = {"name": "strip", "analysis": "modal",
                 "material": {"young": e, "poisson": 0.0, "density": rho},
                 "plate": {"length": L, "width": b, "thickness": H, "mesh": [8, 2]},
                 "bc": [{"at": {"x": 0.0}, "fix": "pin"}, {"at": {"x": L}, "fix": ["uz"]}],
                 "load": [{"kind": "edge_force", "at": {"x": L}, "force": [tension, 0, 0]}],
                 "modal": {"modes": 1, "circuit": "short", "about": about}}
        return float(modes(scene).frequencies["short"][0])

    f0, f = strip("reference"), strip("static")
    beam = (math.pi / L) ** 2 * math.sqrt(e * inertia / (rho * area)) / (2 * math.pi)
    assert f0 == pytest.approx(beam, rel=1e-3)
    assert f**2 - f0**2 == pytest.approx(tension / (4 * L**2 * rho * area), rel=2e-3)


def test_open_circuit_against_dense_condensation():
    """In-plane modes of the clamped PVDF plate (membrane strain: they couple). Independent
    route: the dense K and M of a 3×3 mesh, the potentials condensed explicitly
    (K_oc = K_uu − K_uφ K_φφ⁻¹ K_φu) and scipy.linalg.eigh. Open ≥ short for every mode, and
    k_eff stays below the material's own coupling k² = d̄ᵀc̄d̄ / (ε_r ε_0) (the largest a
    membrane strain state can reach)."""
    scene = cantilever((3, 3), modes=4, circuit="both")
    scene["effects"] = ["membrane", "piezo", "dielectric", "inertia"]
    problem = Problem(load_scene_dict(scene))
    result = solve_modal(problem)

    lin = linearise(problem, "reference")
    k, m, el = lin.stiffness.toarray(), lin.mass.toarray(), lin.electric
    kuu, kue, kee = k[~el][:, ~el], k[~el][:, el], k[el][:, el]
    muu = m[~el][:, ~el]
    short = scipy.linalg.eigh(kuu, muu, eigvals_only=True)[:4]
    k_oc = kuu - kue @ np.linalg.solve(kee, kue.T)
    open_ = scipy.linalg.eigh(k_oc, muu, eigvals_only=True)[:4]
    to_hz = lambda lam: np.sqrt(lam) / (2 * np.pi)  # noqa: E731
    np.testing.assert_allclose(result.frequencies["short"], to_hz(short), rtol=1e-8)
    np.testing.assert_allclose(result.frequencies["open"], to_hz(open_), rtol=1e-8)
    np.testing.assert_allclose(result.k_eff, np.sqrt((open_ - short) / open_), rtol=1e-5)

    assert np.all(result.frequencies["open"] >= result.frequencies["short"])
    c = PVDF.young / (1 - PVDF.poisson**2) * np.array([[1, PVDF.poisson], [PVDF.poisson, 1]])
    dbar = np.array([PVDF.d31, PVDF.d32])
    k_material = math.sqrt(dbar @ c @ dbar / (PVDF.rel_permittivity * EPSILON_0))
    assert np.all(result.k_eff > 0.01 * k_material)
    assert np.all(result.k_eff < k_material)
    # the open-circuit modes carry their potentials, the short-circuit ones none
    phi = problem.dofs.mask("electric")
    assert np.abs(result.shapes["open"][0][phi]).max() > 0
    assert np.abs(result.shapes["short"][0][phi]).max() == 0


@pytest.mark.parametrize("held", ["nothing", "joint"])
def test_rigid_body_modes(held):
    """A plate with no support has six rigid-body modes at 0 Hz, one on a spherical joint at
    a corner three (the default shift lies below the spectrum, so K − σM is regular), in
    both circuits, then the elastic ones; a rigid mode has no coupling factor."""
    scene = cantilever((3, 3), modes=7, circuit="both")
    del scene["bc"]
    if held == "joint":
        scene["joint"] = [{"kind": "spherical", "at": {"x": 0.0, "y": 0.0}}]
    rigid = 6 if held == "nothing" else 3
    result = modes(scene)
    for f in result.frequencies.values():
        assert np.all(np.abs(f[:rigid]) < 1e-4 * f[rigid])
        assert f[rigid] > 1.0
    assert np.all(result.k_eff[:rigid] == 0.0)


def test_run_writes_modes_and_summary(tmp_path):
    """`piezoancf run` on a modal scene: summary.json "modes" in Hz, the shapes for ParaView
    (one .vtu per mode, a .pvd per condition) and as PNG, modes.npz."""
    from piezoancf.io.run import run_scene

    scene = load_scene_dict(cantilever((3, 3), modes=2, circuit="both"))
    summary = run_scene(scene, tmp_path)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["status"] == "finished"
    assert set(on_disk["modes"]) == {"short", "open", "k_eff"}
    assert len(on_disk["modes"]["short"]) == 2 == len(summary["modes"]["k_eff"])
    for name in ("modes_short.pvd", "modes_open.pvd", "modes/short_01.vtu",
                 "modes/open_02.vtu", "modes/short_02.png", "modes.npz"):
        assert (tmp_path / name).exists(), name
    saved = np.load(tmp_path / "modes.npz")
    np.testing.assert_allclose(saved["frequencies_short"], on_disk["modes"]["short"])


def test_model_api_matches_the_scene():
    """Model.solve_modal is the scene's modal analysis."""
    model = Model(name="api")
    plate = model.add_plate(size=(L, L), thickness=H, mesh=(3, 3), material=PVDF)
    model.clamp(plate.edge(x=0.0))
    result = model.solve_modal(modes=2, circuit="short")
    expected = modes(cantilever((3, 3), modes=2, circuit="short"))
    np.testing.assert_allclose(result.frequencies["short"], expected.frequencies["short"])
    assert result.shapes["short"].shape == (2, result.problem.n_full)
    assert result.k_eff is None


def test_modal_scene_keys():
    """Round trip of [modal]; one clear SceneError per bad key."""
    scene = load_scene_dict(cantilever(modes=3, circuit="open", about="static", shift=10.0))
    assert load_scene_dict(scene_to_dict(scene)) == scene
    assert load_scene_dict(cantilever()).modal.circuit == "both"
    bad = [({"circuit": "shorted"}, "modal.circuit", "short"),
           ({"modes": 0}, "modal.modes", "1..500"),
           ({"about": "deformed"}, "modal.about", "static"),
           ({"shift": -1.0}, "modal.shift", ">= 0"),
           ({"mode": 3}, "modal.mode", "modes")]
    for settings, key, hint in bad:
        with pytest.raises(SceneError) as info:
            load_scene_dict(cantilever(**settings))
        assert info.value.key == key and hint in str(info.value), str(info.value)
    with pytest.raises(SceneError, match="modal.modes"):
        modes(cantilever((1, 1), modes=40, circuit="short"))


def test_explain_says_what_is_solved(tmp_path, capsys):
    from piezoancf.cli import main

    path = tmp_path / "plate.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(cantilever((3, 3), modes=2, circuit="both")))
    assert main(["explain", str(path)]) == 0
    out = capsys.readouterr().out
    assert "short circuit: every potential held at 0" in out
    assert "K_oc = K_uu − K_uφ K_φφ⁻¹ K_φu" in out
    assert "linearised about the reference" in out
