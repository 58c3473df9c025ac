"""Short, bounded quotes of user values for error messages.

``quote(value)`` is ``repr(value)`` cut to about 80 characters with "...". It
never builds the whole repr, so a value that YAML aliases blew up to millions
of items (or one that contains itself) is quoted as fast as a small one.
"""

from __future__ import annotations

from typing import Any, Iterator

QUOTE_LIMIT = 80


class _Text(str):
    """Punctuation of a container's repr (already text, not a value)."""


def _scalar(value: Any, limit: int) -> str:
    if isinstance(value, str):
        return repr(value[:limit + 1])       # longer than the limit: ``quote`` cuts it and adds "..."
    if isinstance(value, bool) or value is None:
        return repr(value)
    if isinstance(value, int):
        return repr(value) if value.bit_length() < 256 else f"<integer of {value.bit_length()} bits>"
    if isinstance(value, (bytes, bytearray)):
        return repr(bytes(value[:limit + 1]))
    try:
        return repr(value)[:limit + 1]
    except Exception:  # a foreign object whose repr fails
        return f"<{type(value).__name__}>"


def _items(open_: str, values, close: str, pairs: bool = False) -> Iterator[Any]:
    yield _Text(open_)
    for k, item in enumerate(values):
        if k:
            yield _Text(", ")
        if pairs:
            yield item[0]
            yield _Text(": ")
            yield item[1]
        else:
            yield item
    yield _Text(close)


def _children(value: Any) -> Iterator[Any] | None:
    if isinstance(value, dict):
        return _items("{", value.items(), "}", pairs=True)
    if isinstance(value, list):
        return _items("[", value, "]")
    if isinstance(value, tuple):
        return _items("(", value, ")")
    if isinstance(value, (set, frozenset)):
        return _items("{", value, "}")
    return None


def _pieces(value: Any, limit: int) -> Iterator[str]:
    """The repr of ``value`` piece by piece, walked lazily with an explicit stack (no recursion)."""
    stack: list[Iterator[Any]] = [iter([value])]
    while stack:
        item = next(stack[-1], _END)
        if item is _END:
            stack.pop()
        elif isinstance(item, _Text):
            yield item
        else:
            children = _children(item)
            if children is None:
                yield _scalar(item, limit)
            else:
                stack.append(children)


_END = object()


def quote(value: Any, limit: int = QUOTE_LIMIT) -> str:
    """``repr(value)``, cut to about ``limit`` characters with '...' (bounded work for any value)."""
    out, size = [], 0
    for piece in _pieces(value, limit):
        out.append(piece)
        size += len(piece)
        if size > limit:
            return "".join(out)[:limit] + "..."
    return "".join(out)
