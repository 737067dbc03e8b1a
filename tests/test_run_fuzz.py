"""Generated scenes that run, and repeated runs into one folder (issue 20, item 6).

test_scene_fuzz.py mutates the packaged scenes' existing keys; this generator builds scenes
from parts: ``effects`` lists, grounds and electrodes (overlapping or not), probes, thin and
thick plates, and dynamic runs with violent parameters (huge dt, voltages, gravity; t_end off
the dt grid). Each generated scene is fed to the scene loader, to ``Problem`` and, when small,
to the solver, and the same scene is built through the Python API (``Model`` calls, numpy
numbers) and solved there. Allowed outcomes: a result that passed every check (finite, no
inverted element, the energy audit; ending exactly at t_end), or one PiezoError of one line.

Repeated and concurrent runs into one folder: any sequence of runs, interrupted or not, with
or without --overwrite/--resume, leaves a final summary and only the last run's files.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from typing import Any

import hypothesis.strategies as st
import numpy as np
from hypothesis import HealthCheck, given, settings

import piezoancf as pz
from piezoancf import cli, loads
from piezoancf.errors import PiezoError, SolveError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import EFFECTS, load_scene_dict
from piezoancf.solvers.genalpha import solve_dynamic
from piezoancf.solvers.static import solve_static

L = 0.1  # m, the generated plates' length and width
EDGES = [{"x": 0.0}, {"x": L}, {"y": 0.0}, {"x": [0.0, 0.05]}]


def _check_one_line(exc: PiezoError) -> None:
    assert "\n" not in str(exc) and str(exc), repr(exc)


@st.composite
def generated_scenes(draw) -> dict[str, Any]:
    analysis = draw(st.sampled_from(["static", "dynamic"]))
    doc: dict[str, Any] = {
        "analysis": analysis, "material": "pvdf",
        "plate": {"length": L, "width": L,
                  "thickness": draw(st.sampled_from([1e-3, 1e-3, 1e-2, 1e-2, 0.05, L, 0.2])),
                  "mesh": [draw(st.integers(1, 2)), draw(st.integers(1, 2))]},
    }
    if draw(st.booleans()):
        doc["effects"] = draw(st.lists(st.sampled_from(EFFECTS), min_size=0, max_size=5))
    bcs = [{"at": {"x": 0.0}, "fix": draw(st.sampled_from(["clamp", "pin", ["ux", "uy"]]))}]
    if draw(st.booleans()):  # an electric support
        bcs.append({"at": draw(st.sampled_from(EDGES)), "fix": "ground"})
    doc["bc"] = bcs
    load_list = []
    for _ in range(draw(st.integers(0, 2))):
        kind = draw(st.sampled_from(["voltage", "surface_charge", "gravity", "edge_force"]))
        if kind in ("voltage", "surface_charge"):
            size = draw(st.sampled_from([1.0, 1e3, 1e9] if kind == "voltage"
                                        else [1e-3, 1.0, 10.0]))
            load: dict[str, Any] = {"kind": kind, "region": draw(st.sampled_from(
                ["all", {"x": [0.0, 0.05]}, {"x": [0.05, L]}]))}
            if analysis == "dynamic" and draw(st.booleans()):
                load.update(amplitude=size, frequency=draw(st.sampled_from([10.0, 1e4])))
            else:
                load["value"] = size
        elif kind == "gravity":
            load = {"kind": kind, "g": [0.0, 0.0, -draw(st.sampled_from([9.81, 1e6]))]}
        else:
            load = {"kind": kind, "at": {"x": L},
                    "force": [0.0, 0.0, draw(st.sampled_from([1e-6, 1e-2, 10.0]))]}
        load_list.append(load)
    doc["load"] = load_list
    doc["probe"] = [{"name": draw(st.sampled_from(["A", "B"])) + str(i),
                     "at": {"x": L, "y": draw(st.sampled_from([0.0, L]))},
                     "quantities": draw(st.lists(st.sampled_from(["ux", "uz", "phi", "uq"]),
                                                 min_size=1, max_size=2, unique=True))}
                    for i in range(draw(st.integers(0, 2)))]
    if analysis == "dynamic":
        dt = draw(st.sampled_from([1e-4, 1e-3, 0.5]))
        doc["dynamic"] = {"dt": dt, "t_end": dt * draw(st.sampled_from([1.0, 1.5, 2.0, 2.4])),
                          "rho_inf": draw(st.sampled_from([0.0, 0.8, 1.0]))}
    return doc


def _outcome_of_solve(problem: Problem) -> None:
    scene = problem.scene
    try:
        if scene.analysis == "dynamic":
            result = solve_dynamic(problem, progress=False)
            assert abs(result.t[-1] - scene.dynamic.t_end) <= 1e-12 * scene.dynamic.t_end
        else:
            result = solve_static(problem)
            assert all(np.all(np.isfinite(s.x)) for s in result.steps)
        assert result.converged
    except SolveError as exc:
        _check_one_line(exc)


@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(generated_scenes())
def test_generated_scenes_run_or_fail_cleanly(doc):
    try:
        scene = load_scene_dict(doc)
        problem = Problem(scene, "c")
    except PiezoError as exc:
        _check_one_line(exc)
        return
    _outcome_of_solve(problem)


def _model_of(doc: dict[str, Any]) -> pz.Model:
    """The same scene through the Python API (numpy numbers where a user might pass them)."""
    model = pz.Model(analysis=doc["analysis"])
    if "effects" in doc:
        model.effects = doc["effects"]
    plate = doc["plate"]
    model.add_plate(size=np.array([plate["length"], plate["width"]]),
                    thickness=np.float64(plate["thickness"]),
                    mesh=tuple(np.int64(n) for n in plate["mesh"]), material=doc["material"])
    for bc in doc["bc"]:
        model.fix(bc["at"], bc["fix"])
    for load in doc["load"]:
        kind = load["kind"]
        if kind == "voltage":
            model.add_load(loads.Voltage(value=load.get("value"), amplitude=load.get("amplitude"),
                                         frequency=load.get("frequency"), region=load["region"]))
        elif kind == "surface_charge":
            model.add_load(loads.SurfaceCharge(load.get("value"), region=load["region"],
                                               amplitude=load.get("amplitude"),
                                               frequency=load.get("frequency")))
        elif kind == "gravity":
            model.add_load(loads.Gravity(np.array(load["g"])))
        else:
            model.add_load(loads.EdgeForce(load["at"], load["force"]))
    for probe in doc["probe"]:
        model.add_probe(probe["name"], probe["at"]["x"], probe["at"]["y"],
                        quantities=probe["quantities"])
    return model


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(generated_scenes())
def test_generated_scenes_through_the_python_api(doc):
    try:
        Problem(load_scene_dict(doc), "c")
        accepted = True
    except PiezoError:
        accepted = False
    try:
        model = _model_of(doc)
    except PiezoError as exc:
        _check_one_line(exc)
        # what a scene file takes, the API takes (numpy numbers included)
        assert not accepted, f"the scene file is accepted, the API refuses it: {exc}"
        return
    try:
        if doc["analysis"] == "dynamic":
            dyn = doc["dynamic"]
            result = model.solve_dynamic(np.float64(dyn["t_end"]), dyn["dt"],
                                         rho_inf=dyn["rho_inf"], backend="c")
            assert result.times is not None
            assert abs(result.times[-1] - dyn["t_end"]) <= 1e-12 * dyn["t_end"]
        else:
            result = model.solve_static(backend="c")
        u = result.displacement(np.array([L, L / 2]), np.array([0.0, L]))
        assert u.shape == (2, 3) and np.all(np.isfinite(u))
    except PiezoError as exc:
        _check_one_line(exc)


# ------------------------------------------------------------------ one folder, many runs
RUN_KINDS = {  # small runs: (scene, overrides)
    "static": ("paper-4.1", ["plate.mesh=[2,2]", "static.steps=2", "output.plots=false"]),
    "dynamic": ("paper-4.4", ["plate.mesh=[2,2]", "dynamic.t_end=0.003",
                              "output.plots=false"]),
    "violent": ("paper-4.3", ["plate.mesh=[2,2]", "load.0.amplitude=1e9",
                              "output.plots=false"]),  # fails its checks in the first step
}


@contextlib.contextmanager
def interrupted_after(calls: int | None):
    """Ctrl-C inside the solver after ``calls`` residual evaluations (None: never)."""
    if calls is None:
        yield
        return
    original = Problem.residual_and_jacobian
    count = {"n": 0}

    def interrupt(self, *args, **kwargs):
        count["n"] += 1
        if count["n"] == calls:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    Problem.residual_and_jacobian = interrupt  # type: ignore[method-assign]
    try:
        yield
    finally:
        Problem.residual_and_jacobian = original  # type: ignore[method-assign]


@settings(max_examples=10, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(sorted(RUN_KINDS)),
                          st.sampled_from([None, "--overwrite", "--resume"]),
                          st.sampled_from([None, 5, 14])), min_size=2, max_size=4))
def test_repeated_runs_into_one_folder(tmp_path_factory, runs):
    out = tmp_path_factory.mktemp("repeat") / "out"
    previous: str | None = None
    for kind, flag, interrupt in runs:
        scene, overrides = RUN_KINDS[kind]
        argv = ["run", scene, *[a for o in overrides for a in ("--set", o)]]
        argv += ["--resume", str(out)] if flag == "--resume" else ["--out", str(out)]
        if flag == "--overwrite":
            argv.append(flag)
        with interrupted_after(interrupt), contextlib.redirect_stderr(sys.stdout):
            code = cli.main(argv)
        assert code in (0, 2, 3, 4, 130), code
        if code == 4:  # refused: an interrupted run is there and no flag was given
            assert previous == "interrupted" and flag is None
        if code in (0, 3, 130):
            summary = json.loads((out / "summary.json").read_text())
            assert summary["status"] == {0: "finished", 3: "failed", 130: "interrupted"}[code]
            # a dynamic run's journal and result files start at t = 0
            steps = summary["solver"]["steps"] + 1 if "steps" in summary["solver"] \
                else summary["solver"]["load_steps"]
            if code in (3, 130):  # the journal stays; no step of an older run in it
                kept = len(list((out / "steps").glob("step_*.npz")))
                assert kept == steps, (kept, summary["solver"])
            else:
                assert not (out / "steps").exists()
            if code == 0 or (code == 3 and steps):  # the result files: this run's steps
                result = pz.Result.load(out)
                assert result.n_steps == steps and result.scene.name == scene
            assert summary["scene"] == scene
            previous = summary["status"]
        assert not list(out.glob("**/*.tmp")) if out.exists() else True


def test_concurrent_runs_into_one_folder(tmp_path):
    out = tmp_path / "both"
    argv = [sys.executable, "-m", "piezoancf.cli", "run", "paper-4.4", "--set",
            "plate.mesh=[2,2]", "--set", "dynamic.t_end=0.03", "--set", "output.plots=false",
            "--out", str(out)]
    procs = [subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = [(p.wait(timeout=120), p.stderr.read() if p.stderr else "") for p in procs]
    codes = sorted(code for code, _ in results)
    for code, err in results:
        assert "Traceback" not in err, err
        if code == cli.EXIT_OUTPUT:
            assert "another piezoancf run" in err
    assert codes in ([0, 0], [0, cli.EXIT_OUTPUT]), results
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "finished"
    assert pz.Result.load(out).n_steps == 31 and not (out / "steps").exists()
    assert not list(out.glob("**/*.tmp"))


def test_generator_covers_each_defect():
    """The generator can produce every defect of the issue (a guard that it keeps doing so):
    violent dynamics, t_end off the grid, ground on an electrode, a thick plate, effects
    without bending under an out-of-plane load."""
    found = set()

    @settings(max_examples=200, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(generated_scenes())
    def collect(doc):
        dyn = doc.get("dynamic", {})
        if dyn.get("dt") == 0.5 or any(l.get("amplitude") == 1e9 or l.get("g", [0, 0, 0])[2]
                                       == -1e6 for l in doc["load"]):
            found.add("violent")
        if dyn and round(dyn["t_end"] / dyn["dt"], 6) != round(dyn["t_end"] / dyn["dt"]):
            found.add("off-grid")
        if any(b["fix"] == "ground" for b in doc["bc"]) and any(
                l["kind"] == "voltage" for l in doc["load"]):
            found.add("ground+voltage")
        if doc["plate"]["thickness"] >= L:
            found.add("thick")
        if "effects" in doc and "bending" not in doc["effects"] and any(
                l["kind"] in ("gravity", "edge_force") for l in doc["load"]):
            found.add("no bending")

    collect()
    assert found == {"violent", "off-grid", "ground+voltage", "thick", "no bending"}, found
