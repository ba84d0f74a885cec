"""``comma_items``: a comma-separated list read strictly (an empty item refused, not skipped).

``anny:gender=1,,age=0.8`` or ``--methods surface,,cubic`` used to drop the empty item
silently; a doubled or trailing comma is usually a value the user meant to type and did not,
so it is refused naming the item's position.
"""

from __future__ import annotations

from ._arrays import short
from .errors import InputError

__all__ = ["comma_items"]


def comma_items(text: str, what: str) -> list[str]:
    """The stripped items of ``text`` split at commas; ``""`` → ``[]``. Raises
    :class:`InputError` naming ``what``, the text and the empty item's position (1-based)
    when any item is empty or blank."""
    if not text.strip():
        return []
    items = [s.strip() for s in text.split(",")]
    for i, item in enumerate(items):
        if not item:
            raise InputError(
                f"{what} {short(text)}: item {i + 1} of {len(items)} is empty "
                "(a doubled or stray comma); remove it or give its value"
            )
    return items
