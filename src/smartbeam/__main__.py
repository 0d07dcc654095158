"""``python -m smartbeam``: the same command line as ``smartbeam``."""

from .cli import main

if __name__ == "__main__":  # pragma: no cover - exercised by the CLI tests in a subprocess
    raise SystemExit(main())
