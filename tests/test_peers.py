"""piezoancf against Exudyn's ObjectANCFThinPlate (bench/peers): skipped without Exudyn.

``make test`` does not install the ``peers`` extra, so in CI this is skipped; with
``pip install -e .[peers]`` it checks one small problem both codes solve the same way.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("exudyn")

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench" / "peers"))

import exudyn_cases  # noqa: E402
import piezoancf_cases  # noqa: E402


def test_small_load_cantilever_16x1_matches_exudyn():
    """End-shear cantilever, 16×1, linear range (F = 4e-3): tips agree to 1e-3 relative."""
    args = dict(length=10.0, width=1.0, thickness=0.1, nx=16, ny=1, young=1.2e6, poisson=0.0,
                force=4e-3, load_steps=1)
    ours = piezoancf_cases.cantilever(**args, time_iteration=False)
    peer = exudyn_cases.cantilever(**args)
    assert ours["converged"] and peer["converged"]
    uz, uz_peer = ours["tip"][2], peer["tip"][2]
    assert uz == pytest.approx(uz_peer, rel=1e-3)
    assert uz == pytest.approx(4e-3 * 10.0**3 / (3 * 1.2e6 * 0.1**3 / 12), rel=1e-3)  # F L³/3EI
    assert ours["tip"][0] == pytest.approx(peer["tip"][0], rel=1e-3)
