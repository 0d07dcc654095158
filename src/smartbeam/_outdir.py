"""An output folder that appears whole or not at all.

:func:`atomic_outdir` hands out a hidden temporary sibling folder; when the block finishes
it is renamed to the target, so an interrupted run (Ctrl-C, an error) leaves neither a
partial OUTDIR nor the temporary folder behind. An existing OUTDIR is replaced only with
``force=True`` (the old one is moved aside first and deleted after the rename). The default
target is a new ``smartbeam-run-<timestamp>`` folder in the working directory, with a
``-2``, ``-3``, ... suffix when that name is taken (also by a run finishing at the same time).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import os
import shutil
import tempfile
from pathlib import Path

from .errors import ConfigError
from .io.atomic import check_parent

__all__ = ["atomic_outdir", "default_outdir", "check_outdir", "MAX_SUFFIX"]

MAX_SUFFIX = 1000


def default_outdir(parent=".", now=None) -> Path:
    """``<parent>/smartbeam-run-YYYYmmdd-HHMMSS`` (not created; see :func:`atomic_outdir`).

    Examples
    --------
    >>> import datetime
    >>> default_outdir("/tmp", datetime.datetime(2024, 7, 24, 9, 5, 0)).name
    'smartbeam-run-20240724-090500'
    """
    now = now or _dt.datetime.now()
    return Path(parent) / f"smartbeam-run-{now:%Y%m%d-%H%M%S}"


def check_outdir(path, force: bool = False) -> Path:
    """Fail early (before any work) when ``path`` exists and ``force`` is not set."""
    p = Path(path)
    if p.exists() and not force:
        raise ConfigError("-o", str(p), "already exists; use --force to replace it, or choose "
                          "another folder")
    if p.exists() and not p.is_dir():
        raise ConfigError("-o", str(p), "exists and is not a folder")
    check_parent(p)
    return p


def make_temporary(prefix: str, parent: Path, field: str = "-o", shown=None) -> Path:
    """A new private folder in ``parent`` (``tempfile.mkdtemp``), or a ConfigError naming
    ``field`` (and the path ``shown``) when the file system refuses it."""
    try:
        return Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    except OSError as e:
        raise ConfigError(field, str(shown or parent),
                          f"cannot create a folder in {parent}: {e.strerror or e}") from None


def _rename_noreplace(src: Path, dst: Path) -> bool:
    """Rename src -> dst unless dst exists; False when it does (also for an empty dst)."""
    if dst.exists() or dst.is_symlink():
        return False
    try:
        os.rename(src, dst)
    except OSError as e:
        if e.errno in (errno.EEXIST, errno.ENOTEMPTY):
            return False
        raise
    return True


def _suffixed(target: Path):
    yield target
    for i in range(2, MAX_SUFFIX + 1):
        yield target.with_name(f"{target.name}-{i}")


def _finish(tmp: Path, target: Path, force: bool, unique: bool) -> Path:
    if unique:
        for cand in _suffixed(target):
            if _rename_noreplace(tmp, cand):
                return cand
        raise ConfigError("-o", str(target), f"{MAX_SUFFIX} folders of that name exist")
    if _rename_noreplace(tmp, target):
        return target
    if not force:
        raise ConfigError("-o", str(target), "appeared while the study ran; the results are "
                          "not written (use --force to replace it)")
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
    os.rename(target, old / "x")            # move the old folder aside (same filesystem)
    try:
        os.rename(tmp, target)
    except BaseException:
        os.rename(old / "x", target)        # put the old one back
        raise
    finally:
        shutil.rmtree(old, ignore_errors=True)
    return target


@contextlib.contextmanager
def atomic_outdir(target=None, force: bool = False):
    """Context manager: yields a temporary folder that becomes ``target`` on success.

    Parameters
    ----------
    target : path, optional
        The output folder; default :func:`default_outdir` (made unique with a suffix).
    force : bool
        Replace an existing ``target``.

    Yields
    ------
    _Outdir
        ``.tmp`` (write here) and, after the block, ``.path`` (the final folder).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_outdir(base / "out") as out:
    ...     _ = (out.tmp / "a.txt").write_text("hi")
    >>> sorted(p.name for p in base.iterdir()), (base / "out" / "a.txt").read_text()
    (['out'], 'hi')
    """
    unique = target is None
    target = default_outdir() if unique else Path(target)
    if not unique:
        check_outdir(target, force)
    parent = target.resolve().parent
    tmp = make_temporary(f".{target.name}.partial-", parent, shown=target)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o777 & ~mask)                # mkdtemp makes it private (0700)
    out = _Outdir(tmp)
    try:
        yield out
        out.path = _finish(tmp, target.resolve().parent / target.name, force, unique)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class _Outdir:
    def __init__(self, tmp: Path):
        self.tmp = tmp
        self.path: Path | None = None
