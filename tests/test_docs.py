"""The documentation is checked against the code: the scene reference is regenerated and
compared, its defaults and required keys are checked against the parser, the commands shown
in README.md and docs/*.md are run, and every relative link must resolve."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest

from piezoancf.cli import main
from piezoancf.errors import SceneError
from piezoancf.scene import schema as sc
from piezoancf.tools import scene_reference as ref

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: a shell command whose trailing comment starts with this is shown, not run here (it takes
#: minutes); ``make`` targets are not run either (they build and test this repository, this
#: test among them). The list must stay short.
NOT_RUN = "# slow"
MAX_NOT_RUN = 16


def not_run(command: tuple[str, str]) -> bool:
    return command[1].startswith(NOT_RUN) or command[0].startswith("make ")


# ------------------------------------------------------------------ scene reference
def test_scene_reference_is_up_to_date(tmp_path):
    assert ref.DEFAULT_PATH.read_text() == ref.reference(), \
        "docs/scenes.md is stale: run python -m piezoancf.tools.scene_reference"
    assert ref.main(["--check"]) == 0
    stale = tmp_path / "scenes.md"
    stale.write_text(ref.reference().replace("Gauss points per direction", "Gauss points"))
    assert ref.main(["--check", "--out", str(stale)]) == 1
    assert ref.main(["--out", str(stale)]) == 0 and ref.main(["--check", "--out", str(stale)]) == 0


def test_every_key_and_choice_the_parser_accepts_is_described():
    assert ref.missing_docs() == []
    # and the check can fail: a key the parser accepts without a description is named
    saved = sc.KEY_DOCS.pop("plate.quadrature")
    try:
        assert ref.missing_docs() == ["plate.quadrature"]
    finally:
        sc.KEY_DOCS["plate.quadrature"] = saved


def _full_scene() -> dict:
    """One of everything the REQUIRED list names."""
    return {
        "name": "full", "analysis": "dynamic",
        "material": {"young": 1e9, "poisson": 0.3, "density": 1000.0},
        "plate": {"length": 1.0, "width": 1.0, "thickness": 0.01, "mesh": [2, 2]},
        "bc": [{"at": {"x": 0.0}, "fix": "clamp"}],
        "joint": [{"kind": "spherical", "at": {"x": 1.0, "y": 1.0}}],
        "load": [{"kind": "gravity"}],
        "probe": [{"name": "A", "at": {"x": 1.0, "y": 1.0}}],
        "dynamic": {"t_end": 0.1, "dt": 0.01},
        "harmonic": {"frequencies": [1.0]},
    }


@pytest.mark.parametrize("key", ref.REQUIRED)
def test_documented_required_keys_are_required(key):
    data = _full_scene()
    parts = key.replace("[]", ".0").split(".")
    table = data
    for part in parts[:-1]:
        table = table[int(part)] if part.isdigit() else table[part]
    del table[parts[-1]]
    with pytest.raises(SceneError) as err:
        sc.load_scene_dict(data)
    assert err.value.key == ".".join(parts)


def test_documented_defaults_are_the_parsers():
    plate = {"length": 1.0, "width": 1.0, "thickness": 0.01, "mesh": [2, 2]}
    minimal = sc.load_scene_dict({"material": "pvdf", "plate": plate}, source="a/b.toml")
    assert ref.OTHER_DEFAULTS["analysis"] == f'"{minimal.analysis}"'
    scene = sc.load_scene_dict({
        "analysis": "dynamic",
        "material": {"young": 1e9, "poisson": 0.3, "density": 1000.0, "d31": 1e-11,
                     "d32": 1e-11, "rel_permittivity": 10.0},
        "plate": {"length": 1.0, "width": 1.0, "thickness": 0.01, "mesh": [2, 2]},
        "joint": [{"kind": "spherical", "at": {"x": 0.0, "y": 0.0}}],
        "load": [{"kind": "gravity"},
                 {"kind": "surface_charge", "amplitude": 1.0, "frequency": 1.0}],
        "probe": [{"name": "A", "at": {"x": 1.0, "y": 1.0}}],
        "dynamic": {"t_end": 0.1, "dt": 0.01},
    }, source="dir/my-scene.toml")
    assert ref.OTHER_DEFAULTS["name"] == "the file name without .toml" and \
        scene.name == "my-scene"
    assert ref.OTHER_DEFAULTS["description"] == f'"{scene.description}"'
    assert scene.effects is None
    assert ref.OTHER_DEFAULTS["material.name"] == f'"{scene.material.name}"'
    assert scene.joints[0].position is None  # the reference position
    assert ref.OTHER_DEFAULTS["load[].g"] == ref.toml(scene.loads[0].g)
    assert ref.OTHER_DEFAULTS["load[].phase"] == ref.toml(scene.loads[1].phase)
    assert ref.OTHER_DEFAULTS["load[].region"] == '"all"' and scene.loads[1].region is None
    # the documented dataclass defaults are the ones the parser fills in
    assert scene.static == sc.StaticSettings() and scene.output == sc.OutputSettings()
    assert scene.probes[0].quantities == sc.Probe("A", (0.0, 0.0)).quantities
    plate = sc.Plate(1.0, 1.0, 0.01, (2, 2))
    assert (scene.plate.quadrature, scene.plate.origin) == (plate.quadrature, plate.origin)
    assert scene.dynamic == sc.DynamicSettings(t_end=0.1, dt=0.01)


def test_documented_summary_layout_is_a_runs(tmp_path, capsys):
    documented = {key for key, _, _ in ref.SUMMARY}
    always = {key for key, when, _ in ref.SUMMARY if when == "always"}
    for argv in (["run", "paper-4.1", "--set", "plate.mesh=[2,2]"],
                 ["run", "paper-4.4", "--set", "plate.mesh=[2,2]", "--set", "dynamic.t_end=0.002"]):
        out = tmp_path / argv[1]
        assert main([*argv, "--out", str(out), "--json"]) == 0
        printed = json.loads(capsys.readouterr().out)
        summary = json.loads((out / "summary.json").read_text())
        assert printed == summary
        assert always <= set(summary) <= documented, argv[1]


# ------------------------------------------------------------------ shell commands
def shell_blocks() -> list[tuple[str, list[tuple[str, str]]]]:
    """The sh code blocks: (where, [(command, trailing comment), ...]), continuation lines
    joined."""
    found = []
    for path in DOCS:
        text = path.read_text()
        for block in re.finditer(r"^```sh\n(.*?)^```", text, re.S | re.M):
            where = f"{path.name}:{text.count(chr(10), 0, block.start()) + 1}"
            lines, commands = block.group(1).split("\n"), []
            i = 0
            while i < len(lines):
                line = lines[i]
                while line.rstrip().endswith("\\") and i + 1 < len(lines):
                    i += 1
                    line = line.rstrip()[:-1] + " " + lines[i].strip()
                i += 1
                command, _, comment = line.partition(" # ")
                if command.strip() and not command.lstrip().startswith("#"):
                    commands.append((command.strip(), ("# " + comment.strip()) if comment else ""))
            found.append((where, commands))
    return found


def test_the_docs_show_commands_and_few_are_not_run():
    commands = [c for _, block in shell_blocks() for c in block]
    skipped = [c for c in commands if not_run(c)]
    assert len(skipped) <= MAX_NOT_RUN, skipped
    assert len(commands) - len(skipped) >= 10  # most of what the docs show is run
    # every piezoancf command the docs show parses (the long ones too)
    from piezoancf.cli import build_parser

    for command, _ in commands:
        words = shlex.split(command.split("|")[0])
        if words[0] == "piezoancf":
            build_parser().parse_args(words[1:])  # exits (status 2) on a bad option: fails


@pytest.mark.slow
@pytest.mark.parametrize("where, commands", [pytest.param(w, b, id=w) for w, b in shell_blocks()
                                             if any(not not_run(c) for c in b)])
def test_docs_commands_run(where, commands, tmp_path):
    """Each block's cheap commands, in order, in one fresh folder: each exits as the doc says
    (0, or the status its ``# exit N`` comment gives), with no traceback."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               MPLBACKEND="Agg")
    for command, comment in commands:
        if not_run((command, comment)):
            continue
        expected = int(m.group(1)) if (m := re.match(r"# exit (\d+)", comment)) else 0
        proc = subprocess.run(["bash", "-o", "pipefail", "-c", command], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == expected, f"{where}: {command}\n{proc.stderr[-2000:]}"
        assert "Traceback" not in proc.stderr, f"{where}: {command}\n{proc.stderr[-2000:]}"


# ------------------------------------------------------------------ links
def slug(title: str) -> str:
    """The anchor a Markdown renderer (GitHub's rule) gives a heading."""
    title = unicodedata.normalize("NFC", title.strip().lower())
    title = re.sub(r"[^\w\- ]", "", title)
    return title.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.S | re.M)
    return {slug(h) for h in re.findall(r"^#+ (.+)$", text, re.M)}


def test_every_relative_link_resolves():
    checked = 0
    for path in DOCS:
        text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.S | re.M)
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target):
                continue  # an absolute URL
            file, _, anchor = target.partition("#")
            dest = (path.parent / file).resolve() if file else path
            assert dest.exists(), f"{path.name}: link to {target} does not resolve"
            assert ROOT in dest.parents or dest == ROOT, f"{path.name}: {target} leaves the repo"
            if anchor and dest.suffix == ".md":
                assert anchor in anchors(dest), f"{path.name}: no heading #{anchor} in {file}"
            checked += 1
    assert checked >= 10


def test_heading_anchors_follow_the_renderers_rule():
    """Punctuation dropped, spaces to hyphens (GitHub's anchors)."""
    assert slug("Supports: what clamp, pin, all hold") == "supports-what-clamp-pin-all-hold"
    assert slug("[[bc]]: supports") == "bc-supports"
