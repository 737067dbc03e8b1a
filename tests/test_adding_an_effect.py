"""Adding an effect touches three files (docs/adding-an-effect.md), and nothing else.

On a copy of the repository, a toy effect — a uniform biaxial membrane prestress
N0 = 1e-3 E h, density W = N0 (ε_xx + ε_yy) in Green–Lagrange strain — is written as one
density module, registered in codegen's effect list and in the runtime's registry. Then
codegen derives its kernels (with ``--only``: just the kernels the scene needs), and the
copied runtime, without any other change, finds it in ``explain``, puts it in the plan and
calls its kernel: a free plate held at a corner contracts to the closed form of the
prestress, N = h c̄ ε + N0 = 0 with equal biaxial strain, ε = −N0 (1 − ν)/(E h), exact at
any size because both energies are in Green–Lagrange strain (stretch λ = sqrt(1 + 2ε)).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

TOY_DENSITY = '''"""Toy effect for the test: uniform biaxial membrane prestress N0 = 1e-3 E h."""

from .common import membrane_strain

NAME = "prestress"
MECH = ("rx", "ry")
ELEC = ()
PARAMS = ("h", "young")
PARAM_DOC = {"h": "thickness, m", "young": "Young's modulus, Pa"}


def density(g, p, ops):
    eps_xx, eps_yy, _ = membrane_strain(g["rx"], g["ry"])
    return 1e-3 * p["young"] * p["h"] * (eps_xx + eps_yy)
'''

TOY_RUNTIME_ENTRY = '''    Effect("prestress", ("in-plane",), _kernels("prestress"), "a prestressed plate (toy)",
           lambda s: ["the plate is prestressed (toy)"], lambda s: "off"),
'''

SCENE = """
name = "toy-prestress"
[material]
young = 1.0e7
poisson = 0.3
[plate]
length = 0.1
width = 0.05
thickness = 1.0e-3
mesh = [2, 2]
[[bc]]
at = { x = 0.0, y = 0.0 }
fix = "clamp"
[[probe]]
name = "far"
at = { x = 0.1, y = 0.05 }
quantities = ["ux", "uy"]
"""

SOLVE = """
import json, sys
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_file
from piezoancf.solvers.static import solve_static
problem = Problem(load_scene_file(sys.argv[1]), backend="python")
result = solve_static(problem)
calls = {k: v for k, v in problem.kernel_seconds.items() if v > 0}
print(json.dumps({"effects": problem.plan.effects, "kernels": sorted(calls),
                  "probe": problem.probe_values(result.steps[-1].x)["far"]}))
"""


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path, old)
    path.write_text(text.replace(old, new))


@pytest.mark.slow
def test_a_toy_effect_in_three_files_is_found_by_explain_the_planner_and_the_kernels(tmp_path):
    pytest.importorskip("sympy")
    work = tmp_path / "repo"
    skip = shutil.ignore_patterns("__pycache__", "_kernels*", "*.so")
    shutil.copytree(REPO / "codegen", work / "codegen", ignore=skip)
    shutil.copytree(REPO / "runtime", work / "piezoancf", ignore=skip)
    before = {p.relative_to(work): p.read_bytes() for p in work.rglob("*") if p.is_file()}

    # 1. the density
    (work / "codegen/effects/prestress.py").write_text(TOY_DENSITY)
    # 2. codegen's effect list: a kernel, and its place among the physical effects
    init = work / "codegen/effects/__init__.py"
    _edit(init, "    piezo_bending,\n)", "    piezo_bending,\n    prestress,\n)")
    _edit(init, "EFFECTS: tuple[ModuleType, ...] = (membrane, bending, piezo, dielectric, edge_moment)",
          "EFFECTS: tuple[ModuleType, ...] = (membrane, bending, piezo, dielectric, edge_moment, "
          "prestress)")
    _edit(init, '    "gravity": {"kernel": None, "fields": ("mechanical",)},\n',
          '    "gravity": {"kernel": None, "fields": ("mechanical",)},\n'
          '    "prestress": {"kernel": "prestress", "fields": ("mechanical",)},\n')
    # 3. the runtime's registry: when a scene calls for it, and why
    registry = work / "piezoancf/physics/effects.py"
    text = registry.read_text()
    anchor = text.index('    Effect("gravity"')
    end = text.index(")}\n", anchor)
    registry.write_text(text[:end] + TOY_RUNTIME_ENTRY + text[end:])

    after = {p.relative_to(work): p.read_bytes() for p in work.rglob("*") if p.is_file()}
    touched = sorted(str(p) for p in after if before.get(p) != after[p])
    assert touched == ["codegen/effects/__init__.py", "codegen/effects/prestress.py",
                       "piezoancf/physics/effects.py"]

    # the kernels the scene needs: membrane, bending (the in-plane model's stability check)
    # and the toy; a partial generated folder
    env = {**os.environ, "PYTHONPATH": str(work), "PYTHONHASHSEED": "0"}
    subprocess.run([sys.executable, "-m", "codegen", "--out", str(work / "piezoancf/generated"),
                    "--only", "membrane,bending,prestress"], cwd=work, env=env, check=True,
                   capture_output=True, text=True, timeout=600)
    scene = tmp_path / "toy.toml"
    scene.write_text(SCENE)

    explained = subprocess.run([sys.executable, "-m", "piezoancf.cli", "explain", str(scene)],
                               cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert explained.returncode == 0, explained.stderr
    assert "prestress" in explained.stdout
    assert "the plate is prestressed (toy)" in explained.stdout

    solved = subprocess.run([sys.executable, "-c", SOLVE, str(scene)], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=300)
    assert solved.returncode == 0, solved.stderr
    out = json.loads(solved.stdout.strip().splitlines()[-1])
    assert out["effects"] == ["membrane", "prestress"]
    assert out["kernels"] == ["membrane", "prestress"]
    # closed form: equal biaxial Green strain ε = −N0 (1 − ν)/(E h) = −1e-3 (1 − ν)
    stretch = math.sqrt(1.0 + 2.0 * (-1e-3 * (1.0 - 0.3)))
    assert out["probe"]["ux"] == pytest.approx((stretch - 1.0) * 0.1, rel=1e-9)
    assert out["probe"]["uy"] == pytest.approx((stretch - 1.0) * 0.05, rel=1e-9)
