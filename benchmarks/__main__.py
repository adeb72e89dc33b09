"""Run benchmarks and record their output: ``python -m benchmarks [NAME ...]``."""

from __future__ import annotations

import importlib
import sys

from benchmarks._harness import record

ALL = ("synth", "flow", "homography", "essential", "tracking", "meanshift", "detection", "mapping", "pipeline", "working", "devset", "live")


def main(argv: list[str]) -> int:
    names = argv or list(ALL)
    unknown = sorted(set(names) - set(ALL))
    if unknown:
        print(f"unknown benchmark(s) {', '.join(unknown)}; choose from {', '.join(ALL)}", file=sys.stderr)
        return 2
    for name in names:
        module = importlib.import_module(f"benchmarks.{name}")
        body = module.run()
        print(f"## {name}\n\n{body}\n")
        record(name, body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
