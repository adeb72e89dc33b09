"""The progress bar every long loop shows: rich, on stderr, with frames/s and ETA."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

__all__ = ["Progress", "progress_bar"]

Progress = Callable[[int, "int | None"], None]
"""Called with ``(items done, total or None)``."""


@contextlib.contextmanager
def progress_bar(description: str, total: int | None = None) -> Iterator[Progress]:
    """A transient rich progress bar; yields the callable that advances it."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn
    from rich.progress import Progress as Bar

    columns = (TextColumn("{task.description}", markup=False), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"), TimeRemainingColumn())
    with Bar(*columns, console=Console(stderr=True, highlight=False, soft_wrap=True), transient=True) as bar:
        task = bar.add_task(description, total=total or None, rate="")

        def update(done: int, total: int | None) -> None:
            speed = bar.tasks[0].speed
            bar.update(task, completed=done, total=total or None, rate=f"{speed:6.1f} frames/s" if speed else "")

        yield update
