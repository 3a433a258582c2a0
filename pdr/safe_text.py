r"""Names shown safely: control characters in a file, level or trace name written as escapes.

A name read from a user's files (a file or folder name, a floor plan's level, a recording's
device) may hold terminal escape codes (``ESC [ 2 J``), a carriage return that overwrites the
line, newlines that forge a second message, or the Unicode controls that reorder text. Every
terminal message and the study's Markdown show such characters as Python-style escapes
(``\x1b``, ``\r``, ``\n``, ``\u202e``): readable, never acted on. A bottom module (standard
library only).
"""

from __future__ import annotations

import re

__all__ = ["printable"]

# C0 and C1 controls, DEL, the line and paragraph separators, and the bidirectional controls
_CONTROLS = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u200e\u200f\u202a-\u202e\u2066-\u2069\ufeff]")
_CONTROLS_BUT_NEWLINE = re.compile("[\x00-\x09\x0b-\x1f\x7f-\x9f\u2028\u2029\u200e\u200f\u202a-\u202e\u2066-\u2069\ufeff]")
_SHORT = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def _escape(m: re.Match) -> str:
    c = m.group(0)
    if c in _SHORT:
        return _SHORT[c]
    o = ord(c)
    return f"\\x{o:02x}" if o <= 0xFF else f"\\u{o:04x}"


def printable(text: object, newlines: bool = True) -> str:
    r"""``text`` with every control character written as an escape (``newlines=False``: keep ``\n``).

    A backslash is kept as it is, so a name that already reads ``\x1b`` and one that held ESC
    look the same: this is for showing, not for reading back.

    Examples
    --------
    >>> printable("level \x1b[2J1\r\nx")
    'level \\x1b[2J1\\r\\nx'
    >>> printable("a\nb", newlines=False)
    'a\nb'
    >>> printable("caf\u00e9 \u202eevil")
    'café \\u202eevil'
    """
    s = str(text)
    return (_CONTROLS if newlines else _CONTROLS_BUT_NEWLINE).sub(_escape, s)
