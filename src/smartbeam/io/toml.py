"""A small TOML writer for smartbeam's configuration files (tables, arrays of tables,
scalars and arrays of scalars; the stdlib only reads TOML)."""

from __future__ import annotations

import math
import re

__all__ = ["dumps"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    """A key as TOML writes it: bare, or quoted (a dotted path such as "piezo.d31")."""
    return k if _BARE.match(k) else _value(str(k))


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v != 0 and (abs(v) >= 1e6 or abs(v) < 1e-4):
            mant, exp = f"{v:.16e}".split("e")
            mant = repr(float(mant)).rstrip("0").rstrip(".") if "." in repr(float(mant)) else mant
            s = f"{mant}e{int(exp)}"
            return s if float(s) == v else repr(v)
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v) -> bool:
    return isinstance(v, list | tuple) and len(v) > 0 and all(isinstance(x, dict) for x in v)


def _table(lines: list[str], name: str, d: dict, comments: dict) -> None:
    scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and not _is_table_array(v)}
    subs = {k: v for k, v in d.items() if k not in scalars}
    if name and (scalars or not subs):
        lines.append(f"[{name}]")
    for k, v in scalars.items():
        if v is None:
            continue
        note = comments.get(f"{name}.{k}" if name else k)
        lines.append(f"{_key(k)} = {_value(v)}" + (f"  # {note}" if note else ""))
    if name and (scalars or not subs):
        lines.append("")
    for k, v in subs.items():
        full = f"{name}.{_key(k)}" if name else _key(k)
        if isinstance(v, dict):
            _table(lines, full, v, comments)
        else:
            for item in v:
                lines.append(f"[[{full}]]")
                for kk, vv in item.items():
                    lines.append(f"{_key(kk)} = {_value(vv)}")
                lines.append("")


def dumps(data: dict, comments: dict | None = None, header: str = "") -> str:
    """TOML text of a nested dict; ``comments`` maps dotted keys to end-of-line notes.

    Examples
    --------
    >>> print(dumps({"beam": {"length": 1.0, "theory": "timoshenko"}}), end="")
    [beam]
    length = 1.0
    theory = "timoshenko"
    >>> print(dumps({"physical": {"piezo.d31": 0.2}}), end="")
    [physical]
    "piezo.d31" = 0.2
    """
    lines = [f"# {ln}" if ln else "#" for ln in header.splitlines()]
    if lines:
        lines.append("")
    _table(lines, "", data, comments or {})
    return "\n".join(lines).rstrip("\n") + "\n"
