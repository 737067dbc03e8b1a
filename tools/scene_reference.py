"""Write docs/scenes.md, the scene and command-line reference, from the code that reads them.

    python -m piezoancf.tools.scene_reference            # rewrite docs/scenes.md
    python -m piezoancf.tools.scene_reference --check    # exit 1 if docs/scenes.md is out of date

Everything in the reference comes from the runtime itself, so it cannot drift from it: the
keys each section accepts, their choices and ranges (``scene.py``'s constants), their
defaults (the scene dataclasses), their descriptions (``scene.KEY_DOCS`` and
``scene.CHOICE_DOCS``), the packaged materials and scenes, the effects and what calls for
them (``effects.EFFECTS``), the command line (``cli.build_parser``) and its exit codes. The
few facts that live only in the parser's code (defaults such as ``analysis = "static"``,
which keys are required) are listed here and checked against the parser by
``tests/test_docs.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ..scene import schema as sc

#: where the reference is written: docs/ of the source tree this module belongs to
DEFAULT_PATH = Path(__file__).resolve().parent.parent / "docs" / "scenes.md"

#: keys the parser requires (a scene without one is refused naming it)
REQUIRED = (
    "material", "material.young", "material.poisson", "plate", "plate.length", "plate.width",
    "plate.thickness", "plate.mesh", "bc[].at", "bc[].fix", "joint[].kind", "joint[].at",
    "load[].kind", "probe[].name", "probe[].at", "dynamic.t_end", "dynamic.dt",
    "harmonic.frequencies",
)
#: defaults the parser fills in that are not a dataclass field's default (TOML text)
OTHER_DEFAULTS = {
    "name": "the file name without .toml",
    "description": '""',
    "analysis": '"static"',
    "effects": "inferred from the scene",
    "load[].region": '"all"',
    "load[].phase": "0.0",
    "load[].g": "[0.0, 0.0, -9.81]",
    "joint[].position": "the node's reference position",
    "material.name": '"custom"',
    "layer[].name": "layer<i> (i: its place in the stack, from 0)",
    "layer[].poling": '"up" for a piezoelectric layer',
    "plate.reference": '"mid"',
    "electrode[].region": '"all"',
    "plate.thickness": "the sum of the layers (with [[layer]])",
    "modal.shift": "the lowest modes",
    "harmonic.excite": "all loads and voltage sources",
}

#: each section: its title, the dotted prefix of its keys in KEY_DOCS, the keys the parser
#: accepts, and the dataclass whose field defaults are the keys' defaults
SECTIONS: tuple[tuple[str, str, Sequence[str], type | None], ...] = (
    ("Top level", "", sc.TOP_KEYS, None),
    ("[material]", "material.", sc.MATERIAL_KEYS, None),
    ("[plate]", "plate.", sc.PLATE_KEYS, sc.Plate),
    ("[[layer]]: layer stacks", "layer[].", sc.LAYER_KEYS, sc.Layer),
    ("[[electrode]]: electrodes and conductors", "electrode[].", sc.ELECTRODE_KEYS, sc.Electrode),
    ("[[circuit]]: what holds a conductor", "circuit[].", sc.CIRCUIT_KEYS, sc.Circuit),
    ("[[bc]]: supports", "bc[].", sc.BC_KEYS, None),
    ("[[joint]]", "joint[].", sc.JOINT_KEYS, None),
    ("[[load]]", "load[].", tuple(dict.fromkeys(k for ks in sc.LOAD_KEYS.values() for k in ks)),
     None),
    ("[[probe]]", "probe[].", sc.PROBE_KEYS, sc.Probe),
    ("[static]", "static.", sc.STATIC_KEYS, sc.StaticSettings),
    ("[dynamic]", "dynamic.", sc.DYNAMIC_KEYS, sc.DynamicSettings),
    ("[output]", "output.", sc.OUTPUT_KEYS, sc.OutputSettings),
    ("[modal]", "modal.", sc.MODAL_KEYS, sc.ModalSettings),
    ("[harmonic]", "harmonic.", sc.HARMONIC_KEYS, sc.HarmonicSettings),
    ("[damping]", "damping.", sc.DAMPING_KEYS, sc.DampingSettings),
)

#: exit codes of the command line (cli.EXIT_*) and what each means
EXIT_CODES = (
    (0, "finished"),
    ("EXIT_BAD_INPUT", "bad input: the message names the key, what is wrong and what is "
     "allowed (also a damaged checkpoint or step file on --resume, naming the file)"),
    ("EXIT_SOLVE_FAILED", "a solve failed, or a dynamic step failed its checks: the message "
     "names the load step or the time and the check; the finished steps stay on disk"),
    ("EXIT_OUTPUT", "the output folder cannot be used: another run is writing there, it "
     "holds an interrupted run (use --resume or --overwrite), the disk is full or "
     "read-only, --out is a file, or a file the run needs is a directory"),
    ("EXIT_INTERRUPTED", "interrupted (Ctrl-C, SIGTERM): summary.json says where; a "
     "dynamic run can be continued with --resume"),
    ("EXIT_BROKEN_PIPE", "stdout was closed early (e.g. piped into head); nothing else "
     "is printed"),
)

#: summary.json, key by key: (key, when it is there, what it holds)
SUMMARY = (
    ("scene", "always", "the scene's name"),
    ("analysis", "always", '"static", "dynamic", "modal" or "harmonic"'),
    ("effects", "always", "the effects simulated, in order"),
    ("model", "always", '"in-plane" (bending off, out-of-plane unknowns dropped) or '
     '"plate"'),
    ("unknowns", "always", "{mechanical, electrical, multipliers}: counts after the supports "
     "are eliminated"),
    ("backend", "always", '"c" or "python": the kernels that ran'),
    ("backend_reason", "always", "why that backend (built, missing, forced)"),
    ("build_flags", "always", "the C compiler flags, or null"),
    ("status", "always", '"running" while the run goes, then "finished", "failed" or '
     '"interrupted"'),
    ("probes", "after the first step", "static: {probe: {quantity: value}}; dynamic: "
     '{"t": [times], probe: {quantity: [values]}} at the output steps'),
    ("solver", "always", "converged, Newton iterations, load_steps (static) or steps, dt, "
     "rho_inf (dynamic), step_cuts, assembly and linear-solve seconds, factorizations per "
     "linear solver; on failure a one-line message and where the run stopped"),
    ("energy", "static; dynamic with output.energy", "static: {elastic, electric} in J; "
     "dynamic: lists {kinetic, gravity, elastic, electric, total} at the output steps"),
    ("terminals", "runs with [[electrode]]", 'static: {conductor: {"V": volts, "Q": '
     'coulombs}} at the final state (by its first electrode; Q = −∂Π/∂P); dynamic: '
     '{"t": [times], conductor: {"V", "Q", "current", "power": [...]}} at the output '
     "steps (current dQ/dt by differences, power V·I)"),
    ("warnings", "when there are any", "physical-validity warnings: fields beyond a "
     "material's coercive or breakdown field, membrane strains beyond 2 %, inputs accepted "
     "but unused"),
    ("kernel_seconds", "when the solve ran", "time spent in each generated kernel"),
    ("wall_time_s", "always", "the run's wall time, s"),
    ("resumed_from", "after --resume", "{step, t} the run continued from"),
    ("modes", "modal", '{"short": [Hz, ...], "open": [Hz, ...], "k_eff": [...]}: the '
     "conditions solved, frequencies ascending; k_eff with both"),
    ("frequency_response", "harmonic", '{"f": [Hz, ...], "probes": {probe: {quantity: '
     '{"abs": [...], "phase": [rad, ...]}}}}: the complex amplitude of each probe quantity '
     "for the exciting loads' values; with [[electrode]]s also \"terminals\": {conductor: "
     '{"V": {"abs", "phase"}}}'),
)

#: the files a run writes into its folder
RUN_FILES = (
    ("summary.json", "the summary above, rewritten after every finished step"),
    ("results.xdmf, results.h5", "every load step (static) or output step from t = 0 "
     "(dynamic): displacement, potential, the derived fields (membrane strain, curvature, "
     "membrane forces, bending moments, each layer's electric field, displacement and "
     "charge density) for ParaView, and the states, histories and scene for "
     "pz.Result.load(folder) (docs/outputs.md); also a failed run's finished steps (and an "
     "interrupted static run's); with about = \"static\" in modal and harmonic analyses, that state"),
    ("contours.png", "static: in-plane displacement, potential and u_z over the deformed "
     "plate"),
    ("probes.png, energy.png, terminals.png", "dynamic: probe histories; energies with "
     "output.energy; with [[electrode]]s each terminal's V(t) and power P(t)"),
    ("shapes.png", "static in several load steps, bending on: the centre line at each step"),
    ("deformed.png", "static, out of the plane: the deformed plate in 3-D coloured by u_z"),
    ("steps/step_*.npz, checkpoint.npz", "while a run goes, and after it failed or was "
     "interrupted: each finished step as it finishes, and (dynamic) the state to --resume "
     "from; removed when the run finishes"),
    ("modes.npz", "modal: frequencies, mass-normalised shapes (increments of every "
     "coordinate), k_eff, the state linearised about"),
    ("modes_short.pvd, modes_open.pvd, modes/", "modal: the mode shapes for ParaView (one "
     ".vtu per mode, scaled for display) and a PNG per mode"),
    ("frequency_response.npz", "harmonic: frequencies, the complex response of every "
     "coordinate, the probes' complex amplitudes"),
    ("bode.png", "harmonic: amplitude and phase of the probes over frequency"),
)


# ------------------------------------------------------------------------ formatting
def toml(value: Any) -> str:
    """A Python value as TOML text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml(v) for v in value) + "]"
    return repr(value)


def code(values: Iterable[Any]) -> str:
    return ", ".join(f"`{toml(v)}`" for v in values)


def cell(text: str) -> str:
    """Text for a Markdown table cell (a | would end the cell)."""
    return str(text).replace("|", "\\|")


def table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return out


# ------------------------------------------------------------------------ the keys
def allowed(key: str) -> str:
    """The values the parser accepts for a dotted KEY_DOCS key, from its constants."""
    materials = code(sorted(sc.MATERIALS))
    lo, hi = sc.PLATE_SIZE_RANGE
    choices = {
        "analysis": code(sc.ANALYSES),
        "effects": "a list from " + code(sc.EFFECTS),
        "material": f"{materials} or a table",
        "plate.length": f"{lo:g} to {hi:g}", "plate.width": f"{lo:g} to {hi:g}",
        "plate.thickness": "> 0, < min(length, width)",
        "plate.reference": code(sc.REFERENCES) + " or a height in [0, H] m",
        "layer[].material": f"{materials} or a table",
        "layer[].poling": code(sc.POLINGS),
        "layer[].thickness": "> 0",
        "electrode[].faces": "0 … number of layers",
        "circuit[].kind": code(sc.CIRCUIT_KINDS),
        "plate.mesh": f"nx, ny >= 1, nx·ny <= {sc.MAX_ELEMENTS:,}",
        "plate.quadrature": "{} to {}".format(*sc.QUADRATURE_RANGE),
        "bc[].at": "a selection (below)",
        "bc[].fix": code(sc.FIX_PRESETS) + ", or a list from " + code(sc.COMPONENTS),
        "joint[].kind": code(sc.JOINT_KINDS),
        "joint[].at": "`{ x = number, y = number }`",
        "load[].kind": code(sc.LOAD_KEYS),
        "load[].frequency": "> 0",
        "load[].region": '`"all"` or a selection',
        "load[].at": "an edge `{ x = 0.0 }` or a node `{ x = .., y = .. }`",
        "load[].axis": "nonzero",
        "load[].steps": ">= 1",
        "probe[].quantities": "a list from " + code(sc.PROBE_QUANTITIES),
        "static.steps": ">= 1", "static.tolerance": "> 0", "static.max_iterations": ">= 1",
        "static.newton": code(sc.NEWTON_VARIANTS), "dynamic.newton": code(sc.NEWTON_VARIANTS),
        "dynamic.t_end": "> 0", "dynamic.dt": "> 0", "dynamic.rho_inf": "0 to 1",
        "dynamic.output_every": ">= 1", "dynamic.tolerance": "> 0",
        "output.energy": "`true`, `false`", "output.fields": "`true`, `false`",
        "output.plots": "`true`, `false`",
        "modal.modes": "1 to 500", "modal.circuit": code(sc.MODAL_CIRCUITS),
        "harmonic.method": code(sc.HARMONIC_METHODS),
        "modal.about": code(sc.ABOUT_STATES), "modal.shift": ">= 0",
        "harmonic.frequencies": "> 0", "harmonic.about": code(sc.ABOUT_STATES),
        "harmonic.excite": "indices of [[load]], \"circuit.j\" of a voltage source",
        "damping.alpha": ">= 0", "damping.beta": ">= 0",
    }
    return choices.get(key, "")


def default(key: str, dataclass: type | None, name: str) -> str:
    if key in REQUIRED:
        return "**required**"
    if key in OTHER_DEFAULTS:
        text = OTHER_DEFAULTS[key]
        return f"`{text}`" if text[:1] in '"[0123456789-' else text
    if dataclass is not None:
        for f in dataclasses.fields(dataclass):
            if f.name == name and f.default is not dataclasses.MISSING:
                return f"`{toml(f.default)}`"
    return "—"


def missing_docs() -> list[str]:
    """Keys the parser accepts with no description in KEY_DOCS, and descriptions of keys
    it does not accept (the generator refuses to write a reference with either)."""
    accepted = {prefix + k for _, prefix, keys, _ in SECTIONS for k in keys
                if not (prefix == "" and k in ("bc", "joint", "load", "probe", "static",
                                               "dynamic", "output", "plate", "modal",
                                               "harmonic", "damping"))}
    documented = set(sc.KEY_DOCS)
    problems = sorted((accepted - documented) | (documented - accepted))
    # and every choice of a key with a fixed set of values described, nothing more
    choices = {"analysis": sc.ANALYSES, "fix": tuple(sc.FIX_PRESETS),
               "joint.kind": sc.JOINT_KINDS, "load.kind": tuple(sc.LOAD_KEYS),
               "probe.quantities": sc.PROBE_QUANTITIES, "newton": sc.NEWTON_VARIANTS,
               "modal.circuit": sc.MODAL_CIRCUITS, "about": sc.ABOUT_STATES,
               "harmonic.method": sc.HARMONIC_METHODS}
    for name, values in choices.items():
        described = set(sc.CHOICE_DOCS.get(name, {}))
        problems += [f"{name} = {v!r}" for v in sorted(set(values) ^ described)]
    return problems


def key_table(prefix: str, keys: Sequence[str], dataclass: type | None) -> list[str]:
    rows = []
    for name in keys:
        key = prefix + name
        if key not in sc.KEY_DOCS:
            continue  # a table of its own (plate, bc, ...), documented by its section
        kind, unit, text = sc.KEY_DOCS[key]
        rows.append((f"`{name}`", kind, unit or "", default(key, dataclass, name),
                     allowed(key), text))
    return table(("key", "type", "unit", "default", "allowed", "meaning"), rows)


def choice_table(name: str) -> list[str]:
    return table(("value", "meaning"),
                 ((f"`{toml(v)}`", text) for v, text in sc.CHOICE_DOCS[name].items()))


# ------------------------------------------------------------------------ sections
def _materials() -> list[str]:
    rows = []
    for name, m in sorted(sc.MATERIALS.items()):
        if not isinstance(m, sc.Material):
            derived = "orthotropic ply ([[layer]] only; constants in fibre axes)"
        elif m.is_piezoelectric:
            derived = (f"ē31 = {m.e31:.4g} C/m², ē32 = {m.e32:.4g} C/m², "
                       f"χ̄33 = {m.chi33_bar:.4g} F/m")
        else:
            derived = "elastic"
        consts = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                           for k, v in m.to_dict().items())
        rows.append((f"`{name}`", consts, derived))
    return table(("name", "datasheet constants (SI)", "derived layer constants"), rows)


def _loads() -> list[str]:
    rows = []
    for kind, keys in sc.LOAD_KEYS.items():
        rows.append((f"`{kind}`", ", ".join(f"`{k}`" for k in keys if k != "kind"),
                     sc.CHOICE_DOCS["load.kind"][kind]))
    return table(("kind", "keys", "meaning"), rows)


def _effects() -> list[str]:
    from ..physics.effects import EFFECTS

    return table(("effect", "unknowns it needs", "called for by"),
                 ((f"`{e.name}`", ", ".join(e.unknowns), e.called_for_by)
                  for e in EFFECTS.values()))


def _action_row(action: argparse.Action) -> tuple[str, str]:
    if action.option_strings:
        name = ", ".join(action.option_strings)
        if action.nargs != 0:
            metavar = action.metavar or (
                "{" + ",".join(map(str, action.choices)) + "}" if action.choices
                else action.dest.upper())
            name += f" {metavar}"
    else:
        name = action.metavar or (
            "{" + ",".join(map(str, action.choices)) + "}" if action.choices else action.dest)
    text = action.help or ""
    if isinstance(action, argparse._AppendAction):
        text += " (repeatable)"
    if (action.default not in (None, False, argparse.SUPPRESS, 0) and action.option_strings
            and not isinstance(action, (argparse._VersionAction, argparse._HelpAction))):
        text += f" (default {action.default})"
    return f"`{name}`", text


def _commands() -> list[str]:
    from ..cli import build_parser

    parser = build_parser()
    lines = ["Options before the command apply to every command and may also follow it:", ""]
    lines += table(("option", "meaning"),
                   (_action_row(a) for a in parser._actions
                    if not isinstance(a, argparse._SubParsersAction)))
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in sub._choices_actions}
    for name, command in sub.choices.items():
        lines += ["", f"### `piezoancf {name}`", "", helps.get(name, "") + ".", ""]
        actions = [a for a in command._actions if not isinstance(a, argparse._HelpAction)
                   and a.dest not in ("verbose", "quiet")]
        lines += table(("argument", "meaning"), (_action_row(a) for a in actions))
    return lines


def _exit_codes() -> list[str]:
    from .. import cli

    rows = [(str(code if isinstance(code, int) else getattr(cli, code)), text)
            for code, text in EXIT_CODES]
    return table(("status", "meaning"), rows)


def reference() -> str:
    """The whole of docs/scenes.md."""
    problems = missing_docs()
    if problems:
        raise SystemExit("scene_reference: keys without a description in scene.KEY_DOCS, or "
                         "descriptions of keys the parser does not accept: " +
                         ", ".join(problems))
    out = [
        "# Scene and command-line reference",
        "",
        "<!-- Generated by `python -m piezoancf.tools.scene_reference` from the runtime's own "
        "schema (runtime/scene/schema.py, runtime/cli.py); do not edit by hand. -->",
        "",
        "A scene is one TOML file: the plate, its material, what holds it, what loads it, "
        "which analysis, what to report. Units are SI throughout. `piezoancf list` shows the "
        "packaged scenes (their files are in `runtime/scenes/`), `piezoancf explain SCENE` "
        "what a scene calls for, and an unknown or malformed key is refused with one line "
        "naming the dotted key, what is wrong and what is allowed.",
        "",
        "Dotted keys (for `--set` and in messages) count array items from 0: `load.0.value` "
        "is the first `[[load]]`'s value, `bc.1.fix` the second support's. Below, `bc[].at` "
        "means the `at` of any `[[bc]]`.",
        "",
        "## Command line",
        "",
    ]
    out += _commands()
    out += ["", "`--set KEY=VALUE` takes a TOML value (`[8, 8]`, `1e-4`, `\"full\"`, `true`); "
            "text that is not TOML is taken as a string (`--set analysis=dynamic`). Setting a "
            "key inside a packaged material (`--set material.young=3e9`) copies its constants "
            "first.", "", "## Exit status", "",
            "Every failure prints one line on stderr (`piezoancf: error: ...`, "
            "`piezoancf: solve failed: ...`, `piezoancf: output: ...`).", ""]
    out += _exit_codes()
    for title, prefix, keys, dataclass in SECTIONS:
        out += ["", f"## {title}", ""]
        if prefix == "material.":
            out += ["`material = \"name\"` picks a packaged material; a table gives the "
                    "datasheet constants (elasticity is isotropic). Packaged materials:", ""]
            out += _materials()
            out += [""]
        if prefix == "bc[].":
            out += ["Presets of `fix` (what a preset holds node by node, at a point or "
                    "along a line, is in [physics.md](physics.md#supports)):", ""]
            out += choice_table("fix")
            out += ["", "The components of a `fix` list: `ux, uy, uz` (position), `rx_x, "
                    "rx_y, rx_z` (the slope r_x), `ry_x, ry_y, ry_z` (r_y), `phi` (the "
                    "potential difference).", ""]
        if prefix == "joint[].":
            out += choice_table("joint.kind") + [""]
        if prefix == "load[].":
            out += _loads() + [""]
        if prefix == "probe[].":
            out += ["Probe quantities:", ""] + choice_table("probe.quantities") + [""]
        if prefix == "":
            out += ["Besides the keys below, a scene has the tables `[material]` (or a "
                    "material name), `[plate]`, `[static]`, `[dynamic]`, `[output]`, `[modal]`, "
                    "`[harmonic]`, `[damping]` and the "
                    "arrays of tables `[[bc]]`, `[[joint]]`, `[[load]]`, `[[probe]]`, each "
                    "in its own section here.", "", "Analyses:", ""]
            out += choice_table("analysis") + [""]
        if prefix in ("static.", "dynamic."):
            out += ["`newton`:", ""] + choice_table("newton") + [""]
        if prefix == "modal.":
            out += ["A modal analysis (`analysis = \"modal\"`; the section may be left out "
                    "for its defaults). `circuit`:", ""] + choice_table("modal.circuit")
            out += ["", "`about` (also of `[harmonic]`):", ""] + choice_table("about")
            out += ["", "See [modal-harmonic.md](modal-harmonic.md) for what is solved and "
                    "the checks.", ""]
        if prefix == "harmonic.":
            out += ["A harmonic analysis (`analysis = \"harmonic\"`, this section required): "
                    "the exciting loads' values are the amplitudes (phase 0) of sinusoidal "
                    "loads; the response is linear in them. `method`:", ""]
            out += choice_table("harmonic.method") + [""]
        if prefix == "damping.":
            out += ["Used by harmonic analyses; modal damping ratio "
                    "ζ = α/(2ω) + βω/2.", ""]
        out += key_table(prefix, keys, dataclass)
    out += [
        "", "## Selections", "",
        "`at` and `region` select nodes (or, for `region`, elements) by reference "
        "coordinates, `x` in [0, length], `y` in [0, width], whatever `plate.origin` is. A "
        "coordinate is a number (a line) or `[lo, hi]` (a range); a coordinate left out "
        "means any. `{ x = 0.0 }` is the edge x = 0, `{ x = 0.0, y = 0.0 }` one node, "
        "`{ x = [0.0, 0.05] }` a strip. Matching uses a tolerance relative to the element "
        "size, and a selection that matches no node is an error.",
        "", "## Effects", "",
        "`effects = [...]` lists what to simulate; left out, the scene's contents decide "
        "(`piezoancf explain` prints each effect, on or off, and why). An explicit list must "
        "make sense: `membrane` always, `piezo` with `dielectric`, `inertia` for a dynamic, "
        "modal or harmonic analysis, `gravity` with a gravity load.", "",
    ]
    out += _effects()
    out += ["", "## summary.json", "",
            "`piezoancf run` writes `summary.json` into its folder (`--json` also prints it):",
            ""]
    out += table(("key", "present", "holds"), ((f"`{k}`", w, t) for k, w, t in SUMMARY))
    out += ["", "## Files of a run", ""]
    out += table(("file", "holds"), ((f"`{k}`", t) for k, t in RUN_FILES))
    out += ["", "One run writes into a folder at a time (a lock, `DIR/.piezoancf.lock`). A "
            "folder that holds an interrupted run is refused unless `--resume DIR` continues "
            "it or `--overwrite` replaces it; a finished run's files are removed before a new "
            "run writes. `--resume` on a finished run (same scene) has nothing to do. The "
            "result files, the derived fields and `pz.Result`: "
            "[outputs.md](outputs.md).", ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m piezoancf.tools.scene_reference",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare with the file instead of writing it (exit 1 if stale)")
    parser.add_argument("--out", type=Path, default=DEFAULT_PATH, help="the reference file")
    args = parser.parse_args(argv)
    text = reference()
    if args.check:
        current = args.out.read_text() if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is out of date: run python -m piezoancf.tools.scene_reference",
                  file=sys.stderr)
            return 1
        print(f"{args.out} is up to date")
        return 0
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
