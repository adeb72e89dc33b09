"""``python -m kinetrack``: the same as the ``kinetrack`` command."""

from kinetrack._cli import main

if __name__ == "__main__":
    main()
