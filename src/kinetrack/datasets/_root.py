"""Where the shared datasets live."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["DATA_ENV", "data_path", "data_root"]

DATA_ENV = "KINETRACK_DATA"
"""The environment variable naming the folder of real datasets (CI: ``../shared/data``)."""


def data_root() -> Path:
    """Return the data folder named by ``KINETRACK_DATA``.

    Raises
    ------
    FileNotFoundError
        If the variable is unset or names no folder; the message says how to set it.
    """
    value = os.environ.get(DATA_ENV)
    if not value:
        raise FileNotFoundError(f"{DATA_ENV} is not set; point it at the folder of datasets, e.g. {DATA_ENV}=../shared/data")
    root = Path(value).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"{DATA_ENV}={value} is not a folder")
    return root


def data_path(*parts: str) -> Path:
    """Return ``data_root() / parts``, raising :class:`FileNotFoundError` if it is missing.

    For example ``data_path("flow", "middlebury", "Grove3")`` is the Grove3 folder.
    """
    path = data_root().joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist in the data folder ({DATA_ENV})")
    return path
