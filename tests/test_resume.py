"""Never lose work (issue 6, items 9–11): interrupted runs, --resume, NaN guards.

A dynamic run killed with SIGTERM leaves a readable summary.json saying where it stopped
and why, and every finished step readable; ``piezoancf run SCENE --resume DIR`` continues
from the checkpoint and ends in the same state as an uninterrupted run, bit for bit.
A NaN in the residual is caught at once: the step is cut, and when it cannot recover the
run stops with the clean error.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from interrupts import ctrl_c_at

import piezoancf as pz
from piezoancf.errors import SolveError
from piezoancf.fem.assembly import Problem
from piezoancf.io.run import run_scene
from piezoancf.scene.schema import load_scene_file
from piezoancf.solvers import genalpha, newton
from piezoancf.solvers.checkpoint import read_checkpoint
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.newton import NewtonCosts

# a small PVDF pendulum (paper-4.4 on a 3×3 mesh): electric unknowns, a multiplier joint
SCENE = """
name = "resume-pendulum"
analysis = "dynamic"
material = "pvdf"
[plate]
length = 0.3
width = 0.3
thickness = 1e-3
mesh = [3, 3]
[[joint]]
kind = "spherical"
at = { x = 0.0, y = 0.0 }
[[load]]
kind = "gravity"
[[probe]]
name = "C"
at = { x = 0.3, y = 0.3 }
quantities = ["ux", "uy", "uz", "phi"]
[dynamic]
t_end = 0.3
dt = 1e-3
rho_inf = 0.9
output_every = 2
[output]
energy = true
plots = false
"""


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "piezoancf.cli", *args]


@pytest.fixture
def scene_file(tmp_path: Path) -> Path:
    path = tmp_path / "pendulum.toml"
    path.write_text(SCENE)
    return path


def test_sigterm_then_resume_is_bit_for_bit(scene_file: Path, tmp_path: Path, monkeypatch):
    part = tmp_path / "part"
    proc = subprocess.Popen(cli("run", str(scene_file), "--out", str(part)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + 60.0
    while not (part / "steps" / "step_00040.npz").exists():  # poll until some steps exist
        assert proc.poll() is None, "the run ended before it could be interrupted"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted at t = " in err

    # item 9: a readable summary that says where it stopped and why; finished steps readable
    summary = json.loads((part / "summary.json").read_text())
    solver = summary["solver"]
    assert solver["converged"] is False
    assert solver["message"].startswith(f"dynamic step {solver['steps'] + 1}/300")
    assert f"interrupted at t = {solver['t']:.6g} s" in solver["message"]
    assert "SIGTERM" in solver["message"]
    steps = sorted((part / "steps").glob("step_*.npz"))
    assert len(steps) >= 40 and not list((part / "steps").glob("*.tmp"))
    for path in steps:
        with np.load(path) as data:
            assert np.all(np.isfinite(data["x"])) and np.all(np.isfinite(data["v"]))
    ck = read_checkpoint(part)
    assert 0 < ck.step <= solver["steps"] < 300
    assert ck.t == pytest.approx(ck.step * 1e-3, abs=1e-15)

    resumed = subprocess.run(cli("run", str(scene_file), "--resume", str(part)),
                             capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    # the Newton costs the interrupted run measured and stored decide the uninterrupted
    # run's refreshes too (measured again, they would differ with the machine's load)
    costs = NewtonCosts.from_dict(ck.history["newton_costs"])
    monkeypatch.setattr(newton, "measure_costs", lambda system: costs)
    full = tmp_path / "full"
    run_scene(load_scene_file(scene_file), full)  # uninterrupted, same (default) backend

    a, b = pz.Result.load(part), pz.Result.load(full)
    assert np.array_equal(a.states, b.states)  # every output step, bit for bit
    assert np.array_equal(a.labels, b.labels) and a.n_steps == 151  # t = 0 and 150 steps
    sa = json.loads((part / "summary.json").read_text())
    sb = json.loads((full / "summary.json").read_text())
    assert sa["solver"]["converged"] and sa["solver"]["steps"] == 300
    assert sa["resumed_from"]["step"] == ck.step
    assert sa["probes"] == sb["probes"] and sa["energy"] == sb["energy"]
    assert sa["solver"]["newton_iterations"] == sb["solver"]["newton_iterations"]
    # finished: the journal and the checkpoint are gone, the result files hold it all
    assert not (part / "steps").exists() and not (part / "checkpoint.npz").exists()


def test_resume_refuses_another_scene(scene_file: Path, tmp_path: Path):
    out = tmp_path / "run"
    scene = load_scene_file(scene_file, ["dynamic.t_end=0.01"])
    run_scene(scene, out)
    res = subprocess.run(cli("run", str(scene_file), "--set", "dynamic.t_end=0.02",
                             "--resume", str(out)), capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert "different scene" in res.stderr and "Traceback" not in res.stderr
    res = subprocess.run(cli("run", str(scene_file), "--resume", str(tmp_path / "none")),
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "checkpoint.npz" in res.stderr


def test_keyboard_interrupt_writes_where_it_stopped(scene_file: Path, tmp_path: Path):
    """Ctrl-C (KeyboardInterrupt) inside the solver: summary.json says where and why."""
    scene = load_scene_file(scene_file, ["dynamic.t_end=0.03"])
    with ctrl_c_at(40), pytest.raises(SolveError, match="interrupted at t = "):
        run_scene(scene, tmp_path / "ctrl-c")
    summary = json.loads((tmp_path / "ctrl-c" / "summary.json").read_text())
    assert summary["solver"]["converged"] is False
    assert "Ctrl-C" in summary["solver"]["message"]
    assert summary["solver"]["steps"] >= 1


def test_static_interrupt_keeps_finished_load_steps(tmp_path: Path):
    scene = load_scene_file("hard-rollup", ["static.steps=8", "load.0.moment=0.2"])
    with ctrl_c_at(30), pytest.raises(SolveError, match="interrupted at load factor"):
        run_scene(scene, tmp_path / "static")
    summary = json.loads((tmp_path / "static" / "summary.json").read_text())
    assert summary["solver"]["converged"] is False
    done = summary["solver"]["load_steps"]
    assert done >= 1 and f"load step {done + 1}" in summary["solver"]["message"]
    steps = sorted((tmp_path / "static" / "steps").glob("step_*.npz"))
    assert len(steps) == done
    for path in steps:
        assert np.all(np.isfinite(np.load(path)["x"]))
    result = pz.Result.load(tmp_path / "static")  # the finished load steps, as results
    assert result.n_steps == done and result.load_factors[-1] == done / 8


def _poison(monkeypatch, bad_calls):
    """The evaluations ``bad_calls(n)`` of ``Problem.residual_and_jacobian`` return a NaN
    (Newton's kept iterations in C evaluate without that method: they are off)."""
    monkeypatch.setattr(genalpha._Integrator, "_make_fast_kept", lambda self: None)
    original = Problem.residual_and_jacobian
    calls = {"n": 0}

    def poisoned(self, *args, **kwargs):
        r, jac = original(self, *args, **kwargs)
        calls["n"] += 1
        if bad_calls(calls["n"]):
            r = r.copy()
            r[0] = np.nan
        return r, jac

    monkeypatch.setattr(Problem, "residual_and_jacobian", poisoned)
    return calls


def test_nan_residual_is_cut_and_recovers(scene_file: Path, monkeypatch):
    scene = load_scene_file(scene_file, ["dynamic.t_end=0.02"])
    clean = solve_dynamic(Problem(scene), progress=False)
    calls = _poison(monkeypatch, lambda n: n in (30, 31))  # two poisoned evaluations mid-run
    result = solve_dynamic(Problem(scene), progress=False)
    # the poisoned evaluations happened; Newton recovered from them (a non-finite trial is
    # halved, redone from a fresh Jacobian, or its step cut) and the run converged
    assert calls["n"] > 31
    assert result.converged
    assert all(np.all(np.isfinite(x)) for x in result.x)
    # the cut steps land on the same nominal grid and agree with the clean run closely
    problem = Problem(scene)
    (q, phi), (q0, phi0) = problem.nodal(result.x[-1]), problem.nodal(clean.x[-1])
    print("max |q - q_clean|", np.max(np.abs(q - q0)), "|phi - phi_clean|",
          np.max(np.abs(phi - phi0)), "of", np.max(np.abs(phi0)))
    # one halved step changes the time-discretization error: measured 4.8e-6 m of a
    # 2e-3 m sag, and 3.7e-4 of |φ|
    assert np.max(np.abs(q - q0)) <= 1.5e-5
    assert np.max(np.abs(phi - phi0)) <= 1e-3 * np.max(np.abs(phi0))


def test_nan_for_good_stops_with_clean_error(scene_file: Path, tmp_path: Path, monkeypatch):
    scene = load_scene_file(scene_file, ["dynamic.t_end=0.02"])
    _poison(monkeypatch, lambda n: n > 25)
    with pytest.raises(SolveError) as info:
        run_scene(scene, tmp_path / "nan")
    text = str(info.value)
    assert "non-finite residual" in text and "dynamic step" in text and "t = " in text
    summary = json.loads((tmp_path / "nan" / "summary.json").read_text())
    assert summary["solver"]["converged"] is False
    assert summary["solver"]["message"] == text
    for path in (tmp_path / "nan" / "steps").glob("step_*.npz"):
        with np.load(path) as data:
            assert np.all(np.isfinite(data["x"]))


def test_resumed_wired_run_reports_every_output_step(tmp_path: Path):
    """A bimorph driven by a source (test_electrodes), interrupted and resumed: the terminal
    histories and the result files span every output step from t = 0, as the uninterrupted
    run's do (the resumed solve holds only its own states; the journal holds them all)."""
    from test_electrodes import bimorph

    from piezoancf.scene.schema import load_scene_dict

    data = bimorph(parallel=False)
    data.update(analysis="dynamic", output={"plots": False},
                dynamic={"t_end": 0.01, "dt": 5e-4, "rho_inf": 1.0, "output_every": 2})
    scene = load_scene_dict(data)
    with ctrl_c_at(25), pytest.raises(SolveError, match="interrupted"):
        run_scene(scene, tmp_path / "part")
    assert 0 < read_checkpoint(tmp_path / "part").step < 20
    with pytest.raises(pz.SceneError, match="--resume"):  # it stopped at once: no results yet
        pz.Result.load(tmp_path / "part")
    resumed = run_scene(scene, tmp_path / "part", resume=True)
    full = run_scene(scene, tmp_path / "full")
    assert len(resumed["terminals"]["t"]) == 11
    assert resumed["terminals"] == full["terminals"]
    a, b = pz.Result.load(tmp_path / "part"), pz.Result.load(tmp_path / "full")
    assert a.n_steps == 11 and np.array_equal(a.states, b.states)
