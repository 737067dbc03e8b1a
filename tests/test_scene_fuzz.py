"""Bad input never escapes as a traceback (issue 6, items 7–8).

A hypothesis property test mutates the packaged scenes (delete keys, rename keys with
typos, replace values with wrong types, NaN, ±inf, negative, zero, huge numbers, strings,
lists, nested tables, out-of-range selections, add stray keys) and feeds each to
``load_scene_dict``: every one is either accepted — and then ``Problem(scene)`` either
builds or raises SceneError (the mesh-level checks: selections matching no node) — or
rejected with a one-line SceneError that names a key. Nothing else may be raised.

And the command line: a bad scene exits with status 2, one line on stderr naming the
key, no traceback, nothing written that looks like a result.
"""

from __future__ import annotations

import copy
import datetime
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import hypothesis.strategies as st
import numpy as np
import pytest
import tomllib
from hypothesis import HealthCheck, given, settings

from piezoancf.errors import SceneError
from piezoancf.fem.assembly import Problem
from piezoancf.scene.schema import load_scene_dict, packaged_scenes

BASES = {name: tomllib.loads(path.read_text()) for name, path in packaged_scenes().items()}
MAX_ELEMENTS_TO_BUILD = 64  # Problem() only for small meshes (huge meshes are legal input)

BAD_VALUES: list[Any] = [
    math.nan, math.inf, -math.inf, 0, 0.0, -1, -1.0, -1e-300, 1e300, 10**30, -(10**30),
    1e-320, 2**63, 10**400, 1e31, -1e29, True, False, "", "x", "clamp", "all", "pvdf", "nan", [], [0], [1, 2],
    [0.0, 0.0, 0.0], [1, 2, 3, 4], [math.nan, 0, 0], ["a", "b"], [[1, 2], [3, 4]], {},
    {"x": 0.0}, {"x": [0.0, 0.05]}, {"y": -1.0}, {"x": 5.0, "y": 5.0}, {"x": [0.1, 0.0]},
    {"x": "0"}, {"z": 1}, {"a": {"b": 1}}, [{"x": 0.0}], 0.5, 1.0, 0.1, 1, 2, 3, 7, 8,
    datetime.date(2024, 1, 1), datetime.time(12, 0), None,
]
ANY_KEYS = ["x", "y", "value", "at", "kind", "mesh", "steps", "dt", "t_end", "fix", "g",
            "young", "poisson", "density", "foo", "Young", "thicknes", "rho_inf", "axis"]


def paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (keys and list indices) into a nested scene dict, the root included."""
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += paths(v, prefix + (i,))
    return out


def parent_of(doc: Any, path: tuple) -> Any:
    for p in path[:-1]:
        doc = doc[p]
    return doc


def typo(name: str, draw) -> str:
    if not name:
        return "x"
    i = draw(st.integers(0, len(name) - 1))
    how = draw(st.sampled_from(["drop", "swap", "upper", "double", "char"]))
    if how == "drop":
        return name[:i] + name[i + 1:] or "_"
    if how == "swap" and len(name) > 1:
        j = min(i + 1, len(name) - 1)
        chars = list(name)
        chars[i], chars[j] = chars[j], chars[i]
        return "".join(chars)
    if how == "upper":
        return name[:i] + name[i].upper() + name[i + 1:]
    if how == "double":
        return name[:i] + name[i] + name[i:]
    return name[:i] + draw(st.sampled_from("abz_0. ")) + name[i + 1:]


def bad_value(draw) -> Any:
    return copy.deepcopy(draw(st.sampled_from(BAD_VALUES)))  # never share: mutations follow


@st.composite
def mutated_scenes(draw) -> dict:
    doc = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    for _ in range(draw(st.integers(1, 3))):
        candidates = paths(doc)
        path = draw(st.sampled_from(candidates))
        how = draw(st.sampled_from(["delete", "rename", "replace", "replace", "replace",
                                    "add", "scale"]))
        if not path:  # the root: add a stray or known key
            doc[draw(st.sampled_from(ANY_KEYS))] = bad_value(draw)
            continue
        parent, last = parent_of(doc, path), path[-1]
        if how == "delete":
            del parent[last]
        elif how == "rename" and isinstance(parent, dict):
            parent[typo(str(last), draw)] = parent.pop(last)
        elif how == "add" and isinstance(parent[last], dict):
            parent[last][draw(st.sampled_from(ANY_KEYS))] = bad_value(draw)
        elif how == "scale" and isinstance(parent[last], (int, float)) \
                and not isinstance(parent[last], bool):
            factor = draw(st.sampled_from([-1, 0, 1e-12, 0.5, 2, 10, 1e6, 1e12, math.inf]))
            try:
                value = parent[last] * factor
                parent[last] = int(value) if isinstance(parent[last], int) and math.isfinite(
                    value) else value
            except OverflowError:  # an integer too large for a float
                parent[last] = -parent[last]
        else:
            parent[last] = bad_value(draw)
    return doc


def n_elements(scene) -> int:
    return scene.plate.mesh[0] * scene.plate.mesh[1]


@pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow or NaN in set-up is a bug
# 5000 mutations (derandomized: the same ones every run) keep this test near 30 s (alone; about
# 50 s beside another worker), within the suite's 15 minutes; every packaged scene is a base
@settings(max_examples=5000, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated_scenes())
def test_mutated_scenes_are_accepted_or_rejected_cleanly(doc):
    try:
        scene = load_scene_dict(doc)
    except SceneError as exc:
        text = str(exc)
        assert exc.key and "\n" not in text and text.startswith(exc.key)
        return
    if n_elements(scene) <= MAX_ELEMENTS_TO_BUILD:
        try:
            problem = Problem(scene, "python")
        except SceneError as exc:
            assert exc.key and "\n" not in str(exc)
            return
        for vec in problem.load_vectors.values():  # the set-up's numbers are numbers
            assert np.all(np.isfinite(vec))
        if problem.mass_full is not None:
            assert np.all(np.isfinite(problem.mass_full))


def test_every_packaged_scene_builds():
    for name, doc in BASES.items():
        scene = load_scene_dict(doc, name)
        assert Problem(scene).n_unknowns > 0


BAD_CLI = [  # (override, key named in the message)
    ("plate.thickness=-1e-3", "plate.thickness"),
    ("material.poisson=0.7", "material"),
    ("plate.mesh=[0,4]", "plate.mesh"),
    ("load.0.value=nan", "load.0.value"),
    ("bc.0.at={x=5.0}", "bc.0.at.x"),
    ("bc.0.at={x=0.055,y=0.0}", "bc.0.at"),  # a mesh-level check: matches no node
    ("plate.length=1e300", "plate.length"),  # found by the fuzzer: overflowed the set-up
]


def test_cli_bad_scene_exit_2_one_line_nothing_written(tmp_path: Path):
    for override, key in BAD_CLI:
        out = tmp_path / "out"
        res = subprocess.run([sys.executable, "-m", "piezoancf.cli", "run", "paper-4.1",
                              "--set", override, "--out", str(out)],
                             capture_output=True, text=True, timeout=60)
        assert res.returncode == 2, (override, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and key in lines[0], (override, res.stderr)
        assert "Traceback" not in res.stderr
        assert not (out / "summary.json").exists() and not (out / "results.h5").exists()
    # a typo in a key: the message names the key and the nearest valid name
    bad = tmp_path / "typo.toml"
    text = (packaged_scenes()["paper-4.2"]).read_text().replace("thickness", "thicknes")
    bad.write_text(text)
    res = subprocess.run([sys.executable, "-m", "piezoancf.cli", "run", str(bad), "--out",
                          str(tmp_path / "typo")], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "plate.thicknes" in res.stderr
    assert "did you mean 'thickness'" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "typo" / "summary.json").exists()
