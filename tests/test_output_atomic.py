"""Atomic result files: an interrupt in the middle of a write leaves no partial file."""

from __future__ import annotations

from pathlib import Path

import pytest

from piezoancf.io.output import atomic_write


def test_interrupted_write_leaves_neither_file_nor_tmp(tmp_path: Path) -> None:
    target = tmp_path / "step_00001.npz"

    def half_then_interrupt(fh) -> None:
        fh.write(b"half a file")
        raise KeyboardInterrupt("SIGTERM")  # what the CLI's SIGTERM handler raises

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_interrupt)
    assert list(tmp_path.iterdir()) == []


def test_write_replaces_the_old_file_whole(tmp_path: Path) -> None:
    target = tmp_path / "summary.json"
    target.write_bytes(b"old")
    atomic_write(target, lambda fh: fh.write(b"new contents"))
    assert target.read_bytes() == b"new contents"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
