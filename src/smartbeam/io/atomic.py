"""Files that appear whole or not at all: write to a temporary sibling, then rename."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ..errors import ConfigError

__all__ = ["atomic_path", "atomic_write", "check_parent"]


@contextmanager
def atomic_path(path):
    """Yield a temporary sibling path of ``path``; on success it replaces ``path``
    (``os.replace``), on any exception it is removed. Readers see the old file or the whole
    new one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write(path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through :func:`atomic_path` (flushed to disk first)."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(raw)
        f.flush()
        os.fsync(f.fileno())
    return Path(path)


def check_parent(p: Path, field: str = "-o") -> None:
    """The folder that will hold ``p`` exists, is a folder and is writable (else a
    ConfigError naming ``field``)."""
    parent = Path(os.path.abspath(p)).parent
    ancestor = next((a for a in (parent, *parent.parents) if a.exists()), None)
    if ancestor is not None and not ancestor.is_dir():
        raise ConfigError(field, str(p), f"{ancestor} is a file, not a folder")
    if not parent.is_dir():
        raise ConfigError(field, str(p), f"its parent folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(field, str(p), f"cannot write in {parent}")
