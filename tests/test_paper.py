"""The paper's studies (runtime/paper.py): files written, convergence, linearity."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from piezoancf.fem.assembly import Problem
from piezoancf.scene.materials import PVDF
from piezoancf.scene.schema import load_scene_file
from piezoancf.solvers.static import solve_static
from piezoancf.tools.paper import main, run_paper

FILES = ("table2_convergence.csv", "table2_convergence.png", "table3_charge_sweep.csv",
         "fig5_charge_sweep.png", "fig6_large_charge.csv", "fig6_large_charge.png",
         "fig8_sensing.csv", "fig8_sensing.png")


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    return out, run_paper(out, quick=True)


def test_every_file_is_written(paper):
    out, tables = paper
    for name in FILES:
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(tables) == {"table2_convergence", "table3_charge_sweep", "fig6_large_charge",
                           "fig8_sensing"}
    # the CSV holds what the returned table holds
    with (out / "table2_convergence.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["mesh"] for r in rows] == [r["mesh"] for r in tables["table2_convergence"]]
    assert float(rows[0]["ux_A"]) == pytest.approx(tables["table2_convergence"][0]["ux_A"],
                                                   rel=1e-11)


def test_table2_shows_the_closed_form_and_the_clamp_potential_converging(paper):
    """Table 2: 4.1 against the free-plate closed form (round-off on every mesh, see
    test_static_physics), 4.2's potential in the middle of the clamped edge with changes
    that shrink under refinement."""
    _, tables = paper
    rows = tables["table2_convergence"]
    assert [r["n"] for r in rows] == [1, 2, 3, 4, 6, 8, 12]  # quick: no 16x16, 24x24
    for p in ("A", "B"):
        assert all(r[f"err_{p}"] <= 1e-10 * 0.1 for r in rows), (p, [r[f"err_{p}"] for r in rows])
    # from 4×4 on (coarser meshes alternate between a node and an element's middle at
    # (0, W/2)); measured 0.0165, 0.0023, 0.0014 V for 4→6, 6→8, 8→12
    changes = [abs(r["dphi_clamp_42"]) for r in rows[4:]]
    assert all(c1 > c2 for c1, c2 in zip(changes, changes[1:], strict=False)), changes
    for r in rows:
        assert r["iterations"] >= 1 and r["wall_time_s"] > 0


def test_table3_is_linear_in_q(paper):
    """Small-strain linearity (FORMULATION §10.1): u ∝ q to first order.

    At q = 0.05 C/m² the free strain is |ε0_xx| = d31 q/χ^T ≈ 1.1e-2, so the Green–Lagrange
    (geometric) nonlinearity shifts u(0.05)/u(0.01) from 5 by O(|ε0|): for the free plate
    u' = √(1 + 2ε0) − 1 gives 5.017. The bound 1e-3 holds only for smaller charges (tested
    below); here the ratio is 5 to within |ε0_xx(0.05)|.
    """
    _, tables = paper
    rows = tables["table3_charge_sweep"]
    q = np.array([r["q"] for r in rows])
    assert q[0] == pytest.approx(0.01) and q[-1] == pytest.approx(0.05)
    eps_max = PVDF.d31 * q[-1] / PVDF.chi_T
    for key in ("ux_A", "uy_A", "ux_B", "uy_B"):
        u = np.array([r[key] for r in rows])
        assert u[-1] / u[0] == pytest.approx(5.0, rel=eps_max), key
        # the departure from the straight line through u(0.01) grows with q and stays
        # below the strain there (second order in q, as the Green–Lagrange strain predicts)
        departure = np.abs(u / (u[0] * q / q[0]) - 1.0)
        assert np.all(departure[1:] <= np.abs(PVDF.d31 * q[1:] / PVDF.chi_T)), key
        assert np.all(np.diff(departure) > 0), key

def test_small_charge_ratio_is_five():
    """Well inside the small-strain range (q = 1e-4 … 5e-4 C/m², |ε0| ≤ 1.1e-4) the ratio
    u(5q)/u(q) is 5 within 1e-3."""
    u = []
    for q in (1e-4, 5e-4):
        problem = Problem(load_scene_file("paper-4.1", [f"load.0.value={q!r}"]))
        x = solve_static(problem).steps[-1].x
        v = problem.probe_values(x)
        u.append([v[p][c] for p in ("A", "B") for c in ("ux", "uy")])
    np.testing.assert_allclose(np.array(u[1]) / np.array(u[0]), 5.0, rtol=1e-3)


def test_fig6_large_charge(paper):
    _, tables = paper
    rows = tables["fig6_large_charge"]
    a = next(r for r in rows if r["point"] == "A")
    # q = 1 C/m²: large deformation, contraction of order d31 q/χ^T ≈ 0.2 of the plate
    assert a["ux"] < -0.1 * 0.1
    nodes = [r for r in rows if r["point"].startswith("node")]
    assert len(nodes) == 7 * 7


def test_fig8_phi_linear_in_sigma_and_max_near_clamp(paper):
    _, tables = paper
    rows = tables["fig8_sensing"]
    sigma = np.array([r["sigma"] for r in rows])
    np.testing.assert_allclose(sigma, [1e4, 2e4, 3e4, 4e4, 5e4])
    for p in ("A", "B", "C"):
        phi = np.array([r[f"phi_{p}"] for r in rows])
        assert np.all(phi > 0), p  # tension, d31 > 0: positive open-circuit potential
        # strains ~5e-6 per 10 kPa: linear to well below 1e-3
        np.testing.assert_allclose(phi / sigma, phi[0] / sigma[0], rtol=1e-3)
    # the largest potential sits on the clamped edge's corners, where the clamp's stress
    # concentrates (the plane-stress corner of a clamped and a free edge, ν > 0)
    last = rows[-1]
    assert last["x_phi_max"] == 0.0 and last["y_phi_max"] in (0.0, 0.1)
    assert last["phi_max"] > max(last["phi_A"], last["phi_B"], last["phi_C"])


def test_main_quick(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "o"), "--quick"]) == 0
    for name in FILES:
        assert (tmp_path / "o" / name).is_file()
    assert "table 2" in capsys.readouterr().out
