"""The README's Python example runs exactly as written (so the README cannot rot)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks, "the README has no Python example"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    assert (tmp_path / "patch.h5").exists() and (tmp_path / "patch.xdmf").exists()
    assert (tmp_path / "patch.toml").exists() and (tmp_path / "figures" / "ux.png").exists()
    assert namespace["result"].probes["A"]["phi"] > 0  # positive charge raises the top electrode
