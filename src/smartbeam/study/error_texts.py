"""How a study's failures are shown (one rule for summary.json, the report, the CLI, repr)."""

from __future__ import annotations

from ..errors import Failure

__all__ = ["error_texts"]

#: errors of these phases are reported by their message alone (the key names the analysis)
_MESSAGE_ONLY = ("robust_stability.", "robust_performance.")


def error_texts(errors) -> dict[str, str]:
    """The text of each entry of :attr:`StudyResult.errors`, as ``summary.json``, the report
    and the command line show it: ``"Kind: message"`` for a failed design, the message alone
    for a failed robust-stability or robust-performance analysis."""
    return {k: v.message if isinstance(v, Failure) and k.startswith(_MESSAGE_ONLY) else str(v)
            for k, v in errors.items()}
