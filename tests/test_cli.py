"""The command line as SCENES.md fixes it: run, list, explain, --set, exit codes, summary."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from piezoancf.cli import EXIT_BAD_INPUT, EXIT_SOLVE_FAILED, main
from piezoancf.scene.materials import PVDF


def test_run_writes_the_contracted_summary_and_files(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "paper-4.1", "--out", str(out), "--set", "plate.mesh=[3,3]"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scene", "analysis", "effects", "unknowns", "backend", "probes", "solver",
                "wall_time_s"):
        assert key in summary
    assert summary["scene"] == "paper-4.1" and summary["analysis"] == "static"
    assert summary["solver"]["converged"] is True
    # 4×4 nodes × 12 unknowns, minus the in-plane model's 3 per node and the corner clamp's
    # ux, uy, rx_y (its other held coordinates, rx_z and ry_z, are out of plane)
    assert summary["unknowns"] == {"mechanical": 16 * 9 - 3 * 16 - 3, "electrical": 48,
                                   "multipliers": 0}
    # the result files, read back by meshio's own XDMF reader (what ParaView reads)
    import meshio

    with meshio.xdmf.TimeSeriesReader(out / "results.xdmf") as reader:
        points, _ = reader.read_points_cells()
        assert reader.num_steps == 1
        t, point_data, _ = reader.read_data(0)
    assert t == 1.0 and point_data["displacement"].shape == (16, 3)
    # the probe at the node A equals the nodal displacement written there
    node_a = int(np.flatnonzero((np.abs(points[:, :2] - [0.1, 0.1]) < 1e-12).all(axis=1))[0])
    assert np.isclose(summary["probes"]["A"]["ux"], point_data["displacement"][node_a, 0],
                      rtol=1e-12)
    assert (out / "results.h5").exists() and (out / "contours.png").exists()
    assert not (out / "steps").exists()  # the journal goes once the run has finished


def test_set_override_changes_the_result_linearly(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    main(["run", "paper-4.1", "--out", str(a), "--set", "plate.mesh=[2,2]"])
    main(["run", "paper-4.1", "--out", str(b), "--set", "plate.mesh=[2,2]",
          "--set", "load.0.value=0.005"])
    ua = json.loads((a / "summary.json").read_text())["probes"]["A"]["ux"]
    ub = json.loads((b / "summary.json").read_text())["probes"]["A"]["ux"]
    # 4.1 is the free plate (FORMULATION §10.1, §12): u_x(A) = L (sqrt(1 + 2 d31 Ẽ_z) − 1),
    # Ẽ_z = −q/χ^T, so the override is seen exactly (the old check, u ∝ q within 1e-3, left
    # the Green–Lagrange departure of 5.4e-4 unchecked); measured 2e-13 and 5.0e-10
    for u, q in ((ua, 0.01), (ub, 0.005)):
        expected = 0.1 * (math.sqrt(1.0 + 2.0 * PVDF.d31 * (-q / PVDF.chi_T)) - 1.0)
        assert u == pytest.approx(expected, rel=2e-9), q


@pytest.mark.parametrize("override, key", [
    ("plate.thickness=0", "plate.thickness"),
    ("plate.thikness=1e-3", "plate.thikness"),
    ("load.0.kind=\"surface_chrage\"", "load.0.kind"),
])
def test_bad_input_exits_2_with_one_line_naming_the_key(tmp_path, capsys, override, key):
    out = tmp_path / "bad"
    assert main(["run", "paper-4.1", "--out", str(out), "--set", override]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and "Traceback" not in err
    assert not (out / "summary.json").exists()


def test_unheld_plate_fails_cleanly_and_says_where(tmp_path, capsys):
    out = tmp_path / "free"
    code = main(["run", "paper-4.2", "--out", str(out), "--set", "bc=[]"])
    assert code == EXIT_SOLVE_FAILED
    err = capsys.readouterr().err
    assert "rigid-body motion" in err and "translation along x" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"]["converged"] is False
    assert "rigid-body motion" in summary["solver"]["message"]


def test_list_and_explain(capsys):
    assert main(["list"]) == 0
    listing = capsys.readouterr().out
    for name in ("paper-4.1", "paper-4.2", "paper-4.3", "paper-4.4"):
        assert name in listing
    assert main(["explain", "paper-4.2"]) == 0
    text = capsys.readouterr().out
    assert "+ piezo" in text and "- bending" in text and "in-plane" in text
    assert "pz_coupled_inplane_element" in text and "membrane + piezo + dielectric" in text
    assert "pz_bending_element" not in text and "pz_coupled_element" not in text
    assert "warning" not in text
    # a line clamp: position, the slope along the line and no rotation about it (7 a node)
    assert "support bc.0 (clamp at { x = 0 }, 7 node(s)): holds ux, uy, uz, rx_z, ry_x, ry_y, " \
        "ry_z on 7 node(s)" in text


def test_explain_json_is_what_a_run_reports(tmp_path, capsys):
    """explain --json: machine-readable, and its effects and unknown counts are the ones
    the run of the same scene reports in summary.json."""
    assert main(["explain", "paper-4.1", "--set", "plate.mesh=[2,2]", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert main(["run", "paper-4.1", "--set", "plate.mesh=[2,2]", "--set", "output.plots=false",
                 "--json", "--out", str(tmp_path / "r")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [e["effect"] for e in data["effects"] if e["on"]] == summary["effects"]
    counts = dict(data["unknowns"])
    assert counts.pop("total") == sum(summary["unknowns"].values())
    assert counts == summary["unknowns"] and data["model"] == summary["model"]
    assert data["supports"][0]["nodes"] == 1 and data["backend"] == summary["backend"]


def test_explain_warns_of_one_element_across_with_bending(capsys):
    """The element is non-conforming: one element across a curling plate finds kinks
    (docs/limits.md, 'One element across')."""
    assert main(["explain", "hard-rollup", "--set", "plate.mesh=[16,1]"]) == 0
    assert "warning: one element across the width (y) with bending on" in capsys.readouterr().out
    for mesh in ("[16,2]", "[1,1]"):  # two across; or bending off (a 1×1 in-plane patch)
        scene = "hard-rollup" if mesh == "[16,2]" else "paper-4.1"
        assert main(["explain", scene, "--set", f"plate.mesh={mesh}"]) == 0
        assert "warning: one element across" not in capsys.readouterr().out


def test_dynamic_run_writes_histories_energy_and_series(tmp_path):
    """10 steps with output_every = 2: the histories and the result files hold t = 0 and
    every second step, nothing else."""
    import piezoancf as pz

    out = tmp_path / "pendulum"
    assert main(["run", "paper-4.4", "--out", str(out), "--set", "plate.mesh=[2,2]",
                 "--set", "dynamic.t_end=0.01", "--set", "dynamic.output_every=2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    t = summary["probes"]["t"]
    assert len(t) == 6 and np.isclose(t[-1], 0.01)
    assert len(summary["probes"]["C"]["uz"]) == len(t)
    energy = summary["energy"]
    assert set(energy) == {"kinetic", "gravity", "elastic", "electric", "total"}
    assert energy["gravity"][0] == 0.0 and energy["gravity"][-1] < 0  # it falls
    assert summary["unknowns"]["multipliers"] == 3
    assert (out / "energy.png").exists()
    result = pz.Result.load(out)
    np.testing.assert_allclose(result.times, t, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(result.history["C"]["uz"], summary["probes"]["C"]["uz"])
    # the corner's displacement at every output step is the probe's history
    uz = [result.displacement(0.3, 0.3, step=k)[2] for k in range(result.n_steps)]
    np.testing.assert_allclose(uz, summary["probes"]["C"]["uz"], rtol=1e-12, atol=1e-15)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "energy.png", "probes.png", "results.h5", "results.xdmf", "summary.json"]


# ------------------------------------------------------------------ conventions
def _python_m(*args, **kw):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "piezoancf", *args], text=True, **kw)


def test_python_m_and_version():
    import piezoancf

    proc = _python_m("--version", capture_output=True)
    assert proc.returncode == 0 and proc.stdout.strip() == f"piezoancf {piezoancf.__version__}"


def test_a_closed_stdout_ends_the_command_quietly():
    """``piezoancf list | head -1``: the reader is gone before the listing is written."""
    import os

    read, write = os.pipe()
    os.close(read)  # every write to the pipe fails with EPIPE
    try:
        proc = _python_m("list", stdout=write, stderr=-1)  # -1: subprocess.PIPE
    finally:
        os.close(write)
    assert proc.returncode == 141
    assert proc.stderr == ""  # no traceback, no "Exception ignored" from the final flush


def test_run_prints_prose_and_the_summary_with_json(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "paper-4.1", "--out", str(out), "--set", "plate.mesh=[2,2]"]) == 0
    captured = capsys.readouterr()
    # progress is only shown with -v; stderr holds only the physical-validity warnings
    # (paper-4.1's 94 MV/m is beyond PVDF's breakdown and coercive fields)
    assert [line for line in captured.err.splitlines()
            if not line.startswith("piezoancf: warning: ")] == []
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["warnings"]) == 2
    text = captured.out
    assert text.startswith("paper-4.1: finished (static, 1 load step(s)")
    assert f"A: ux = {summary['probes']['A']['ux']:.6g}" in text and str(out) in text
    with pytest.raises(json.JSONDecodeError):
        json.loads(text)
    assert main(["run", "paper-4.1", "--out", str(out), "--set", "plate.mesh=[2,2]",
                 "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["probes"] == summary["probes"] and printed["status"] == "finished"


def test_verbosity_goes_to_stderr_before_or_after_the_command(tmp_path, capsys):
    out = tmp_path / "v"
    for argv in (["-v", "run", "paper-4.1"], ["run", "paper-4.1", "-v"]):
        assert main([*argv, "--out", str(out), "--set", "plate.mesh=[2,2]"]) == 0
        err = capsys.readouterr().err
        assert "piezoancf: load step 1: load factor 1" in err and "finished in" in err
    # -q keeps the one error line, and only that
    assert main(["run", "paper-4.1", "-q", "--out", str(out), "--set", "plate.mesh=0"]) == \
        EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("piezoancf: error: plate.mesh")
    # main() leaves the library's logging as it found it (it may run inside a program)
    import logging

    logger = logging.getLogger("piezoancf")
    assert logger.propagate and logger.level == logging.NOTSET
    assert [type(h) for h in logger.handlers] == [logging.NullHandler]


def test_list_json_is_the_packaged_scenes(capsys):
    from piezoancf.scene.schema import packaged_scenes

    assert main(["list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == list(packaged_scenes())
    assert {r["analysis"] for r in rows} == {"static", "dynamic", "modal", "harmonic"}
