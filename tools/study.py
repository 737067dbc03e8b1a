"""What accuracy costs in time: run a scene over a grid of knobs, time it, measure its error.

``run_study("paper-4.1", {"plate.mesh": ["[2,2]", "[4,4]"], "backend": ["c", "python"]})``
runs every point of the cartesian product of the value lists (scene override keys, plus
the special keys ``backend`` = c/python and ``model`` = in-plane/plate), each timed as the
best of ``repeats`` wall times (scene set-up and solve; no files written), and records its
probe values and Newton iterations. Each probe quantity's error is measured against a
reference: the finest run of the grid (every accuracy knob at its finest value, see
:data:`KNOBS`), an explicit reference run (``["plate.mesh=[24,24]"]``), or a closed form
(a callable). Keys that are not accuracy knobs (``load.0.value``) are parameters: the grid
is then a parameter sweep, and each parameter value gets its own reference.

Runs are independent and go through Dask (``dask.distributed``): a ``LocalCluster`` with
``workers`` single-threaded worker processes by default, an existing cluster with
``scheduler="tcp://host:8786"``. Each worker gets one run at a time, so a timing is never
shared with another run on the same worker; the worker count is recorded. Without Dask
(or with ``workers=0``) the runs are serial in this process, and the result says so.
"""

from __future__ import annotations

import csv
import importlib
import itertools
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PiezoError, SceneError
from ..scene.schema import (
    _parse_override_value,
    _read_toml,
    apply_overrides,
    load_scene_dict,
    resolve_scene_path,
)

SPECIAL_KEYS = ("backend", "model")


def _mesh_score(v: Any) -> float:
    return float(np.prod(v)) if isinstance(v, list) else float(v)


#: Accuracy knobs and how fine a value is (larger score = finer). ``backend`` does not
#: change the answer (every value ties; the first listed is the reference's).
KNOBS: dict[str, Callable[[Any], float]] = {
    "plate.mesh": _mesh_score,
    "plate.quadrature": float,
    "dynamic.dt": lambda v: -float(v),
    "dynamic.rho_inf": float,  # 1 = no numerical dissipation
    "static.tolerance": lambda v: -float(v),
    "static.steps": float,
    "backend": lambda v: 0.0,
    "model": lambda v: 1.0 if v == "plate" else 0.0,
}


def split_values(text: str) -> list[str]:
    """``"[2,2],[4,4]"`` -> ``["[2,2]", "[4,4]"]``: split on commas at bracket depth 0."""
    out, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(text[start:i].strip())
            start = i + 1
    out.append(text[start:].strip())
    if depth != 0 or quote or any(not v for v in out):
        raise SceneError("--vary", f"cannot split {text!r} into values",
                         "KEY=V1,V2,... e.g. plate.mesh=[2,2],[4,4] or dynamic.dt=2e-3,1e-3")
    return out


def parse_vary(items: Sequence[str]) -> dict[str, list[str]]:
    """``["plate.mesh=[2,2],[4,4]", "backend=c,python"]`` -> ``{key: [value texts]}``."""
    vary: dict[str, list[str]] = {}
    for item in items:
        if "=" not in item:
            raise SceneError("--vary", f"{item!r} has no '='", "KEY=V1,V2,...")
        key, values = item.split("=", 1)
        vary[key.strip()] = split_values(values)
    return vary


def pareto_front(times: Sequence[float], errors: Sequence[float], rtol: float = 1e-9) -> list[int]:
    """Indices of the points not dominated in (time, error), in order of time.

    A point is dominated when another is at least as fast and at least as accurate, and
    strictly better in one of the two; errors within ``rtol`` (round-off, e.g. C against
    Python kernels) count as equal. Points with a non-finite time or error are ignored.
    """
    pts = [(t, e, i) for i, (t, e) in enumerate(zip(times, errors, strict=True))
           if t is not None and e is not None and math.isfinite(t) and math.isfinite(e)]
    front = []
    for t, e, i in pts:
        dominated = any(t2 <= t and e2 <= e * (1 + rtol) and (t2 < t or e2 < e * (1 - rtol))
                        for t2, e2, _ in pts)
        if not dominated:
            front.append((t, e, i))
    return [i for _, _, i in sorted(front)]


# ------------------------------------------------------------------ one run (on a worker)
def run_point(data: dict, source: str, backend: str | None, repeats: int) -> dict[str, Any]:
    """Set up and solve one scene ``repeats`` times; the probes of the last run, all times."""
    from ..fem.assembly import Problem
    from ..solvers.genalpha import solve_dynamic
    from ..solvers.static import solve_static

    times: list[float] = []
    out: dict[str, Any] = {}
    try:
        for _ in range(max(1, repeats)):
            start = time.perf_counter()
            scene = load_scene_dict(data, source=source)
            problem = Problem(scene, backend)
            if scene.analysis == "static":
                res = solve_static(problem)
                probes: dict[str, Any] = problem.probe_values(res.steps[-1].x)
                out.update(t=None, steps=len(res.steps), newton_iterations=res.newton_iterations)
            elif scene.analysis == "harmonic":
                probes = _harmonic_point(problem, out)
            else:
                dyn = solve_dynamic(problem, progress=False)
                probes = {name: {q: [p[name][q] for p in dyn.probes] for q in qs}
                          for name, qs in (dyn.probes[0] if dyn.probes else {}).items()}
                out.update(t=list(dyn.t), steps=dyn.steps,
                           newton_iterations=dyn.newton_iterations)
                if problem.wiring is not None and dyn.x:  # the device's output
                    from ..io.run import _terminal_histories

                    hist = _terminal_histories(problem, dyn.t, dyn.x)
                    out["measured"] = {f"{name}.mean_power": hist[name]["mean_power"]
                                       for name in _powered(problem)}
            times.append(time.perf_counter() - start)
            out.update(probes=probes, unknowns=problem.n_unknowns, backend=problem.backend.name,
                       model="in-plane" if problem.plan.in_plane else "plate")
    except PiezoError as exc:
        out["failed"] = str(exc)
    out["times"] = times
    out["pid"] = os.getpid()  # which process ran it (one run per worker at a time)
    return out


def _powered(problem: Any) -> list[str]:
    """The terminals that can deliver power: driven by a source or connected to a branch
    (a grounded one is at 0 V, a floating one carries no current)."""
    wiring = problem.wiring
    touched = {k for br in wiring.branches for k in (br.a, br.b) if k is not None}
    return [c.name for k, c in enumerate(wiring.conductors) if k in touched or (
        c.circuit is not None and problem.scene.circuits[c.circuit].kind == "voltage")]


def _harmonic_point(problem: Any, out: dict[str, Any]) -> dict[str, Any]:
    """A frequency response: each probe quantity's largest amplitude over the frequencies
    (static-like, t None) and, per terminal with resistors, the largest power into them
    and the frequency where it is (``out["measured"]``)."""
    from ..solvers.harmonic import solve_harmonic

    res = solve_harmonic(problem)
    out.update(t=None, steps=len(res.frequencies), newton_iterations=0)
    measured: dict[str, float] = {}
    for name, power in res.power.items():
        k = int(np.argmax(power))
        measured[f"{name}.max_power"] = float(power[k])
        measured[f"{name}.f_max_power"] = float(res.frequencies[k])
    out["measured"] = measured
    out["curves"] = {name: {"f": [float(f) for f in res.frequencies],
                            "power": [float(v) for v in power]}
                     for name, power in res.power.items()}
    return {name: {q: float(np.max(np.abs(v))) for q, v in values.items()}
            for name, values in res.probes.items()}


# ------------------------------------------------------------------ executors
class _Serial:
    description = "serial in this process"
    workers = 1

    def map(self, tasks: list[tuple]) -> list[dict]:
        return [run_point(*task) for task in tasks]

    def close(self) -> None:
        pass


class _Dask:
    """One run per worker at a time: each task is pinned to a worker that is idle."""

    def __init__(self, scheduler: str | None, workers: int) -> None:
        import logging

        from dask.distributed import Client, LocalCluster

        self.cluster = None
        if scheduler:
            self.client = Client(scheduler)
            where = f"Dask cluster at {scheduler}"
        else:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            where = "Dask LocalCluster"
        self.addresses = sorted(self.client.scheduler_info()["workers"])
        self.workers = len(self.addresses)
        self.description = f"{where}, {self.workers} workers, one run per worker at a time"

    def map(self, tasks: list[tuple]) -> list[dict]:
        from dask.distributed import wait

        results: list[dict | None] = [None] * len(tasks)
        pending = list(enumerate(tasks))
        idle = list(self.addresses)
        running: dict[Any, tuple[int, str]] = {}
        while pending or running:
            while pending and idle:
                index, task = pending.pop(0)
                worker = idle.pop(0)
                fut = self.client.submit(run_point, *task, workers=[worker],
                                         allow_other_workers=False, pure=False)
                running[fut] = (index, worker)
            done, _ = wait(list(running), return_when="FIRST_COMPLETED")
            for fut in done:
                index, worker = running.pop(fut)
                results[index] = fut.result()
                idle.append(worker)
        return [r for r in results if r is not None]

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _executor(scheduler: str | None, workers: int):
    if workers == 0 and not scheduler:
        return _Serial()
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        ex = _Serial()
        ex.description = "serial in this process (dask is not installed: pip install " \
                         "'piezoancf[study]' to run on a Dask cluster)"
        return ex
    return _Dask(scheduler, workers)


# ------------------------------------------------------------------ the study
@dataclass
class StudyResult:
    scene: str
    keys: list[str]
    rows: list[dict[str, Any]]
    pareto: list[int]
    reference: str  # what the errors are measured against
    executor: str
    workers: int
    repeats: int
    quantities: list[str] = field(default_factory=list)  # "probe.q" in the headline error
    #: harmonic runs: run index -> terminal -> {"f": [...], "power": [...]}
    curves: dict[int, dict[str, dict[str, list[float]]]] = field(default_factory=dict)

    def write(self, out_dir: Path | str) -> list[Path]:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / "study.csv", out / "study.md", out / "study.png"]
        write_csv(self, paths[0])
        paths[1].write_text(markdown(self))
        plot(self, paths[2])
        if self.measured and len(self.keys) == 1:  # a device's output against its parameter
            paths.append(out / "power.png")
            sweep_plot(self, paths[-1])
        return paths

    def best_load(self) -> dict[str, list[tuple[float, str, float]]]:
        """Per terminal, for each frequency of the harmonic runs (a sweep over one key, all
        on the same frequencies): the value of the key with the largest power there and
        that power, (f, value, W)."""
        if len(self.keys) != 1 or not self.curves:
            return {}
        key = self.keys[0]
        out: dict[str, list[tuple[float, str, float]]] = {}
        runs = sorted(self.curves)
        for name in self.curves[runs[0]]:
            f = self.curves[runs[0]][name]["f"]
            if any(self.curves[i].get(name, {}).get("f") != f for i in runs):
                continue
            power = np.array([self.curves[i][name]["power"] for i in runs])
            best = np.argmax(power, axis=0)
            out[name] = [(fk, str(self.rows[runs[b]][key]), float(power[b, k]))
                         for k, (fk, b) in enumerate(zip(f, best, strict=True))]
        return out

    @property
    def measured(self) -> list[str]:
        """The device outputs the runs measured (terminal powers), in first-seen order."""
        names: list[str] = []
        for row in self.rows:
            names += [k for k in row if k.endswith("power") and k not in names]
        return names


def _load_data(scene: str | Path) -> tuple[dict, str]:
    path = resolve_scene_path(scene)
    return _read_toml(path), str(path)


def _point_data(base: dict, source: str, point: Mapping[str, str]) -> dict:
    """The scene dict of one grid point (validated here, so bad keys fail before any run)."""
    from ..physics.effects import ORDER, plan_effects

    overrides = [f"{k}={v}" for k, v in point.items() if k not in SPECIAL_KEYS]
    data = apply_overrides(base, overrides)
    scene = load_scene_dict(data, source=source)
    model = point.get("model")
    if model is not None:
        plan = plan_effects(scene)
        if model == "plate":
            data["effects"] = [e for e in ORDER if e in plan.effects or e == "bending"]
        elif model == "in-plane":
            if not plan.in_plane:
                raise SceneError("model", "this scene cannot use the in-plane model: "
                                 + plan.reasons["bending"], "model=plate")
        else:
            raise SceneError("model", f"unknown model {model!r}", "in-plane, plate")
        load_scene_dict(data, source=source)
    backend = point.get("backend")
    if backend is not None and backend not in ("c", "python"):
        raise SceneError("backend", f"unknown backend {backend!r}", "c, python")
    return data


def _finest(keys: list[str], vary: Mapping[str, list[str]]) -> dict[str, str]:
    """Every accuracy knob at its finest value (first listed among ties)."""
    best = {}
    for key in keys:
        if key in KNOBS:
            score = KNOBS[key]
            values = vary[key]
            best[key] = max(values, key=lambda v: score(_parse_override_value(v)))
    return best


def _describe(point: Mapping[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items()) or "the scene as given"


def _errors(run: dict, ref_probes: dict, ref_t: list[float] | None) -> dict[str, tuple]:
    """Per "probe.q": (abs error, relative error). Dynamic: max over the run's output times,
    the reference interpolated onto them; relative to the reference's largest |value|."""
    out = {}
    for probe, values in run["probes"].items():
        for q, v in values.items():
            if probe not in ref_probes or q not in ref_probes[probe]:
                continue
            r = ref_probes[probe][q]
            if run["t"] is None:
                err, scale = abs(float(v) - float(r)), abs(float(r))
            else:
                t, rt = np.asarray(run["t"]), np.asarray(ref_t if ref_t is not None else run["t"])
                rv = np.asarray(r, dtype=float)
                keep = t <= rt[-1] + 1e-12
                err = float(np.max(np.abs(np.asarray(v)[keep] - np.interp(t[keep], rt, rv))))
                scale = float(np.max(np.abs(rv)))
            out[f"{probe}.{q}"] = (err, err / scale if scale > 0 else math.inf if err else 0.0)
    return out


def _check_study_arguments(scene: Any, repeats: Any, workers: Any,
                           quantities: Sequence[str] | None) -> None:
    """Reject arguments the study cannot use, before any run starts."""
    for name, value, lo in (("--repeats", repeats, 1), ("--workers", workers, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
            raise SceneError(name, f"{value!r} is not an integer >= {lo}",
                             f"an integer >= {lo}" + (" (0: serial, no Dask)" if lo == 0 else ""))
    known = [f"{p.name}.{q}" for p in scene.probes for q in p.quantities]
    for q in quantities or ():
        if q not in known:
            raise SceneError("--error-of", f"{q!r} is not a probe quantity of scene "
                             f"{scene.name!r}", ", ".join(known) or "(the scene has no probes)")


def run_study(scene: str | Path, vary: Mapping[str, Sequence[Any]],
              reference: None | str | Sequence[str] | Callable = None, repeats: int = 3,
              scheduler: str | None = None, workers: int = 2, out_dir: Path | str | None = None,
              overrides: Sequence[str] = (), backend: str | None = None,
              quantities: Sequence[str] | None = None) -> StudyResult:
    """Run ``scene`` over the grid ``vary`` (key -> values; TOML texts or Python values).

    ``reference``: None (the finest run of the grid), ``KEY=V`` overrides of an explicit
    reference run (applied on top of the finest grid point), or a closed form: a callable
    ``f(scene) -> {probe: {q: value}}`` (static) or ``f(scene, t) -> {probe: {q: array}}``
    (dynamic), or its ``"module:function"`` name. ``quantities`` ("A.ux", ...) restricts
    the headline error (the largest relative error) to those; every one is in the CSV.
    ``overrides``/``backend`` apply to every run. ``workers=0``: serial, no Dask.
    """
    base, source = _load_data(scene)
    if overrides:
        base = apply_overrides(base, list(overrides))
    base_scene = load_scene_dict(base, source=source)
    scene_name = base_scene.name
    _check_study_arguments(base_scene, repeats, workers, quantities)
    grid = {k: [v if isinstance(v, str) else _toml(v) for v in values]
            for k, values in vary.items()}
    if not grid or any(not v for v in grid.values()):
        raise SceneError("--vary", "nothing to vary", "at least one KEY=V1,V2,...")
    keys = list(grid)
    points = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grid.values())]
    params = [k for k in keys if k not in KNOBS]
    finest = _finest(keys, grid)

    def task(point: Mapping[str, str]) -> tuple:
        return (_point_data(base, source, point), source, point.get("backend", backend), repeats)

    tasks = [task(p) for p in points]
    closed: Callable | None = None
    ref_points: list[dict[str, str]] = []
    if isinstance(reference, str) and "=" not in reference:
        module, _, name = reference.partition(":")
        closed = getattr(importlib.import_module(module), name)
        ref_text = f"closed form {reference}"
    elif callable(reference):
        closed = reference
        ref_text = f"closed form {getattr(reference, '__name__', 'callable')}"
    elif reference:
        items = [reference] if isinstance(reference, str) else list(reference)
        extra = dict(item.split("=", 1) for item in items)
        groups = sorted({tuple(p[k] for k in params) for p in points})
        for g in groups:
            ref_points.append({**dict(zip(params, g, strict=True)), **finest, **extra})
        ref_text = f"a reference run ({_describe({**finest, **extra})})"
    else:
        if not finest:
            ref_text = "none (no accuracy knob varied: a parameter sweep)"
        else:
            ref_text = f"the finest run of the grid ({_describe(finest)})"
    ref_tasks = [task(p) for p in ref_points]

    executor = _executor(scheduler, workers)
    try:
        results = executor.map(tasks + ref_tasks)
    finally:
        executor.close()
    runs, ref_runs = results[: len(tasks)], results[len(tasks):]

    def reference_for(point: Mapping[str, str], data: dict) -> tuple[dict, Any] | None:
        if closed is not None:
            sc = load_scene_dict(data, source=source)
            if sc.analysis == "static":
                return closed(sc), None
            t = np.arange(0.0, sc.dynamic.t_end + 0.5 * sc.dynamic.dt, sc.dynamic.dt)
            return closed(sc, t), list(t)
        group = tuple(point[k] for k in params)
        if ref_points:
            run = ref_runs[[tuple(p[k] for k in params) for p in ref_points].index(group)]
        elif finest:
            target = {**dict(zip(params, group, strict=True)), **finest}
            run = runs[points.index({k: target[k] for k in keys})]
        else:
            return None
        return (run["probes"], run["t"]) if "failed" not in run else None

    rows = []
    curves: dict[int, dict[str, dict[str, list[float]]]] = {}
    wanted = list(quantities) if quantities else None
    for i, (point, run, tk) in enumerate(zip(points, runs, tasks, strict=True)):
        row: dict[str, Any] = {"run": i, **point, "workers": executor.workers}
        times = run["times"]
        row["status"] = run.get("failed", "ok")
        ok = "failed" not in run
        row["wall_time_s"] = min(times) if ok and times else math.nan
        row["times_s"] = ";".join(f"{t:.6g}" for t in times)
        row["newton_iterations"] = run.get("newton_iterations")
        row["steps"] = run.get("steps")
        row["unknowns"] = run.get("unknowns")
        row["model_used"] = run.get("model")
        row["backend_used"] = run.get("backend")
        row["pid"] = run.get("pid")
        row["reference"] = (not closed and not ref_points and bool(finest) and
                            all(point[k] == finest[k] for k in finest))
        ref = reference_for(point, tk[0]) if ok else None
        errs = _errors(run, *ref) if ref is not None else {}
        for name, values in (run.get("probes") or {}).items():
            for q, v in values.items():
                row[f"{name}.{q}"] = v if run["t"] is None else v[-1]
        row.update(run.get("measured", {}))
        if "curves" in run:
            curves[i] = run["curves"]
        for name, (_, rel) in errs.items():
            row[f"err {name}"] = rel
        chosen = [rel for name, (_, rel) in errs.items() if wanted is None or name in wanted]
        row["error"] = max(chosen) if chosen and not row["reference"] else None
        rows.append(row)

    pareto: list[int] = []
    for g in sorted({tuple(r[k] for k in params) for r in rows}):
        members = [j for j, r in enumerate(rows) if tuple(r[k] for k in params) == g]
        t = [rows[j]["wall_time_s"] if not rows[j]["reference"] else math.nan for j in members]
        e = [rows[j]["error"] if rows[j]["error"] else math.nan for j in members]
        pareto += [members[j] for j in pareto_front(t, e)]
    for j, r in enumerate(rows):
        r["pareto"] = j in pareto
    result = StudyResult(scene_name, keys, rows, sorted(pareto, key=lambda j: rows[j]["wall_time_s"]),
                         ref_text, executor.description, executor.workers, repeats,
                         list(quantities or []), curves)
    if out_dir is not None:
        result.write(out_dir)
    return result


def _toml(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value
    return repr(value)


# ------------------------------------------------------------------ output
def write_csv(result: StudyResult, path: Path) -> None:
    columns: list[str] = []
    for row in result.rows:
        columns += [k for k in row if k not in columns]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns)
        writer.writeheader()
        for row in result.rows:
            writer.writerow({k: ("" if v is None else v) for k, v in row.items()})


def _fmt_time(t: float) -> str:
    if not math.isfinite(t):
        return "failed"
    return f"{t * 1e3:.1f} ms" if t < 1 else f"{t:.2f} s"


def markdown(result: StudyResult) -> str:
    head = [f"Study of `{result.scene}`: {len(result.rows)} runs, wall time = best of "
            f"{result.repeats} (scene set-up + solve), {result.executor}.",
            f"Error: largest relative probe error "
            f"({', '.join(result.quantities) if result.quantities else 'every probe quantity'}) "
            f"against {result.reference}. ★ = Pareto front (not dominated in time and error).",
            ""]
    measured = result.measured
    cols = [*result.keys, *measured, "unknowns", "Newton its", "wall time", "error", "Pareto"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in result.rows:
        err = "reference" if r["reference"] else (f"{r['error']:.2e}" if r["error"] is not None
                                                  else "-")
        cells = [str(r[k]) for k in result.keys] + [
            f"{r[k]:.4g}" if isinstance(r.get(k), float) else "-" for k in measured] + [
            str(r["unknowns"]), str(r["newton_iterations"]), _fmt_time(r["wall_time_s"]), err,
            "★" if r["pareto"] else ""]
        lines.append("| " + " | ".join(cells) + " |")
    for name, best in result.best_load().items():
        every = max(1, len(best) // 12)  # at most about a dozen rows
        lines += ["", f"Best {result.keys[0]} per frequency at terminal {name}:", "",
                  f"| f (Hz) | {result.keys[0]} | power (W) |", "|---|---|---|"]
        lines += [f"| {f:.5g} | {v} | {p:.4g} |" for f, v, p in best[::every]]
    return "\n".join(head + lines) + "\n"


def sweep_plot(result: StudyResult, path: Path) -> None:
    """Each terminal power the runs measured against the one varied key (log axes where
    the values span more than a decade)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = result.keys[0]
    rows = [r for r in result.rows if r["status"] == "ok"]
    x = [float(r[key]) for r in rows]
    best = result.best_load()
    fig, axes = plt.subplots(1, 2 if best else 1, figsize=(11 if best else 6.5, 4.2),
                             squeeze=False)
    ax = axes[0, 0]
    if best:
        right = axes[0, 1]
        for name, rows_best in best.items():
            right.plot([f for f, _, _ in rows_best], [float(v) for _, v, _ in rows_best],
                       ".-", label=name)
        right.set_yscale("log")
        right.set_xlabel("f (Hz)")
        right.set_ylabel(f"best {key}")
        right.grid(True, which="both", alpha=0.3)
        right.legend(fontsize=8)
        right.set_title("the load with the largest power at each frequency", fontsize=9)
    for name in result.measured:
        if name.endswith("f_max_power"):
            continue
        y = [r.get(name) for r in rows]
        if any(v is not None and v > 0 for v in y):
            ax.plot(x, [v if v is not None else math.nan for v in y], "o-", label=name)
    if x and min(x) > 0 and max(x) > 10 * min(x):
        ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(key)
    ax.set_ylabel("power (W)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{result.scene}: power against {key}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot(result: StudyResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    rows = [r for r in result.rows if r["error"] and math.isfinite(r["wall_time_s"])
            and math.isfinite(r["error"]) and not r["reference"]]
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    keys = result.keys
    vals = {k: list(dict.fromkeys(r[k] for r in result.rows)) for k in keys}
    cmap = plt.get_cmap("viridis")
    markers = "osD^vP*X<>"

    def color(r):
        v = vals[keys[0]]
        return cmap(v.index(r[keys[0]]) / max(1, len(v) - 1))

    def marker(r):
        return markers[vals[keys[1]].index(r[keys[1]]) % len(markers)] if len(keys) > 1 else "o"

    def filled(r):
        return len(keys) < 3 or vals[keys[2]].index(r[keys[2]]) == 0

    for r in rows:
        c = color(r)
        ax.scatter(r["wall_time_s"], r["error"], marker=marker(r), s=42, edgecolors=[c],
                   facecolors=[c] if filled(r) else "none", linewidths=1.4, zorder=3)
    front = [result.rows[j] for j in result.pareto if result.rows[j] in rows]
    if front:
        ax.plot([r["wall_time_s"] for r in front], [r["error"] for r in front], "-", color="0.2",
                lw=1.0, zorder=2, label="Pareto front")
        ax.scatter([r["wall_time_s"] for r in front], [r["error"] for r in front], s=150,
                   facecolors="none", edgecolors="red", linewidths=1.2, zorder=4)
    handles = [Line2D([], [], color="0.2", marker="o", mfc="none", mec="red", ms=11,
                      label="Pareto front")] if front else []
    for v in vals[keys[0]]:
        handles.append(Line2D([], [], ls="", marker="o",
                              color=cmap(vals[keys[0]].index(v) / max(1, len(vals[keys[0]]) - 1)),
                              label=f"{keys[0]}={v}"))
    if len(keys) > 1:
        for v in vals[keys[1]]:
            handles.append(Line2D([], [], ls="", color="0.4", label=f"{keys[1]}={v}",
                                  marker=markers[vals[keys[1]].index(v) % len(markers)]))
    if len(keys) > 2:
        for v in vals[keys[2]]:
            handles.append(Line2D([], [], ls="", color="0.4", marker="o", label=f"{keys[2]}={v}",
                                  mfc="0.4" if vals[keys[2]].index(v) == 0 else "none"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"wall time per run [s] (best of {result.repeats}; {result.workers} worker(s), "
                  "one run each)")
    ax.set_ylabel("largest relative probe error")
    ax.set_title(f"{result.scene}: error against time\nreference: {result.reference}",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(handles=handles, fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
