"""Timing in one process: warm-up, repeated runs, median/min/max, ratios against a peer.

Measure ours and the peer on the same data in the same process, pinned to one thread for the
headline figure (DESIGN.md, "Measuring on these 2-core machines"), and never gate tests on
time: these machines are shared and noisy.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import platform
import re
import statistics
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Timing", "machine", "markdown_table", "measure", "record", "threads"]

RESULTS = Path(__file__).with_name("RESULTS.md")


@dataclass(frozen=True)
class Timing:
    """Wall-clock times of one callable, in milliseconds."""

    name: str
    median_ms: float
    min_ms: float
    max_ms: float
    runs: int

    def ratio(self, peer: Timing) -> float:
        """How many times slower than ``peer`` (median over median; < 1 means faster)."""
        return self.median_ms / peer.median_ms


def measure(function: Callable[[], object], *, name: str, repeat: int = 5, warmup: int = 1) -> Timing:
    """Run ``function`` ``warmup`` times, then ``repeat`` times timed."""
    if repeat < 1:
        raise ValueError(f"repeat must be >= 1; got {repeat}")
    for _ in range(warmup):
        function()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append((time.perf_counter() - start) * 1e3)
    return Timing(name=name, median_ms=statistics.median(times), min_ms=min(times), max_ms=max(times), runs=repeat)


@contextlib.contextmanager
def threads(count: int | None) -> Iterator[None]:
    """Limit OpenCV and the BLAS/OpenMP pools to ``count`` threads (None: leave the defaults)."""
    import cv2

    if count is None:
        yield
        return
    previous = cv2.getNumThreads()
    cv2.setNumThreads(count)
    try:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:  # the [bench] extra brings it; without it only OpenCV is pinned
            yield
        else:
            with threadpool_limits(count):
                yield
    finally:
        cv2.setNumThreads(previous)


def machine() -> str:
    """One line naming the machine: CPU model, cores, Python and library versions."""
    import cv2
    import numpy as np

    model = platform.processor() or "unknown CPU"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return (
        f"{model}, nproc={os.cpu_count()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, OpenCV {cv2.__version__}"
    )


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub markdown table; floats get three significant digits."""

    def cell(value: object) -> str:
        if isinstance(value, float):
            return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
        return str(value)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def record(name: str, body: str, *, path: Path = RESULTS) -> None:
    """Replace the section ``name`` of RESULTS.md (or append it) with ``body``, dated."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    section = f"<!-- {name}:start -->\n## {name}\n\n_{stamp}; {machine()}_\n\n{body.strip()}\n<!-- {name}:end -->"
    text = path.read_text() if path.is_file() else "# Benchmark results\n\nLatest output of `make bench` (`python -m benchmarks`).\n"
    pattern = re.compile(rf"<!-- {re.escape(name)}:start -->.*?<!-- {re.escape(name)}:end -->", re.S)
    text = pattern.sub(lambda _: section, text) if pattern.search(text) else text.rstrip() + "\n\n" + section + "\n"
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
