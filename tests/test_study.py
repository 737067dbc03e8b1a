"""The accuracy-cost study (issue 5, items 6-9): convergence trend, Pareto front, Dask."""

from __future__ import annotations

import csv
import time

import pytest

from piezoancf.cli import main
from piezoancf.errors import SceneError
from piezoancf.study import pareto_front, parse_vary, run_study, split_values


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


def test_study_41_over_meshes_reproduces_the_convergence_trend(tmp_path):
    meshes = ["[2,2]", "[4,4]", "[6,6]", "[8,8]", "[12,12]"]
    result = run_study("paper-4.1", {"plate.mesh": meshes}, repeats=1, workers=0,
                       out_dir=tmp_path, quantities=["A.ux", "A.uy"])
    assert "finest run of the grid (plate.mesh=[12,12])" in result.reference
    assert [r["reference"] for r in result.rows] == [False] * 4 + [True]
    errors = [r["error"] for r in result.rows[:-1]]
    assert all(e1 > e2 > 0 for e1, e2 in zip(errors, errors[1:], strict=False)), errors
    for q in ("A.ux", "A.uy"):
        per_q = [r[f"err {q}"] for r in result.rows[:-1]]
        assert all(e1 > e2 for e1, e2 in zip(per_q, per_q[1:], strict=False)), (q, per_q)
    assert all(r["newton_iterations"] >= 1 for r in result.rows)
    # unknowns: (n+1)² nodes × (6 in-plane + 3 electric) − 6 clamped at the corner
    assert [r["unknowns"] for r in result.rows] == [(n + 1) ** 2 * 9 - 6 for n in (2, 4, 6, 8, 12)]
    with (tmp_path / "study.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5 and rows[0]["workers"] == "1" and "err A.ux" in rows[0]
    assert "| plate.mesh |" in (tmp_path / "study.md").read_text()
    assert (tmp_path / "study.png").stat().st_size > 10_000


def test_explicit_reference_closed_form_and_parameter_sweep():
    vary = {"plate.mesh": ["[2,2]", "[4,4]"], "load.0.value": ["0.01", "0.02"]}
    # an explicit reference run per load value (load.0.value is a parameter, not a knob)
    res = run_study("paper-4.1", vary, reference=["plate.mesh=[8,8]"], repeats=1, workers=0)
    assert "reference run (plate.mesh=[8,8])" in res.reference
    assert not any(r["reference"] for r in res.rows)
    by = {(r["plate.mesh"], r["load.0.value"]): r["error"] for r in res.rows}
    for q in ("0.01", "0.02"):
        assert by[("[2,2]", q)] > by[("[4,4]", q)] > 0
    # the same relative error at both load values (a nearly linear response)
    assert by[("[4,4]", "0.02")] == pytest.approx(by[("[4,4]", "0.01")], rel=0.05)
    # a closed form: the potential only (φ ≈ 94117.4 V at A for q = 0.01 C/m², the finest mesh)
    res = run_study("paper-4.1", {"plate.mesh": ["[2,2]", "[6,6]"]}, repeats=1, workers=0,
                    reference=lambda scene: {"A": {"phi": 94117.422}})
    assert res.reference.startswith("closed form")
    errs = [r["error"] for r in res.rows]
    assert errs[0] > errs[1] and errs[1] < 1e-6
    assert res.pareto == [0, 1]  # 2×2 is faster, 6×6 more accurate: neither dominates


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
