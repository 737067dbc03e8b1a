"""The accuracy-cost study (issue 5, items 6-9): convergence trend, Pareto front, Dask."""

from __future__ import annotations

import csv
import time

import pytest

from piezoancf.cli import main
from piezoancf.errors import SceneError
from piezoancf.tools.study import pareto_front, parse_vary, run_study, split_values


def test_split_values_at_bracket_depth_zero():
    assert split_values("[2,2],[4,4],[8,8]") == ["[2,2]", "[4,4]", "[8,8]"]
    assert split_values("c,python") == ["c", "python"]
    assert split_values('["membrane","piezo"], ["membrane"]') == ['["membrane","piezo"]',
                                                                  '["membrane"]']
    assert parse_vary(["load.0.value=0.01,0.02", "dynamic.dt=2e-3"]) == {
        "load.0.value": ["0.01", "0.02"], "dynamic.dt": ["2e-3"]}
    with pytest.raises(SceneError):
        split_values("[2,2],[4,4")


def test_pareto_front_of_a_hand_made_table():
    #          0    1    2    3    4    5    6     7
    times = [1.0, 2.0, 2.0, 3.0, 4.0, 5.0, 0.5, float("nan")]
    errors = [5.0, 3.0, 4.0, 3.0, 1.0, 1.0, 9.0, 0.1]
    # 6 fastest; 0 beats everything slower with error > 5; 1 dominates 2 (same time, less
    # error) and 3 (faster, same error); 4 dominates 5 (same error, faster); 7 has no time
    assert pareto_front(times, errors) == [6, 0, 1, 4]
    # ties on both: neither dominates the other
    assert pareto_front([1.0, 1.0], [2.0, 2.0]) == [0, 1]
    assert pareto_front([], []) == []


def test_study_42_over_meshes_reproduces_the_convergence_trend(tmp_path):
    meshes = ["[2,2]", "[4,4]", "[6,6]", "[8,8]", "[12,12]"]
    result = run_study("paper-4.2", {"plate.mesh": meshes}, repeats=1, workers=0,
                       out_dir=tmp_path, quantities=["A.ux", "A.uy"])
    assert "finest run of the grid (plate.mesh=[12,12])" in result.reference
    assert [r["reference"] for r in result.rows] == [False] * 4 + [True]
    errors = [r["error"] for r in result.rows[:-1]]
    assert all(e1 > e2 > 0 for e1, e2 in zip(errors, errors[1:], strict=False)), errors
    for q in ("A.ux", "A.uy"):
        per_q = [r[f"err {q}"] for r in result.rows[:-1]]
        assert all(e1 > e2 for e1, e2 in zip(per_q, per_q[1:], strict=False)), (q, per_q)
    assert all(r["newton_iterations"] >= 1 for r in result.rows)
    # unknowns: (n+1)² nodes × (6 in-plane + 3 electric) − the line clamp's ux, uy, ry_x,
    # ry_y on the n+1 nodes of x = 0
    assert [r["unknowns"] for r in result.rows] == [(n + 1) ** 2 * 9 - 4 * (n + 1)
                                                     for n in (2, 4, 6, 8, 12)]
    with (tmp_path / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5 and rows[0]["workers"] == "1" and "err A.ux" in rows[0]
    assert "| plate.mesh |" in (tmp_path / "study.md").read_text()
    assert (tmp_path / "study.png").stat().st_size > 10_000


#: a cantilever strip under its own weight (ν = 0, small deflection): Euler–Bernoulli
#: gives w(x) = q x² (6 L² − 4 L x + x²)/(24 E I), q = ρ g h b. The cubic element is
#: exact at its nodes under a uniform load, so the probe sits inside an element (x = 0.3),
#: where the quartic deflection is approached under refinement
GRAVITY_STRIP = """
name = "gravity-strip"
material = { young = 1.0e9, poisson = 0.0, density = 1000.0 }
[plate]
length = 1.0
width = 0.1
thickness = 0.01
mesh = [2, 2]
[[bc]]
at = { x = 0.0 }
fix = "clamp"
[[load]]
kind = "gravity"
g = [0.0, 0.0, -1e-3]
[[probe]]
name = "P"
at = { x = 0.3, y = 0.05 }
quantities = ["uz"]
"""


def gravity_strip_deflection(scene) -> dict:
    plate, material, x = scene.plate, scene.material, 0.3
    q = material.density * 1e-3 * plate.thickness * plate.width
    inertia = plate.width * plate.thickness ** 3 / 12.0
    length = plate.length
    w = q * x ** 2 * (6 * length ** 2 - 4 * length * x + x ** 2) / (24 * material.young * inertia)
    return {"P": {"uz": -w}}


def test_explicit_reference_closed_form_and_parameter_sweep(tmp_path):
    vary = {"plate.mesh": ["[2,2]", "[4,4]"],
            "load.0.traction": ["[1e4, 0.0, 0.0]", "[2e4, 0.0, 0.0]"]}
    # an explicit reference run per load value (the traction is a parameter, not a knob)
    res = run_study("paper-4.2", vary, reference=["plate.mesh=[8,8]"], repeats=1, workers=0,
                    quantities=["A.ux", "A.uy"])
    assert "reference run (plate.mesh=[8,8])" in res.reference
    assert not any(r["reference"] for r in res.rows)
    by = {(r["plate.mesh"], r["load.0.traction"]): r["error"] for r in res.rows}
    for q in ("[1e4, 0.0, 0.0]", "[2e4, 0.0, 0.0]"):
        assert by[("[2,2]", q)] > by[("[4,4]", q)] > 0
    # the same relative error at both load values (a nearly linear response)
    assert by[("[4,4]", "[2e4, 0.0, 0.0]")] == pytest.approx(by[("[4,4]", "[1e4, 0.0, 0.0]")],
                                                             rel=0.05)
    # a closed form: Euler–Bernoulli's deflection under the strip's own weight
    scene = tmp_path / "gravity-strip.toml"
    scene.write_text(GRAVITY_STRIP)
    res = run_study(scene, {"plate.mesh": ["[2,2]", "[8,2]"]}, repeats=1, workers=0,
                    reference=gravity_strip_deflection)
    assert res.reference.startswith("closed form")
    errs = [r["error"] for r in res.rows]
    # measured 8.2e-3 and 2.5e-5: at least third order in the element length (cubic element)
    assert errs[1] < 1e-4 and errs[0] / errs[1] > 4 ** 3
    assert 1 in res.pareto  # the most accurate run is never dominated (times are noisy)


def test_study_runs_on_a_local_dask_cluster_with_two_workers(tmp_path):
    pytest.importorskip("dask.distributed")
    start = time.perf_counter()
    result = run_study("paper-4.1", {"plate.mesh": ["[2,2]", "[3,3]", "[4,4]"],
                                     "backend": ["c", "python"]},
                       repeats=1, workers=2, out_dir=tmp_path)
    elapsed = time.perf_counter() - start
    assert "Dask LocalCluster, 2 workers" in result.executor
    assert result.workers == 2 and all(r["workers"] == 2 for r in result.rows)
    assert all(r["status"] == "ok" for r in result.rows)
    assert len({r["pid"] for r in result.rows}) == 2  # both workers ran
    assert {r["backend_used"] for r in result.rows} == {"c", "python"}
    # backend does not change the answer: the reference is mesh 4×4 on the first backend (c),
    # and python at 4×4 agrees with it to solver tolerance
    ref = [r for r in result.rows if r["reference"]]
    assert len(ref) == 1 and ref[0]["backend"] == "c" and ref[0]["plate.mesh"] == "[4,4]"
    py44 = [r for r in result.rows if r["backend"] == "python" and r["plate.mesh"] == "[4,4]"]
    assert py44[0]["error"] < 1e-8
    assert "2 workers" in (tmp_path / "study.md").read_text()
    print(f"dask study of 6 runs: {elapsed:.1f} s")


def test_dynamic_study_and_cli(tmp_path, capsys):
    out = tmp_path / "s44"
    code = main(["study", "paper-4.4", "--set", "dynamic.t_end=0.02", "--set",
                 "plate.mesh=[2,2]", "--vary", "dynamic.dt=4e-3,2e-3,1e-3", "--vary",
                 "dynamic.rho_inf=0.8,1.0", "--repeats", "1", "--workers", "0",
                 "--error-of", "C.uz", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "dynamic.dt=1e-3, dynamic.rho_inf=1.0" in text
    with (out / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    err = {(r["dynamic.dt"], r["dynamic.rho_inf"]): r["error"] for r in rows}
    assert err[("1e-3", "1.0")] == ""  # the reference
    assert float(err[("4e-3", "1.0")]) > float(err[("2e-3", "1.0")]) > 0
    assert (out / "study.png").exists()


def test_bad_study_input_exits_2(tmp_path, capsys):
    assert main(["study", "paper-4.1", "--vary", "plate.mesh=[2,2],[0,2]", "--workers", "0",
                 "--out", str(tmp_path)]) == 2
    assert "plate.mesh" in capsys.readouterr().err
    assert main(["study", "paper-4.4", "--vary", "model=in-plane", "--workers", "0",
                 "--out", str(tmp_path)]) == 2
    assert "model" in capsys.readouterr().err


def test_a_harmonic_study_over_the_load_gives_power_and_the_best_load(tmp_path):
    """The harvester's frequency response over R: each run's largest power is the largest
    |V|²/(2R) of the terminal voltage a direct harmonic solve gives (the voltage from the
    response, the power from the branch), and the best load per frequency is the R with
    the largest of those at that frequency."""
    import numpy as np

    from piezoancf.fem.assembly import Problem
    from piezoancf.scene.schema import HarmonicSettings, load_scene_file
    from piezoancf.solvers.harmonic import solve_harmonic

    base = ["analysis=\"harmonic\"", "plate.mesh=[2, 1]",
            "harmonic.frequencies=[110.0, 114.0, 118.0]"]
    loads = (1e3, 3e4, 1e6)
    result = run_study("harvester-bimorph", {"circuit.1.value": [repr(r) for r in loads]},
                       repeats=1, workers=0, overrides=base, out_dir=tmp_path)
    direct = []
    for r in loads:
        scene = load_scene_file("harvester-bimorph", [*base, f"circuit.1.value={r}"])
        res = solve_harmonic(Problem(scene), HarmonicSettings(frequencies=(110.0, 114.0,
                                                                          118.0)))
        direct.append(np.abs(res.terminals["top"]) ** 2 / (2.0 * r))
    for row, power in zip(result.rows, direct, strict=True):
        assert row["top.max_power"] == pytest.approx(np.max(power), rel=1e-9)
        assert row["top.f_max_power"] == (110.0, 114.0, 118.0)[int(np.argmax(power))]
    best = result.best_load()["top"]
    for k, (f, value, watts) in enumerate(best):
        j = int(np.argmax([p[k] for p in direct]))
        assert (f, float(value)) == ((110.0, 114.0, 118.0)[k], loads[j])
        assert watts == pytest.approx(direct[j][k], rel=1e-9)
    assert (tmp_path / "power.png").stat().st_size > 0
    assert "Best circuit.1.value per frequency" in (tmp_path / "study.md").read_text()
