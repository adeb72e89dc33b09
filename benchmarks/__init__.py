"""Kinetrack's benchmarks: ``python -m benchmarks [NAME ...]`` (``make bench`` runs them all).

Each module has ``run() -> str`` returning a markdown section; the runner prints it and stores
it in ``benchmarks/RESULTS.md`` with the date and the machine.
"""
