"""Short, readable summaries of result objects for ``repr``, ``print`` and notebooks.

A result class inherits :class:`SummaryRepr` and implements ``_summary()``, which returns a
:class:`Summary`: a title, a few wrapped sentences and ``label: value`` rows. The text form
has at most :data:`MAX_LINES` lines and never shows array contents (an array is shown by its
shape and peak). Building a summary must be cheap: fields are read with :func:`peek`, which
does not trigger lazily built attributes, and any failure falls back to a one-line repr.

Only the standard library and numpy are used here, so a repr never imports python-control
or matplotlib.
"""

from __future__ import annotations

import html
import inspect
import math
import textwrap
import types

import numpy as np

__all__ = ["MAX_LINES", "NOT_BUILT", "Summary", "SummaryRepr", "num", "array_text",
           "system_text", "order_of", "peek", "percent", "first_line", "structure_text",
           "notes_rows"]

#: the text summary never has more lines than this
MAX_LINES = 20
#: line width of the wrapped sentences
WIDTH = 92
#: labels are aligned up to this width (longer ones push their value right)
LABEL_WIDTH = 18
#: what :func:`peek` returns for a lazily built attribute that is not built yet
NOT_BUILT = object()


def num(x, digits: int = 4) -> str:
    """A number with ``digits`` significant digits; "inf", "nan", "None", "True" as such."""
    if x is None or isinstance(x, bool | np.bool_):
        return str(None if x is None else bool(x))
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.{digits}g}"


def percent(x, digits: int = 4) -> str:
    """``x`` (a fraction) as a percentage, e.g. ``3.127 -> "312.7 %"``."""
    return f"{num(100.0 * float(x), digits)} %" if x is not None else "None"


def first_line(text, width: int = 70) -> str:
    """The first line of ``text``, shortened to ``width`` characters."""
    s = str(text).strip().splitlines()[0] if str(text).strip() else ""
    return s if len(s) <= width else s[:width - 3] + "..."


def _shape(a) -> str:
    return "array(" + ", ".join(str(n) for n in a.shape) + ("," if a.ndim == 1 else "") + ")"


def _nonfinite(vals) -> list[str]:
    """``["197 NaN", "3 inf"]``: the counts of each kind of non-finite value."""
    counts = (("NaN", np.isnan(vals)), ("inf", np.isposinf(vals)), ("-inf", np.isneginf(vals)))
    return [f"{int(m.sum())} {name}" for name, m in counts if m.any()]


def array_text(a, at=None, unit: str = "", at_unit: str = "rad/s", mode: str = "abs") -> str:
    """``array(412,) peak 0.3196 at 1234 rad/s``: shape and peak, never the contents.

    Parameters
    ----------
    a : array_like or None
    at : ndarray, optional
        Abscissa of the same length as ``a`` (frequencies, times): where the peak is.
    unit : str
        Unit of the values.
    at_unit : str
        Unit of ``at``.
    mode : {"abs", "max", "range", "count"}
        Peak of ``|a|``, maximum of ``a``, ``min .. max`` of ``a``, or the number of True.
    """
    if a is None:
        return "None"
    if a is NOT_BUILT:
        return "not built"
    try:
        arr = np.asarray(a)
    except Exception:           # noqa: BLE001 -- a repr must not raise
        return type(a).__name__
    head = _shape(arr)
    if arr.size == 0 or arr.dtype.kind not in "biufc":
        return head
    u = f" {unit}" if unit else ""
    if mode == "count" or arr.dtype.kind == "b":
        return f"{head} {int(np.count_nonzero(arr))} True"
    vals = np.abs(arr) if (mode == "abs" or arr.dtype.kind == "c") else arr.real
    finite = np.isfinite(vals)
    if not finite.any():
        kinds = _nonfinite(vals)
        return f"{head} all {kinds[0].split()[1]}" if len(kinds) == 1 else \
            f"{head} no finite value ({', '.join(kinds)})"
    extra = f" ({', '.join(_nonfinite(vals))})" if not finite.all() else ""
    if mode == "range":
        return f"{head} {num(vals[finite].min())} .. {num(vals[finite].max())}{u}{extra}"
    flat = np.where(finite, vals, -np.inf).ravel()
    k = int(np.argmax(flat))
    word = "peak" if mode == "abs" else "max"
    out = f"{head} {word} {num(flat[k])}{u}"
    if at is not None:
        try:
            x = np.asarray(at).ravel()
            if arr.shape[0] == x.size:
                out += f" at {num(x[np.unravel_index(k, arr.shape)[0]])} {at_unit}"
        except Exception:       # noqa: BLE001
            pass
    return out + extra


def peek(obj, name: str):
    """``obj.name`` if it is already held, :data:`NOT_BUILT` if computing it would be needed.

    A plain (dataclass or slot) attribute is read; a property or cached property is read only
    when its value is cached in the instance (``name``, ``_name`` or a ``_cache`` dict). Never
    raises: a failing read returns :data:`NOT_BUILT`.
    """
    d = getattr(obj, "__dict__", None) or {}
    if name in d:
        return d[name]
    try:
        attr = inspect.getattr_static(type(obj), name)
    except AttributeError:
        attr = None
    lazy = attr is not None and hasattr(attr, "__get__") and not isinstance(
        attr, types.MemberDescriptorType | types.FunctionType | staticmethod | classmethod)
    if lazy:
        for key in ("_" + name, "_" + name + "_cache"):
            if d.get(key) is not None:
                return d[key]
        cache = d.get("_cache")
        if isinstance(cache, dict) and cache.get(name) is not None:
            return cache[name]
        return NOT_BUILT
    try:
        return getattr(obj, name)
    except Exception:           # noqa: BLE001
        return NOT_BUILT


def peek_system(obj, name: str):
    """Like :func:`peek`, but a lazily built system that is not built yet gives its recipe
    (the arrays and names it will be built from, held as ``_<name>_recipe``), so that its
    sizes can be shown without building it."""
    held = peek(obj, name)
    if held is NOT_BUILT:
        recipe = (getattr(obj, "__dict__", None) or {}).get(f"_{name}_recipe")
        if recipe is not None:
            return recipe
    return held


def system_text(sys) -> str:
    """``StateSpace: 4 states, 2 inputs, 2 outputs`` from the sizes it already holds."""
    if sys is None:
        return "None"
    if sys is NOT_BUILT:
        return "not built"
    try:
        if isinstance(sys, tuple) and len(sys) == 4:
            n, m, p = (np.shape(sys[0])[0], np.shape(sys[1])[1], np.shape(sys[2])[0])
            name = "state-space arrays"
        else:
            # a recipe (arrays of a StateSpace built on first access) reads as what it becomes
            name = ("StateSpace (not built yet)" if hasattr(sys, "statespace")
                    else type(sys).__name__)
            n = getattr(sys, "nstates", None)
            if n is None:
                n = np.shape(sys.A)[0]
            m, p = sys.ninputs, sys.noutputs
        return f"{name}: {n} states, {m} inputs, {p} outputs"
    except Exception:           # noqa: BLE001
        return type(sys).__name__


def order_of(sys):
    """Number of states of a held system, or None."""
    try:
        if sys is None or sys is NOT_BUILT:
            return None
        n = getattr(sys, "nstates", None)
        return int(n if n is not None else np.shape(sys[0] if isinstance(sys, tuple)
                                                   else sys.A)[0])
    except Exception:           # noqa: BLE001
        return None


class Summary:
    """A title, wrapped sentences and ``label: value`` rows, as text or an HTML table."""

    def __init__(self, title: str):
        self.title = title
        self.sentences: list[str] = []
        self.rows: list[tuple[str, str]] = []

    def text(self, sentence: str) -> Summary:
        """Add a paragraph (wrapped to :data:`WIDTH` columns)."""
        self.sentences.append(sentence)
        return self

    def row(self, label: str, value) -> Summary:
        """Add one ``label: value`` row."""
        self.rows.append((label, str(value)))
        return self

    def lines(self) -> list[str]:
        """The text form, at most :data:`MAX_LINES` lines."""
        out = textwrap.wrap(self.title, WIDTH, subsequent_indent="  ") or [""]
        for s in self.sentences:
            out += textwrap.wrap(s, WIDTH, initial_indent="  ", subsequent_indent="  ")
        width = min(max((len(k) for k, _ in self.rows), default=0), LABEL_WIDTH)
        for k, v in self.rows:
            out += textwrap.wrap(f"{k + ':':<{width + 1}} {v}", WIDTH, initial_indent="  ",
                                 subsequent_indent="  " + " " * (width + 2))
        if len(out) > MAX_LINES:
            n = len(out) - MAX_LINES + 1
            out = out[:MAX_LINES - 1] + [f"  ... ({n} more lines)"]
        return out

    def render(self) -> str:
        return "\n".join(self.lines())

    def html(self) -> str:
        """A small HTML table with the same content."""
        e = html.escape
        parts = [f"<div><strong>{e(self.title)}</strong>"]
        parts += [f"<p>{e(s)}</p>" for s in self.sentences]
        if self.rows:
            parts.append("<table>")
            parts += [f"<tr><th style='text-align:left'>{e(k)}</th><td style='text-align:left'>"
                      f"{e(v)}</td></tr>" for k, v in self.rows]
            parts.append("</table>")
        parts.append("</div>")
        return "".join(parts)


class SummaryRepr:
    """Mixin: ``__repr__`` / ``__str__`` / ``_repr_html_`` from ``self._summary()``.

    Dataclasses using it need ``repr=False`` (otherwise the generated ``__repr__``, defined
    on the subclass, wins).
    """

    __slots__ = ()

    def _summary(self) -> Summary:  # pragma: no cover - every subclass overrides it
        raise NotImplementedError

    def _safe_summary(self) -> Summary:
        try:
            return self._summary()
        except Exception as exc:    # noqa: BLE001 -- a repr must never raise
            return Summary(f"{type(self).__name__} (summary unavailable: "
                           f"{type(exc).__name__}: {first_line(exc)})")

    def __repr__(self) -> str:
        return self._safe_summary().render()

    __str__ = __repr__

    def _repr_html_(self) -> str:
        return self._safe_summary().html()


def structure_text(structure) -> str:
    """``RealRepeated(2), ComplexFull(2x2)``; counts per kind beyond four blocks."""
    try:
        blocks = list(structure.blocks)
    except Exception:           # noqa: BLE001
        return type(structure).__name__
    def one(b):
        if hasattr(b, "rows"):
            return f"{type(b).__name__}({b.rows}x{b.cols})"
        return f"{type(b).__name__}({getattr(b, 'n', '?')})"
    if len(blocks) <= 4:
        return ", ".join(one(b) for b in blocks) or "no blocks"
    kinds: dict[str, int] = {}
    for b in blocks:
        kinds[type(b).__name__] = kinds.get(type(b).__name__, 0) + 1
    return f"{len(blocks)} blocks: " + ", ".join(f"{n} {k}" for k, n in kinds.items())


def notes_rows(summary: Summary, notes, limit: int = 2) -> None:
    """A ``notes`` row (count) and the first lines of up to ``limit`` warnings."""
    try:
        notes = tuple(notes or ())
    except TypeError:
        return
    if not notes:
        return
    warn = [n for n in notes if str(n).startswith("WARNING")]
    summary.row("notes", f"{len(notes)} ({len(warn)} warnings; see .notes)" if warn
                else f"{len(notes)} (see .notes)")
    for n in warn[:limit]:
        summary.row("warning", first_line(str(n)[len("WARNING: "):], 80))
