"""Suite-wide ordering: tests marked ``runs_last`` wait for work started in the background
at collection (the codegen regeneration check), so they go last."""

from __future__ import annotations


def pytest_collection_modifyitems(items) -> None:
    items.sort(key=lambda item: item.get_closest_marker("runs_last") is not None)
