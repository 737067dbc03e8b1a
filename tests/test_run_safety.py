"""Runs that never report garbage as converged and never lose a finished result (issue 20).

1. Every dynamic step is checked before it is kept: finite state, no inverted element, and
   the energy audit (checks.EnergyAudit). A violation exits 3 naming the time and the check,
   keeps the finished steps and ends the summary "failed".
2. The output folder: one writer at a time, an interrupted run is never replaced silently,
   a rerun never mixes with the old run's files, every write fails with one line (exit 4),
   the summary's status is always final.
3. Resume trusts only what checks out: checkpoints and kept steps against checksums;
   Result.load on damaged or foreign files gives one clear error.
"""

from __future__ import annotations

import errno
import json
import os
import re
import signal
from pathlib import Path

import numpy as np
import pytest
from interrupts import ctrl_c_at

import piezoancf as pz
from piezoancf import cli
from piezoancf.errors import SolveError
from piezoancf.fem.assembly import Problem
from piezoancf.io.output import RunFolder
from piezoancf.scene.schema import load_scene_file
from piezoancf.solvers import newton
from piezoancf.solvers.checks import ENERGY_GROWTH_TOLERANCE, EnergyAudit
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.newton import NewtonCosts

PENDULUM = ["plate.mesh=[3,3]", "output.plots=false"]


@pytest.fixture(autouse=True, scope="module")
def given_newton_costs():
    """These tests interrupt runs after a count of residual evaluations: modified Newton's
    costs are given, not measured (a measurement evaluates residuals too)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(newton, "measure_costs", lambda system: NewtonCosts(1e-3, 4e-3))
        yield


def run(capsys, *args: str) -> tuple[int, str]:
    """The command line in this process: (exit status, stderr)."""
    code = cli.main(["run", *args])
    return code, capsys.readouterr().err


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ------------------------------------------------------------------ 1. dynamic checks
def test_unresolved_pendulum_fails_the_energy_audit(tmp_path, capsys):
    """paper-4.4 at dt = 0.05 s (20 steps a second; ρ∞ = 1): Newton converges at every step,
    but the energy grows past the audit's bound after t = 0.3 s (measured: at the step to
    0.4 s or to 0.45 s; which one depends on the root Newton finds in the unresolved step
    equations, which have several): exit 3 naming the time and the audit, the steps before
    kept (finite), summary "failed"."""
    out = tmp_path / "dt"
    code, err = run(capsys, "paper-4.4", "--set", "plate.mesh=[4,4]", "--set",
                    "dynamic.dt=0.05", "--set", "dynamic.t_end=0.6", "--out", str(out))
    line = one_line(err)
    assert code == cli.EXIT_SOLVE_FAILED
    assert "energy audit" in line and "rho_inf = 1" in line
    failed = re.search(r"dynamic step (\d+)/12 \(t = ([\d.]+) s to ([\d.]+) s\)", line)
    assert failed, line
    step = int(failed.group(1))
    assert 7 <= step <= 11 and float(failed.group(2)) == pytest.approx(0.05 * (step - 1))
    s = summary(out)
    assert s["status"] == "failed" and s["solver"]["converged"] is False
    kept = sorted((out / "steps").glob("step_*.npz"))  # t = 0 and each finished step
    assert len(kept) == s["solver"]["steps"] + 1 == step
    for path in kept:
        with np.load(path) as data:
            assert np.all(np.isfinite(data["x"]))
    # the finished steps are also a result file set, which Result.load opens
    result = pz.Result.load(out)
    assert result.n_steps == step and result.stats["converged"] is False
    np.testing.assert_allclose(result.times, 0.05 * np.arange(step), rtol=0, atol=1e-12)


@pytest.mark.parametrize("overrides, check", [
    # 1e9 V on a 1 mm PVDF film (a free strain of order 20): the elements collapse or fold
    # within the first step
    (["load.0.amplitude=1e9", "plate.mesh=[3,3]"], "inverted"),
    # g = 1e6 m/s²: the plate is thrown through itself within two steps
    (["load.0.g=[0,0,-1e6]", "plate.mesh=[4,4]"], "inverted"),
])
def test_violent_runs_stop_with_the_check_named(overrides, check, tmp_path, capsys):
    scene = "paper-4.3" if "amplitude" in overrides[0] else "paper-4.4"
    out = tmp_path / "violent"
    args = [a for o in overrides for a in ("--set", o)]
    code, err = run(capsys, scene, *args, "--set", "output.plots=false", "--out", str(out))
    line = one_line(err)
    assert code == cli.EXIT_SOLVE_FAILED and check in line and "check failed" in line
    assert "t = " in line
    assert summary(out)["status"] == "failed"


def test_energy_audit_holds_on_a_long_conservative_run():
    """paper-4.4 (ρ∞ = 1, no dissipation) over its whole 1 s on 2×2 at dt = 4e-3 (the fall
    and the swing back, kinetic energy up to 0.7 m g L): the audit passes at every step;
    independently of the audit, the recorded total energy (T + V_g + U + U_e, zero at the
    start) stays within the bound's share of m g L (the §8 scale)."""
    problem = Problem(load_scene_file("paper-4.4", ["plate.mesh=[2,2]", "dynamic.dt=4e-3"]))
    result = solve_dynamic(problem, progress=False)  # raises if the audit fails
    plate, mat = problem.scene.plate, problem.material
    mgl = mat.density * plate.thickness * plate.length * plate.width * 9.81 * plate.length
    drift = np.max(np.abs(np.array(result.energy["total"]))) / mgl
    assert result.converged and result.steps == 250
    assert max(result.energy["kinetic"]) > 0.5 * mgl
    assert drift < ENERGY_GROWTH_TOLERANCE, drift


def test_energy_audit_books_the_work_of_a_voltage_source():
    """paper-4.3 up to the voltage's first peak (t = 25 ms): the electrodes' source does
    work ∫ V dQ (about C V²/2 into the film's enthalpy). Replayed step by step through an
    EnergyAudit (the run itself had its checks off), the booked work is most of the energy
    scale and the balance E − E0 − W closes, both ways, far inside the bound; without the
    booking the same run would violate it."""
    problem = Problem(load_scene_file("paper-4.3", ["plate.mesh=[3,3]", "dynamic.t_end=0.025"]))
    res = solve_dynamic(problem, progress=False, checks=False)
    audit = EnergyAudit(problem, problem.reference_state(), 1.0)
    audit.start(res.x[0], res.v[0], res.lam[0], res.t[0])
    worst = 0.0
    for k in range(1, len(res.t)):
        assert audit.check(res.t[k - 1], res.x[k - 1], res.t[k], res.x[k], res.v[k],
                           res.lam[k]) is None
        parts = audit.parts(res.x[k], res.v[k], res.t[k])
        assert audit.e0 is not None
        worst = max(worst, abs(sum(parts.values()) - sum(audit.e0.values()) - audit.work)
                    / audit.scale)
    assert abs(audit.work) > 0.5 * audit.scale, (audit.work, audit.scale)
    assert worst < 1e-3 * ENERGY_GROWTH_TOLERANCE
    unbooked = abs(audit.work) / audit.scale
    assert unbooked > ENERGY_GROWTH_TOLERANCE  # without the booking: a violation


def test_dynamic_ends_exactly_at_t_end():
    """t_end not a multiple of dt: the last step is shorter and the run ends at t_end."""
    for t_end, n in ((0.0014, 2), (0.0015, 2), (0.002, 2)):
        problem = Problem(load_scene_file("paper-4.4", PENDULUM + [f"dynamic.t_end={t_end}"]))
        result = solve_dynamic(problem, progress=False)
        assert result.steps == n and result.t[-1] == pytest.approx(t_end, abs=1e-15)


# ------------------------------------------------------------------ 2. the output folder
def test_second_writer_is_refused(tmp_path, capsys):
    out = tmp_path / "locked"
    with RunFolder(out):  # another run holds the folder
        code, err = run(capsys, "paper-4.1", "--set", "plate.mesh=[2,2]", "--out", str(out))
    assert code == cli.EXIT_OUTPUT and "another piezoancf run" in one_line(err)
    assert not (out / "summary.json").exists()


def test_interrupted_run_is_kept_unless_resume_or_overwrite(tmp_path, capsys):
    out = tmp_path / "int"
    args = ["paper-4.4", *[a for o in PENDULUM + ["dynamic.t_end=0.004"] for a in ("--set", o)]]
    with ctrl_c_at(12):
        code, _ = run(capsys, *args, "--out", str(out))
    assert code == cli.EXIT_INTERRUPTED and summary(out)["status"] == "interrupted"
    steps = sorted(p.name for p in (out / "steps").glob("*.npz"))
    assert steps and (out / "checkpoint.npz").exists()
    code, err = run(capsys, *args, "--out", str(out))  # the same command again
    line = one_line(err)
    assert code == cli.EXIT_OUTPUT and "--resume" in line and "--overwrite" in line
    assert sorted(p.name for p in (out / "steps").glob("*.npz")) == steps
    assert summary(out)["status"] == "interrupted"
    code, _ = run(capsys, *args, "--out", str(out), "--overwrite")
    assert code == 0 and summary(out)["status"] == "finished"
    # a finished run keeps its result files, not the journal and checkpoint --resume needs
    assert not (out / "steps").exists() and not (out / "checkpoint.npz").exists()
    assert pz.Result.load(out).n_steps == 5  # t = 0 and the 4 steps
    # --out and --resume through two spellings of the same folder: the same folder (the
    # run is finished, so resuming has nothing left to do)
    code, err = run(capsys, *args, "--out", str(out / ".." / "int"), "--resume", str(out))
    assert code == 0 and "same folder" not in err and summary(out)["status"] == "finished"


def test_rerun_replaces_the_old_files(tmp_path, capsys):
    """A dynamic run (5 output steps, energy and probe plots), then a static run into the
    same folder: nothing of the first is left; each is one result file set."""
    out = tmp_path / "re"
    code, _ = run(capsys, "paper-4.4", "--set", "plate.mesh=[2,2]", "--set",
                  "dynamic.t_end=0.004", "--out", str(out))
    assert code == 0 and (out / "energy.png").exists()
    assert pz.Result.load(out).n_steps == 5
    code, _ = run(capsys, "paper-4.1", "--set", "plate.mesh=[2,2]", "--set", "static.steps=2",
                  "--out", str(out))
    assert code == 0
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["contours.png", "results.h5", "results.xdmf", "summary.json"]
    result = pz.Result.load(out)  # both load steps, labelled by their load factor
    assert result.scene.name == "paper-4.1" and list(result.load_factors) == [0.5, 1.0]
    assert summary(out)["scene"] == "paper-4.1"


def test_unwritable_places_fail_with_one_line(tmp_path, capsys, monkeypatch):
    base = ["paper-4.1", "--set", "plate.mesh=[2,2]"]
    afile = tmp_path / "a-file"
    afile.write_text("x")
    code, err = run(capsys, *base, "--out", str(afile))
    assert code == cli.EXIT_OUTPUT and "is a file" in one_line(err)
    code, err = run(capsys, *base, "--out", str(afile / "sub"))
    assert code == cli.EXIT_OUTPUT and "a-file" in one_line(err)
    blocked = tmp_path / "blocked"
    (blocked / ".piezoancf.lock").mkdir(parents=True)  # a file it needs is a directory
    code, err = run(capsys, *base, "--out", str(blocked))
    assert code == cli.EXIT_OUTPUT and "is a directory" in one_line(err)
    # the disk fills up at the fields: one line, exit 4, the summary still says "failed"
    full = tmp_path / "full"

    def no_space(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np, "savez", no_space)  # every .npz write; the summary is JSON
    code, err = run(capsys, *base, "--out", str(full))
    assert code == cli.EXIT_OUTPUT and "the disk is full" in one_line(err)
    assert summary(full)["status"] == "failed"


def test_summary_status_is_always_final(tmp_path, capsys, monkeypatch):
    """An exception after the converged solve (plotting), and a Ctrl-C during the final
    writes followed by a second Ctrl-C during the summary: the summary is complete and says
    "failed" / "interrupted"; the second Ctrl-C gives no traceback."""
    base = ["paper-4.1", "--set", "plate.mesh=[2,2]"]

    def broken_plot(*args, **kwargs):
        raise RuntimeError("the plotting library broke")

    monkeypatch.setattr("piezoancf.io.plots.contour_plots", broken_plot)
    with pytest.raises(RuntimeError):
        run(capsys, *base, "--out", str(tmp_path / "plot"))
    s = summary(tmp_path / "plot")
    assert s["status"] == "failed" and "plotting library broke" in s["solver"]["message"]
    monkeypatch.undo()

    from piezoancf.io.output import ResultWriter

    def ctrl_c(self, *args, **kwargs):
        raise KeyboardInterrupt

    original = ResultWriter.write_summary

    def second_ctrl_c(self, data):
        if data.get("status") != "running":
            os.kill(os.getpid(), signal.SIGINT)  # arrives while the summary is written
        original(self, data)

    monkeypatch.setattr(ResultWriter, "write_results", ctrl_c)
    monkeypatch.setattr(ResultWriter, "write_summary", second_ctrl_c)
    code, err = run(capsys, *base, "--out", str(tmp_path / "int"))
    assert code == cli.EXIT_INTERRUPTED and "Traceback" not in err
    s = summary(tmp_path / "int")
    assert s["status"] == "interrupted" and "writing the results" in s["solver"]["message"]


# ------------------------------------------------------------------ 3. resume and files
@pytest.fixture(scope="module")
def interrupted(tmp_path_factory) -> tuple[Path, list[str]]:
    """An interrupted paper-4.4 run (3×3) with a checkpoint and 2 kept steps."""
    out = tmp_path_factory.mktemp("ck") / "run"
    args = ["paper-4.4", *[a for o in PENDULUM + ["dynamic.t_end=0.004",
                                                  "dynamic.output_every=2"]
                           for a in ("--set", o)]]
    scene = load_scene_file("paper-4.4", PENDULUM + ["dynamic.t_end=0.004",
                                                     "dynamic.output_every=2"])
    from piezoancf.io.run import run_scene

    with ctrl_c_at(16), pytest.raises(SolveError):
        run_scene(scene, out)
    assert (out / "checkpoint.npz").exists()
    return out, args


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("damage", ["empty", "truncated", "random", "altered"])
def test_damaged_checkpoint_is_named(interrupted, damage, tmp_path, capsys):
    src, args = interrupted
    out = _copy(src, tmp_path / damage)
    ck = out / "checkpoint.npz"
    data = ck.read_bytes()
    rng = np.random.default_rng(0)
    ck.write_bytes({"empty": b"", "truncated": data[: len(data) // 2],
                    "random": rng.bytes(4096),
                    "altered": data[:200] + bytes([data[200] ^ 1]) + data[201:]}[damage])
    code, err = run(capsys, *args, "--resume", str(out))
    line = one_line(err)
    assert code == cli.EXIT_BAD_INPUT and "checkpoint.npz" in line and "damaged" in line
    assert "pickled" not in line


def test_damaged_kept_step_is_named_and_good_resume_works(interrupted, tmp_path, capsys):
    src, args = interrupted
    out = _copy(src, tmp_path / "step")
    step = out / "steps" / "step_00001.npz"
    step.write_bytes(step.read_bytes()[:-10])
    code, err = run(capsys, *args, "--resume", str(out))
    assert code == cli.EXIT_BAD_INPUT and "step_00001.npz is damaged" in one_line(err)
    good = _copy(src, tmp_path / "good")
    code, _ = run(capsys, *args, "--resume", str(good / ".." / "good"))
    assert code == 0 and summary(good)["status"] == "finished"


def test_result_load_on_damaged_or_foreign_files(tmp_path):
    import h5py

    model = pz.load_scene("paper-4.1", ["plate.mesh=[2,2]"])
    saved = model.solve_static().save(tmp_path / "r")
    data = saved.read_bytes()
    with h5py.File(tmp_path / "foreign.h5", "w") as fh:  # HDF5, not a piezoancf result
        fh.create_dataset("a", data=np.arange(3))
    np.save(tmp_path / "plain.npy", np.arange(3))
    cases = {"empty.h5": b"", "truncated.h5": data[: len(data) // 3],
             "random.h5": np.random.default_rng(1).bytes(2000)}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
    for name in [*cases, "foreign.h5", "plain.npy", "missing.h5"]:
        with pytest.raises(pz.SceneError) as info:
            pz.Result.load(tmp_path / name)
        assert info.value.key == str(tmp_path / name) and "\n" not in str(info.value)
    assert pz.Result.load(saved).probes == model.solve_static().probes
