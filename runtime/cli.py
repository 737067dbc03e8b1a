"""The ``piezoancf`` command line: run, list, explain, study, bench, paper (docs/scenes.md).

Conventions: a command's result goes to stdout (prose, or JSON with ``--json`` where a
command has it); diagnostics go to stderr through ``logging`` (loggers under
``piezoancf``): warnings and the one-line error by default, progress with ``-v``, the
solvers' traces with ``-vv``, errors only with ``-q``.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import OutputError, PiezoError, SceneError, SolveError

log = logging.getLogger("piezoancf.cli")

EXIT_BAD_INPUT = 2
EXIT_SOLVE_FAILED = 3  # a solve failed, or a check of a dynamic step (docs/scenes.md)
EXIT_OUTPUT = 4  # the output folder or a file in it cannot be used (locked, full, read-only)
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # stdout closed early (128 + SIGPIPE, as for other Unix tools)


def _scene(args: argparse.Namespace):
    from .scene.schema import load_scene_file

    return load_scene_file(args.scene, args.set or ())


def cmd_run(args: argparse.Namespace) -> int:
    import os

    from .io.run import run_scene

    scene = _scene(args)
    if args.resume and args.out and os.path.abspath(args.out) != os.path.abspath(args.resume):
        raise PiezoError("--resume DIR continues in DIR; drop --out or give the same folder")
    if args.resume and args.overwrite:
        raise PiezoError("--resume continues the run in DIR, --overwrite replaces it: not both")
    out = Path(args.resume or args.out or Path("results") / scene.name)
    summary = run_scene(scene, out, args.backend, resume=bool(args.resume),
                        overwrite=args.overwrite)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(run_report(summary, out))
    return 0


def run_report(summary: dict[str, Any], out: Path) -> str:
    """A finished run in a few lines of prose: what ran, what it cost, the probe values
    (the last output step's for a dynamic run), where the files are."""
    solver = summary.get("solver", {})
    linearised = summary["analysis"] in ("modal", "harmonic")
    if summary["analysis"] == "static":
        steps = f"{solver.get('load_steps', 0)} load step(s)"
    elif linearised:
        steps = f"about the {solver.get('about', 'reference')} state"
    else:
        steps = f"{solver.get('steps', 0)} time step(s) of {solver.get('dt', 0):g} s"
    iterations = solver.get("static_newton_iterations" if linearised else "newton_iterations", 0)
    lines = [f"{summary['scene']}: {summary.get('status', 'finished')} ({summary['analysis']}, "
             f"{steps}, {iterations} Newton iterations, "
             f"{summary.get('wall_time_s', 0.0):.2f} s, {summary['backend']} kernels)",
             f"effects: {', '.join(summary['effects'])} ({summary.get('model', 'plate')} model)",
             "unknowns: " + ", ".join(f"{k} {v}" for k, v in summary["unknowns"].items())]
    for circuit, values in summary.get("modes", {}).items():
        unit = "" if circuit == "k_eff" else " Hz"
        lines.append(f"{circuit}: " + ", ".join(f"{v:.6g}" for v in values) + unit)
    response = summary.get("frequency_response")
    if response:
        f = response["f"]
        lines.append(f"frequency response at {len(f)} frequencies, {f[0]:.6g} to {f[-1]:.6g} "
                     "Hz (summary.json frequency_response, bode.png)")
        for name, values in response["probes"].items():
            for q, v in values.items():
                k = max(range(len(f)), key=v["abs"].__getitem__)
                lines.append(f"  {name}.{q}: largest |{q}| = {v['abs'][k]:.6g} at "
                             f"{f[k]:.6g} Hz")
        for name, values in response.get("terminals", {}).items():
            v = values["V"]
            k = max(range(len(f)), key=v["abs"].__getitem__)
            lines.append(f"  terminal {name}: largest |V| = {v['abs'][k]:.6g} V at "
                         f"{f[k]:.6g} Hz")
            if "power" in values:
                k = max(range(len(f)), key=values["power"].__getitem__)
                lines.append(f"  terminal {name}: largest power into its resistors "
                             f"{values['power'][k]:.6g} W at {f[k]:.6g} Hz")
    probes = dict(summary.get("probes", {}))
    times = probes.pop("t", None)
    if probes:
        lines.append("probes" + (f" at t = {times[-1]:.6g} s:" if times else ":"))
        for name, values in probes.items():
            shown = {q: (v[-1] if isinstance(v, list) else v) for q, v in values.items()}
            lines.append(f"  {name}: " + ", ".join(f"{q} = {v:.6g}" for q, v in shown.items()))
    terminals = dict(summary.get("terminals", {}))
    t_terminals = terminals.pop("t", None)
    if terminals:
        lines.append("terminals" + (f" at t = {t_terminals[-1]:.6g} s:" if t_terminals else ":"))
        for name, values in terminals.items():
            shown = {q: (v[-1] if isinstance(v, list) else v) for q, v in values.items()}
            mean = f", mean power {values['mean_power']:.6g} W" if "mean_power" in values else ""
            lines.append(f"  {name}: V = {shown['V']:.6g} V, Q = {shown['Q']:.6g} C{mean}")
    if summary.get("warnings"):  # each one is on stderr already
        lines.append(f"{len(summary['warnings'])} physical-validity warning(s) (stderr, "
                     "summary.json warnings)")
    files = "summary.json, results.xdmf for ParaView" if (Path(out) / "results.xdmf").exists() \
        else "summary.json"
    lines.append(f"results: {out}/ ({files}; piezoancf run --json prints the summary)")
    return "\n".join(lines)


def cmd_list(args: argparse.Namespace) -> int:
    from .scene.schema import load_scene_file, packaged_scenes

    rows = []
    for name, path in packaged_scenes().items():
        scene = load_scene_file(path)
        rows.append({"name": name, "analysis": scene.analysis,
                     "description": scene.description})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for row in rows:
        print(f"{row['name']:<20} {row['analysis']:<8} {row['description']}")
    return 0


STABILITY_NOTE = (
    "dropping bending is exact only while the planar state is stable, so the in-plane model "
    "is checked for out-of-plane stability after every solve (each static load step, each "
    "dynamic output step): the out-of-plane block of the full energy's Hessian (geometric "
    "stiffness of the in-plane stress + bending, supports applied) must be positive "
    "definite, else the run stops: the plate buckles out of its plane")


def explain_data(problem) -> dict:
    """What ``explain`` reports, as JSON types (``explain --json`` prints it; the prose is
    written from it)."""
    from .fem.assembly import KERNEL_INFO as EFFECT_INFO
    from .physics.effects import ORDER
    from .physics.validity import input_warnings

    scene, plan = problem.scene, problem.plan
    nq = scene.plate.quadrature
    warnings = []
    if "bending" in plan.effects and min(scene.plate.mesh) == 1:
        across = "the width (y)" if scene.plate.mesh[1] == 1 else "the length (x)"
        warnings.append(f"one element across {across} with bending on: the element is "
                        "non-conforming (its slope r_x may jump across element edges x = "
                        "const, r_y across y = const), and with one element across a plate "
                        "that curls finds kinks at no bending cost (a strip rolled twice "
                        "around: 1.23 % tip error on 16×1, 0.23 % on 16×2); use at least two "
                        "elements across any direction that carries large bending")
    warnings += input_warnings(scene)
    calls = [(c.kernel, c.layer) for c in problem.assembly_calls] + \
        ([("edge_moment", "")] if problem.edge_moments else [])
    kernels = tuple(name for name, _ in calls)
    ops_total = 0
    kernel_rows = []
    for name, layer in calls:
        info = EFFECT_INFO[name]
        ops_total += info.ops["wgh"] * nq * nq * (problem.mesh.n_elements
                                                  if name != "edge_moment" else 1)
        kernel_rows.append({"kernel": f"pz_{name}_element", "layer": layer or None,
                            "element_unknowns": info.ndof, "point_ops": info.ops["wgh"],
                            "points": nq * nq})
    counts = problem.unknown_counts()
    data = {
        "scene": scene.name, "analysis": scene.analysis, "mesh": list(scene.plate.mesh),
        "quadrature": nq, "model": "in-plane" if plan.in_plane else "plate",
        "stability_check": STABILITY_NOTE if plan.in_plane else None,
        "warnings": warnings,
        "section": problem.section.describe(),
        "effects": [{"effect": e, "on": e in plan.effects, "reason": plan.reasons[e]}
                    for e in ORDER],
        "supports": _explain_supports(problem),
        **_explain_wiring(problem),
        "linearised": _explain_linearised(problem)
        if scene.analysis in ("modal", "harmonic") else [],
        "unknowns": {**counts, "total": problem.n_unknowns},
        "fused_kernels": {name: list(EFFECT_INFO[name].components)
                          for name in dict.fromkeys(kernels) if EFFECT_INFO[name].fused},
        "backend": problem.backend.name, "backend_reason": problem.backend.reason,
        "kernels": kernel_rows,
        "predicted_kernel_seconds_per_iteration": _predicted_cost(problem, kernels),
        "kernel_mop_per_iteration": ops_total / 1e6,
    }
    return data


def cmd_explain(args: argparse.Namespace) -> int:
    from .fem.assembly import Problem

    problem = Problem(_scene(args), args.backend)
    data = explain_data(problem)
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    print(f"scene {data['scene']}: {data['analysis']}, {data['mesh'][0]}×{data['mesh'][1]} "
          f"elements, {data['quadrature']}×{data['quadrature']} Gauss points, model: "
          f"{'in-plane (out-of-plane unknowns dropped)' if data['model'] == 'in-plane' else 'plate'}")
    if data["stability_check"]:
        print(f"stability: {data['stability_check']}")
    for warning in data["warnings"]:
        print(f"warning: {warning}")
    print("section:")
    for line in data["section"]:
        print(f"  {line}")
    print("effects:")
    for row in data["effects"]:
        print(f"  {'+' if row['on'] else '-'} {row['effect']:<16} {row['reason']}")
    for bc in data["supports"]:
        print(f"support bc.{bc['bc']} ({bc['fix']} at {bc['at']}, {bc['nodes']} node(s)): holds "
              + "; ".join(f"{names} on {count} node(s)" for names, count in bc["holds"].items())
              + (f"; and {', '.join(bc['layers'])} (with its derivative along a held line)"
                 if bc["layers"] else ""))
    for c in data["conductors"]:
        print(f"conductor {c['name']} (electrodes {', '.join(c['electrodes'])}): {c['held']}, "
              f"{c['unknown']}")
    for tie in data["ties"]:
        print(f"  tied: {tie['coordinates']} potential-difference coordinates = "
              f"{tie['between']}, their slopes held at 0")
    for line in data["linearised"]:
        print(line)
    counts = data["unknowns"]
    print("unknowns: " + ", ".join(f"{k} {v}" for k, v in counts.items() if k != "total") +
          f" (total {counts['total']})")
    for name, parts in data["fused_kernels"].items():
        print(f"fused kernel {name} = {' + '.join(parts)} "
              "(one contraction; energies per effect from the single kernels)")
    print(f"kernels ({data['backend']}: {data['backend_reason']}):")
    for k in data["kernels"]:
        layer = f" (layer {k['layer']})" if k["layer"] else ""
        print(f"  {k['kernel']}{layer}: "
              f"{k['element_unknowns']} element unknowns, {k['point_ops']} point ops "
              f"(energy+force+Jacobian) × {k['points']} points")
    cost = data["predicted_kernel_seconds_per_iteration"]
    if cost:
        print(f"predicted kernel time per Newton iteration: {cost * 1e3:.2f} ms "
              f"(from results/bench/kernels.json)")
    else:
        print(f"predicted kernel work per Newton iteration: {data['kernel_mop_per_iteration']:.1f}"
              " Mop (run make bench for a time estimate)")
    return 0


def _explain_linearised(problem) -> list[str]:
    """What a modal or harmonic analysis will solve, in a few lines."""
    scene = problem.scene
    counts = problem.unknown_counts()
    settings = scene.modal if scene.analysis == "modal" else scene.harmonic
    about = settings.about
    loads = range(len(scene.loads))
    excite = (*loads, *scene.voltage_sources) if scene.harmonic is None or scene.harmonic.excite is None \
        else scene.harmonic.excite
    static = [i for i in loads if scene.analysis == "modal" or i not in excite]
    if about == "static":
        state = ("the static solution under " + (", ".join(f"load.{i}" for i in static)
                 if static else "no load (the reference)") +
                 " (load-stepped Newton first), tangent there: prestress and large "
                 "deformation included")
    else:
        state = "the reference (unloaded) state"
    lines = [f"linearised about {state}; stiffness: the generated exact Jacobian there; "
             "mass: the constant mass matrix"]
    if scene.analysis == "modal":
        m = scene.modal
        where = f"nearest {m.shift:g} Hz" if m.shift is not None else "the lowest"
        lines.append(f"modal: {m.modes} modes, {where}, by shift-invert Lanczos (ARPACK) on "
                     "one sparse factorization per electric condition")
        if m.circuit in ("short", "both"):
            lines.append(f"  short circuit: every potential held at 0; K_uu v = ω² M v over "
                         f"{counts['mechanical']} mechanical unknowns"
                         + (f" and {counts['multipliers']} multipliers"
                            if counts["multipliers"] else ""))
        if m.circuit in ("open", "both"):
            lines.append("  open circuit: the potentials free as the scene has them "
                         f"({counts['electrical']} electric unknowns), condensed: K_oc = K_uu − "
                         "K_uφ K_φφ⁻¹ K_φu, applied through the factorization of the whole "
                         "coupled K − σM (never formed)")
        if m.circuit == "both":
            lines.append("  coupling k_eff² = (f_oc² − f_sc²)/f_oc² per mode, modes paired "
                         "by order")
    else:
        from .solvers.harmonic import PROJECTED_TOL

        h = scene.harmonic
        d = scene.damping
        f = h.frequencies
        lines.append(f"harmonic: (−ω²M + iωC + K) X = F at {len(f)} frequencies "
                     f"({f[0]:g} to {f[-1]:g} Hz), " + (
                         "one complex sparse factorization each" if h.method == "direct" else
                         "each projected onto the solutions found so far and kept when its "
                         f"backward error is ≤ {PROJECTED_TOL:g}, else factorized (method = "
                         "\"reduced\")"))
        lines.append("  excitation: " + ", ".join(
            f"load.{i} ({scene.loads[i].kind})" if isinstance(i, int) else
            f"{i} (voltage source)" for i in excite) +
                     ", each value an amplitude (phase 0); the response is linear in them")
        lines.append("  damping: " + (f"Rayleigh C = {d.alpha:g} M + {d.beta:g} K0 (K0: the "
                                      "mechanical stiffness at the reference, potentials "
                                      "grounded)" if d is not None and (d.alpha or d.beta)
                                      else "none (C = 0): the response is unbounded at a "
                                      "resonance"))
    return lines


def _explain_supports(problem) -> list[dict]:
    """What each [[bc]] holds, node by node (see piezoancf.fem.supports)."""
    from .fem.mesh import describe
    from .fem.supports import COORDINATES, held_coordinates

    out = []
    for i, bc in enumerate(problem.scene.bcs):
        nodes = problem.mesh.select_nodes(bc.at, f"bc.{i}.at")
        held = held_coordinates(problem.mesh, nodes, bc.mechanical_fix)
        patterns: dict[str, int] = {}
        for row in held:
            names = ", ".join(name for name, on in zip(COORDINATES, row, strict=True) if on)
            patterns[names] = patterns.get(names, 0) + 1
        fix = bc.fix if isinstance(bc.fix, str) else "[" + ", ".join(bc.fix) + "]"
        out.append({"bc": i, "fix": fix, "at": describe(bc.at), "nodes": int(nodes.size),
                    "holds": patterns,
                    "layers": [c for c in bc.components if c.startswith("phi:")]})
    return out


def _explain_wiring(problem) -> dict[str, list[dict]]:
    """Each conductor: its electrodes, what holds it, and the layers it ties."""
    wiring = problem.wiring
    if wiring is None:
        return {"conductors": [], "ties": []}
    units = {"resistor": "Ω", "capacitor": "F"}

    def volts(element) -> str:
        return (f"{element.value:g} V" if element.amplitude is None else
                f"{element.amplitude:g} V sin(2π {element.frequency:g} Hz t)")

    conductors = []
    for k, c in enumerate(wiring.conductors):
        element = problem.scene.circuits[c.circuit] if c.circuit is not None else None
        branches = [br for br in wiring.branches if k in (br.a, br.b)]
        passive = "; ".join(
            f"a {br.kind} of {br.value:g} "
            f"{units[br.kind]} (circuit.{br.index}) to "
            + ("ground" if br.b is None else
               wiring.conductors[br.b if br.a == k else br.a].name) for br in branches)
        sources = [f"held at {volts(problem.scene.circuits[s.index])} against "
                   f"{wiring.conductors[s.b].name} by circuit.{s.index}"
                   for s in wiring.between if s.a == k]
        sources += [f"{wiring.conductors[s.a].name} held against it by circuit.{s.index}"
                    for s in wiring.between if s.b == k]
        own = [] if element is None else [
            "grounded (0 V)" if element.kind == "ground" else
            f"a voltage source, {volts(element)} against ground"]
        extra = [passive] if passive and element is None else []
        held = "; ".join(own + sources + extra) or "floating (zero net charge)"
        following = wiring.against.get(c.unknown)
        unknown = (f"its potential follows {following[0].partition(':')[2]}'s (tied)"
                   if following is not None else
                   "held at 0 V (a resistor carries no current in statics)"
                   if element is None and c.unknown in wiring.prescribed else
                   "its potential an unknown" if element is None
                   else "its potential prescribed")
        conductors.append({"name": c.name, "electrodes": list(c.electrodes), "held": held,
                           "unknown": unknown})
    ties = [{"coordinates": int(tie.coordinates.size),
             "between": " − ".join(n.partition(":")[2] for n, _ in tie.terms)
             or "0 (one conductor)"} for tie in wiring.ties]
    return {"conductors": conductors, "ties": ties}


def _predicted_cost(problem, kernels) -> float | None:
    path = Path("results/bench/kernels.json")
    if not path.exists():
        return None
    records = json.loads(path.read_text()).get("kernels", [])
    nq = problem.scene.plate.quadrature
    total = 0.0
    for name in kernels:
        match = [r for r in records if r["effects"] == name and r["backend"] == problem.backend.name
                 and r["jacobian"]]
        if not match:
            return None
        # the benchmarked rule nearest to this scene's, scaled by the number of points
        best = min(match, key=lambda r: abs(r["quadrature"] - nq))
        total += (best["us_per_element"] * (nq / best["quadrature"]) ** 2 * 1e-6 *
                  problem.mesh.n_elements)
    return total


def cmd_study(args: argparse.Namespace) -> int:
    from .tools.study import parse_vary, run_study

    reference = args.reference or None
    if reference and len(reference) == 1 and "=" not in reference[0]:
        reference = reference[0]  # a closed form, "module:function"
    result = run_study(args.scene, parse_vary(args.vary), reference=reference,
                       repeats=args.repeats, scheduler=args.scheduler, workers=args.workers,
                       overrides=args.set or (), backend=args.backend,
                       quantities=args.error_of)
    out = Path(args.out) if args.out else Path("results") / f"study-{result.scene}"
    paths = result.write(out)
    from .tools.study import markdown

    print(markdown(result))
    print("written: " + ", ".join(str(p) for p in paths))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from .tools.bench import run_bench

    run_bench(args.what, Path(args.json) if args.json else None, with_codegen=args.codegen,
              plot=Path(args.plot) if args.plot else None)
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    from .tools.paper import run_paper

    run_paper(Path(args.out), quick=args.quick)
    return 0


def _verbosity(parser: argparse.ArgumentParser, top: bool) -> None:
    """-v/-q on the main parser and on every command (``piezoancf run X -v`` works too);
    a command's own leaves the main parser's count alone when it is not given."""
    default = 0 if top else argparse.SUPPRESS
    parser.add_argument("-v", "--verbose", action="count", default=default,
                        help="more on stderr: -v progress, -vv the solvers' traces")
    parser.add_argument("-q", "--quiet", action="count", default=default,
                        help="less on stderr: errors only")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(prog="piezoancf", description=(
        "Large-deformation piezoelectric ANCF thin plates from generated kernels."))
    parser.add_argument("--version", action="version", version=f"piezoancf {__version__}")
    _verbosity(parser, top=True)
    common = argparse.ArgumentParser(add_help=False)
    _verbosity(common, top=False)
    sub = parser.add_subparsers(dest="command", required=True)
    add = functools.partial(sub.add_parser, parents=[common])

    def scene_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("scene", help="a .toml file or a packaged scene name (piezoancf list)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override one key with a TOML value, e.g. plate.mesh=[8,8]")
        p.add_argument("--backend", choices=("c", "python"), default=None,
                       help="kernel backend (default: C when built, else Python)")

    run = add("run", help="run a scene and write its results")
    scene_args(run)
    run.add_argument("--out", help="output folder (default results/<scene-name>/)")
    run.add_argument("--resume", metavar="DIR", help="continue the interrupted dynamic run "
                     "in DIR from its checkpoint (same scene, --set options and backend)")
    run.add_argument("--overwrite", action="store_true", help="replace a run in the output "
                     "folder that did not finish (without it such a folder is refused)")
    run.add_argument("--json", action="store_true",
                     help="print the summary (as summary.json) instead of prose")
    run.set_defaults(func=cmd_run)
    listing = add("list", help="the scenes that ship with the package")
    listing.add_argument("--json", action="store_true", help="print a JSON list instead")
    listing.set_defaults(func=cmd_list)
    explain = add("explain", help="effects, unknowns, kernels, cost; runs nothing")
    scene_args(explain)
    explain.add_argument("--json", action="store_true",
                         help="print the explanation as JSON instead of prose")
    explain.set_defaults(func=cmd_explain)
    study = add("study", help="accuracy against time over a grid of knobs (or a "
                           "parameter sweep), on Dask")
    scene_args(study)
    study.add_argument("--vary", action="append", required=True, metavar="KEY=V1,V2,...",
                       help="values of one key (a scene key, or backend=c,python, "
                       "model=in-plane,plate); the grid is the product of all --vary")
    study.add_argument("--reference", action="append", metavar="KEY=V",
                       help="errors against a reference run with these overrides (default: "
                       "the finest run of the grid), or a closed form module:function")
    study.add_argument("--repeats", type=int, default=3, help="wall time = best of N runs")
    study.add_argument("--out", help="output folder (default results/study-<scene-name>/)")
    study.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing Dask scheduler (default: a local cluster)")
    study.add_argument("--workers", type=int, default=2,
                       help="local cluster workers, one run each at a time (0: serial)")
    study.add_argument("--error-of", action="append", metavar="PROBE.Q",
                       help="headline error of these probe quantities only (e.g. A.ux)")
    study.set_defaults(func=cmd_study)
    bench = add("bench", help="benchmarks")
    bench.add_argument("what", choices=("kernels", "newton", "solvers", "dynamic", "scaling",
                                        "modal", "all"), help="what to measure")
    bench.add_argument("--json", help="write the records to this JSON file")
    bench.add_argument("--codegen", action="store_true", help="also time a full codegen")
    bench.add_argument("--plot", help="scaling: write the log-log figure here (PNG)")
    bench.set_defaults(func=cmd_bench)
    paper = add("paper", help="reproduce the paper's tables and figures (4.1, 4.2)")
    paper.add_argument("--out", default="results/paper", help="output folder")
    paper.add_argument("--quick", action="store_true", help="coarser sweeps")
    paper.set_defaults(func=cmd_paper)
    return parser


def _ignore_interrupts() -> None:
    import contextlib
    import signal

    with contextlib.suppress(ValueError):  # not the main thread: no handlers to set
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _sigterm(signum, frame) -> None:
    raise KeyboardInterrupt("SIGTERM")  # the run writes where it stopped, then exits 130


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a record is emitted (it may be replaced
    after the handler is made, by tests or by a caller redirecting it)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property  # type: ignore[override]
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        message = record.getMessage()
        if record.levelno >= logging.ERROR:
            return f"piezoancf: {message}"
        if record.levelno >= logging.WARNING:
            return f"piezoancf: warning: {message}"
        if record.levelno >= logging.INFO:
            return f"piezoancf: {message}"
        return f"piezoancf [{record.name}]: {message}"


def configure_logging(verbose: int = 0, quiet: int = 0) -> Callable[[], None]:
    """The command line's logging: one stderr handler on the ``piezoancf`` logger, at
    WARNING by default, INFO with -v, DEBUG with -vv, ERROR with -q. Returns the function
    that puts the logger back as it was (``main`` may run inside another program)."""
    logger = logging.getLogger("piezoancf")
    before = (logger.level, logger.propagate, list(logger.handlers))
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(_Formatter())
        logger.addHandler(handler)
    logger.propagate = False  # the handler above prints it; a root handler would repeat it
    level = logging.WARNING - 10 * verbose + 10 * quiet
    logger.setLevel(min(max(level, logging.DEBUG), logging.ERROR))

    def restore() -> None:
        logger.setLevel(before[0])
        logger.propagate = before[1]
        logger.handlers[:] = before[2]

    return restore


def _stdout_closed() -> int:
    """The reader of stdout went away (``piezoancf list | head -1``): no traceback, and
    stdout pointed at /dev/null so the interpreter's final flush does not fail again."""
    import contextlib
    import os

    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return EXIT_BROKEN_PIPE


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    restore_logging = configure_logging(args.verbose, args.quiet)
    import signal

    try:  # only the main thread may install handlers (main() may run inside a worker)
        previous = signal.signal(signal.SIGTERM, _sigterm)
        previous_int = signal.getsignal(signal.SIGINT)
    except ValueError:
        previous = previous_int = False
    try:
        try:
            code = int(args.func(args))
            sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's last flush
            return code
        except BaseException:
            _ignore_interrupts()  # the one line below is printed whole, even on a 2nd Ctrl-C
            raise
    except BrokenPipeError:
        return _stdout_closed()
    except SceneError as exc:
        log.error("error: %s", exc)
        return EXIT_BAD_INPUT
    except SolveError as exc:
        from .io.run import RunInterrupted

        if isinstance(exc, RunInterrupted):
            log.error("%s", exc)
            return EXIT_INTERRUPTED
        log.error("solve failed: %s", exc)
        return EXIT_SOLVE_FAILED
    except OutputError as exc:
        log.error("output: %s", exc)
        return EXIT_OUTPUT
    except PiezoError as exc:
        log.error("error: %s", exc)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        log.error("interrupted; finished steps are on disk")
        return EXIT_INTERRUPTED
    finally:
        restore_logging()
        if previous is not False:
            signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
            signal.signal(signal.SIGINT, previous_int if previous_int is not None
                          else signal.SIG_DFL)


if __name__ == "__main__":
    sys.exit(main())
