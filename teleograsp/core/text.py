"""Text from files and the network, made safe to print: control characters (terminal escape
sequences, bidi overrides, line breaks) and lone surrogates become visible escapes."""

from __future__ import annotations

import unicodedata

_UNSAFE = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})


def printable(value: object, max_len: int = 200) -> str:
    """``str(value)`` with every unsafe character escaped (``\\x1b``, ``\\u202e``,
    ``\\udcff``) and cut to ``max_len`` characters (``...`` marks a cut)."""
    s = value if isinstance(value, str) else str(value)
    out: list[str] = []
    n = 0
    for ch in s:
        if unicodedata.category(ch) in _UNSAFE:
            code = ord(ch)
            piece = f"\\x{code:02x}" if code < 0x100 else (
                f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}")
        else:
            piece = ch
        out.append(piece)
        n += len(piece)
        if n > max_len:
            return "".join(out)[:max_len] + "..."
    return "".join(out)
