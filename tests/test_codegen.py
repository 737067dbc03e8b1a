"""The generated code is current, untouched, compiled from what is committed, warning-free."""

from __future__ import annotations

import importlib.util
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from piezoancf.fem.kernels import GENERATED_DIR, BackendError, check_generated_files, load_backend


def test_manifest_hashes_match_the_files():
    """SymPy-free: a hand edit of a generated file is caught."""
    assert check_generated_files() == []


def test_manifest_detects_an_edit(tmp_path, monkeypatch):
    copy = tmp_path / "generated"
    shutil.copytree(GENERATED_DIR, copy)
    (copy / "membrane.c").write_text((copy / "membrane.c").read_text().replace("0.5", "0.4", 1))
    import piezoancf.fem.kernels as kernels

    monkeypatch.setattr(kernels, "GENERATED_DIR", copy)
    assert kernels.check_generated_files() == ["membrane.c"]


def _regeneration_dir() -> Path:
    """Where the regeneration check writes its output, shared by the workers of one run
    (pytest-xdist's run id; the process id without xdist)."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID") or f"pid{os.getpid()}"
    return Path(tempfile.gettempdir()) / f"piezoancf-regeneration-{run}"


def _start_regeneration() -> Path | None:
    """The regeneration check as a background process, started once per test run when the
    suite is collected (by the first worker to collect: each of pytest-xdist's workers
    imports this module, and a second regeneration is minutes of SymPy for nothing). It is
    the suite's longest test, so it runs beside the others, and its test, which waits for
    its exit code file, runs last (tests/conftest.py) on whichever worker."""
    if importlib.util.find_spec("sympy") is None or importlib.util.find_spec("casadi") is None:
        return None
    folder = _regeneration_dir()
    try:
        folder.mkdir()  # atomic: exactly one worker starts it
    except FileExistsError:
        return folder
    command = (f"{shlex.quote(sys.executable)} -m piezoancf.codegen --check "
               f"> {shlex.quote(str(folder / 'out'))} 2> {shlex.quote(str(folder / 'err'))}; "
               f"echo $? > {shlex.quote(str(folder / 'rc.tmp'))} && "
               f"mv {shlex.quote(str(folder / 'rc.tmp'))} {shlex.quote(str(folder / 'rc'))}")
    subprocess.Popen(["/bin/sh", "-c", command], stdin=subprocess.DEVNULL,
                     env={"PYTHONHASHSEED": "123", "PATH": "/usr/bin:/bin"})
    return folder


_REGENERATION = _start_regeneration()


@pytest.mark.runs_last
def test_generated_is_current_against_codegen():
    """Regenerates in memory and diffs; a hash seed other than make codegen's (0) also shows
    the output does not depend on set ordering."""
    if _REGENERATION is None:
        pytest.skip("the codegen extra (sympy, casadi) is not installed")
    rc = _REGENERATION / "rc"
    deadline = time.monotonic() + 1800
    while not rc.exists():
        assert time.monotonic() < deadline, "the regeneration check did not finish in 30 min"
        time.sleep(1.0)
    code, stderr = int(rc.read_text()), (_REGENERATION / "err").read_text()
    shutil.rmtree(_REGENERATION, ignore_errors=True)  # read: nothing else waits for it
    assert code == 0, stderr


def test_generated_files_carry_no_paths_dates_or_hosts():
    import re

    for path in sorted(GENERATED_DIR.iterdir()):
        if path.is_file() and path.suffix in {".c", ".h", ".py", ".json", ".md"}:
            text = path.read_text()
            assert "/work/" not in text and "/tmp/" not in text, path.name
            assert not re.search(r"20\d\d-\d\d-\d\d", text), path.name


def test_extension_is_built_from_the_committed_generated_code():
    try:
        backend = load_backend("c")
    except BackendError as exc:
        pytest.skip(f"no C backend: {exc}")
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    from piezoancf import _kernels

    assert _kernels.ffi.string(_kernels.lib.pz_signature()).decode() == \
        manifest["codegen_signature"]
    assert backend.name == "c"


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_generated_c_compiles_with_all_warnings_as_errors(tmp_path):
    for source in sorted(GENERATED_DIR.glob("*.c")):
        result = subprocess.run(
            ["cc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-pedantic",
             "-I", str(GENERATED_DIR), "-c", str(source), "-o", str(tmp_path / "k.o")],
            capture_output=True, text=True)
        assert result.returncode == 0, f"{source.name}: {result.stderr}"


def test_backend_c_missing_is_a_clear_error(monkeypatch):
    import piezoancf.fem.kernels as kernels

    def missing():
        raise BackendError("the C kernels are not built (test)")

    monkeypatch.setattr(kernels, "_load_c", missing)
    kernels.load_backend.cache_clear()
    try:
        with pytest.raises(BackendError, match="not built"):
            kernels.load_backend("c")
        auto = kernels.load_backend(None)
        assert auto.name == "python" and "not built" in auto.reason
    finally:
        kernels.load_backend.cache_clear()
