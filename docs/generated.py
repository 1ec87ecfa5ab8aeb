"""What the doc generators share: a generated block rewritten between its two markers, and the
doc written, or (``--check``) compared with what is there."""

from __future__ import annotations

from pathlib import Path


def replace_between(text: str, begin: str, end: str, body: str) -> str:
    """``text`` with what lies between the markers ``begin`` and ``end`` replaced by ``body``
    (a ``ValueError`` naming a missing marker)."""
    for marker in (begin, end):
        if marker not in text:
            raise ValueError(f"no {marker} marker")
    start, stop = text.index(begin) + len(begin), text.index(end)
    return text[:start] + "\n" + body + text[stop:]


def write_or_check(doc: Path, new: str, check: bool) -> int:
    """Write ``new`` to ``doc``, or with ``check`` only compare: 0 when it is already there,
    1 when the doc is stale."""
    if check:
        return 0 if doc.read_text(encoding="utf-8") == new else 1
    doc.write_text(new, encoding="utf-8")
    return 0
