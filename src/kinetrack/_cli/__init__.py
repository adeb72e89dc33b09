"""The ``kinetrack`` command line: a thin layer that parses options into the library's
configuration objects and calls the public API."""

from kinetrack._cli._app import app, main

__all__ = ["app", "main"]
