"""Shared fixtures; tests marked ``real_data`` are skipped unless KINETRACK_DATA is set."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from kinetrack.datasets import DATA_ENV

# a script the live tests run with the system's Python (PyGObject), not a test module
collect_ignore = ["rtsp_server.py"]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    root = os.environ.get(DATA_ENV)
    if root and Path(root).is_dir():
        return
    reason = f"needs the shared datasets: set {DATA_ENV} to their folder (CI uses ../shared/data)"
    if root:
        reason = f"{DATA_ENV}={root} is not a folder"
    skip = pytest.mark.skip(reason=reason)
    for item in items:
        if "real_data" in item.keywords:
            item.add_marker(skip)


@pytest.fixture()
def data_root() -> Path:
    from kinetrack.datasets import data_root

    return data_root()
