"""``python -m inkface``: the ``inkface`` command."""

from inkface.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
