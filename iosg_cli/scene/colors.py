"""Colour names and parsing (GTI's palette first)."""

from __future__ import annotations

from iosg_cli.scene.quote import quote

# GTI palette (RGB 0-255): block is the grey obstacle colour.
PALETTE: dict[str, tuple[int, int, int]] = {
    "block": (184, 179, 168),
    "red": (255, 0, 0),
    "orange": (255, 127, 0),
    "yellow": (255, 255, 0),
    "green": (0, 255, 0),
    "blue": (0, 0, 255),
    "indigo": (38, 0, 51),
    "violet": (148, 0, 211),
    "grey": (128, 128, 128),
    "gray": (128, 128, 128),
    "white": (240, 240, 240),
    "black": (20, 20, 20),
    "brown": (139, 90, 43),
    "pink": (255, 150, 200),
    "cyan": (0, 220, 220),
}

# the eight block colours of the project's object set
BLOCK_COLORS = ("block", "red", "orange", "yellow", "green", "blue", "indigo", "violet")


def parse_color(value) -> tuple[float, float, float]:
    """A colour name, '#rrggbb', [r, g, b] in 0-255 or [r, g, b] in 0-1 -> floats in 0-1.

    Raises ValueError with the accepted forms.
    """
    accepted = (f"a name ({', '.join(sorted(PALETTE))}), '#rrggbb', "
                "[r, g, b] with 0-255 integers or [r, g, b] with 0-1 floats")
    if isinstance(value, str):
        text = value.strip().lower()
        if text in PALETTE:
            return tuple(c / 255.0 for c in PALETTE[text])  # type: ignore[return-value]
        if len(text) == 7 and text[0] == "#" and all(c in "0123456789abcdef" for c in text[1:]):
            return tuple(int(text[k:k + 2], 16) / 255.0 for k in (1, 3, 5))  # type: ignore[return-value]
        raise ValueError(f"unknown colour {quote(value)}; use {accepted}")
    if isinstance(value, (list, tuple)) and len(value) == 3 and all(
            isinstance(c, (int, float)) and not isinstance(c, bool) for c in value):
        if any(c != c for c in value) or any(c < 0 for c in value) or any(c > 255 for c in value):   # c != c: NaN
            raise ValueError(f"colour {quote(list(value))} has a component outside 0-255; use {accepted}")
        if all(isinstance(c, int) for c in value) and any(c > 1 for c in value):
            return tuple(c / 255.0 for c in value)  # type: ignore[return-value]
        if any(c > 1 for c in value):
            return tuple(c / 255.0 for c in value)  # type: ignore[return-value]
        return tuple(float(c) for c in value)  # type: ignore[return-value]
    raise ValueError(f"bad colour {quote(value)}; use {accepted}")
