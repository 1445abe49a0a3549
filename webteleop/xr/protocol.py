"""The JSON protocol between the WebXR page and :class:`~webteleop.xr.bridge.XRBridge`.

Every client message is one JSON object in a websocket text frame with a ``type`` and only the
fields listed in :data:`CLIENT_SCHEMA` (see ``docs/webxr.md``). Units: metres, radians, seconds;
orientations are unit quaternions ``wxyz`` in the world (robot base) frame. :func:`parse`
rejects anything else with an :class:`~teleograsp.core.errors.InvalidInputError` naming what
was wrong; the bridge logs it, answers ``{"type": "error"}`` and goes on serving.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Callable

from teleograsp.core.errors import InvalidInputError

PROTOCOL_VERSION = 1
MAX_MESSAGE_BYTES = 8192
"""The largest client message the bridge accepts (bytes of UTF-8 JSON)."""

ACTIONS: tuple[str, ...] = ("initialize", "search", "execute", "back", "move", "simulate_all",
                            "record_waypoint", "clear_waypoints", "stop")
FOLLOW_MODES: tuple[str, ...] = ("position", "pose")

Check = Callable[[Any, str], Any]


def _number(v: Any, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InvalidInputError(f"{what} must be a finite number, got {_short(v)}")
    try:
        f = float(v)
    except OverflowError:  # an integer beyond a float's range
        raise InvalidInputError(f"{what} must be a finite number, got an integer of "
                                f"{len(str(abs(v)))} digits") from None
    if not math.isfinite(f):
        raise InvalidInputError(f"{what} must be a finite number, got {v!r}")
    return f


def _short(v: Any) -> str:
    try:
        text = repr(v)
    except Exception:  # noqa: BLE001 - any object; this only builds a message
        text = f"a {type(v).__name__}"
    return text if len(text) <= 80 else text[:77] + "..."


def _vector(n: int) -> Check:
    def check(v: Any, what: str) -> list[float]:
        if not isinstance(v, list) or len(v) != n:
            raise InvalidInputError(f"{what} must be a list of {n} numbers, got {_short(v)}")
        return [_number(x, f"{what}[{i}]") for i, x in enumerate(v)]
    return check


def _quaternion(v: Any, what: str) -> list[float]:
    q = _vector(4)(v, what)
    norm = math.sqrt(sum(x * x for x in q))
    if not 0.5 < norm < 1.5:
        raise InvalidInputError(f"{what} must be a unit quaternion wxyz, got norm {norm:.3g}")
    return [x / norm for x in q]


def _boolean(v: Any, what: str) -> bool:
    if not isinstance(v, bool):
        raise InvalidInputError(f"{what} must be true or false, got {v!r}")
    return v


def _text(max_len: int) -> Check:
    def check(v: Any, what: str) -> str:
        if not isinstance(v, str) or len(v) > max_len:
            raise InvalidInputError(f"{what} must be a string of at most {max_len} characters")
        try:
            v.encode("utf-8")
        except UnicodeEncodeError:  # a lone surrogate (JSON "\ud800")
            raise InvalidInputError(f"{what} must be valid Unicode text (it holds a lone "
                                    "surrogate)") from None
        return v
    return check


def _choice(options: tuple[str, ...]) -> Check:
    def check(v: Any, what: str) -> str:
        if not isinstance(v, str) or v not in options:
            raise InvalidInputError(f"{what} must be one of {list(options)}, got {_short(v)}")
        return str(v)
    return check


def _sequence(v: Any, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**53:
        raise InvalidInputError(f"{what} must be a non-negative integer, got {_short(v)}")
    return int(v)


def _index_or_null(v: Any, what: str) -> int | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 10_000:
        raise InvalidInputError(f"{what} must be an object index or null, got {_short(v)}")
    return int(v)


# type -> {field: (check, required)}
CLIENT_SCHEMA: dict[str, dict[str, tuple[Check, bool]]] = {
    "hello": {"client": (_text(64), False), "token": (_text(256), False),
              "protocol": (_sequence, False)},
    "auth": {"token": (_text(256), True)},
    "take_control": {},
    "release_control": {},
    "pose": {"seq": (_sequence, True), "position": (_vector(3), True),
             "wxyz": (_quaternion, True)},
    "gripper": {"closed": (_boolean, True)},
    "live": {"on": (_boolean, True)},
    "follow_mode": {"mode": (_choice(FOLLOW_MODES), True)},
    "action": {"name": (_choice(ACTIONS), True)},
    "select": {"index": (_index_or_null, True)},
    "save": {"label": (_text(80), True)},
    "ping": {"t": (_number, True)},
}
GATED: frozenset[str] = frozenset({"pose", "gripper", "live", "follow_mode", "action", "select",
                                   "save"})
"""Message types that need control (``action`` ``stop`` is the exception: anyone may stop)."""


@dataclass(frozen=True)
class ClientMessage:
    """A checked client message: its ``type`` and its converted fields."""

    type: str
    fields: dict[str, Any]

    def get(self, name: str, default: Any = None) -> Any:
        return self.fields.get(name, default)


def parse(raw: str | bytes, max_bytes: int = MAX_MESSAGE_BYTES) -> ClientMessage:
    """Check one websocket frame against :data:`CLIENT_SCHEMA`.

    Raises:
        InvalidInputError: binary frame, oversized, not JSON, not an object, unknown ``type``,
            unknown, missing or ill-typed field.
    """
    if isinstance(raw, (bytes, bytearray, memoryview)):
        raise InvalidInputError("binary frames are not accepted from clients (send JSON text)")
    size = len(raw.encode("utf-8", "replace"))
    if size > max_bytes:
        raise InvalidInputError(f"message of {size} bytes exceeds the limit of {max_bytes}")
    try:
        obj = json.loads(raw, parse_constant=_reject_constant)
    except (json.JSONDecodeError, RecursionError) as e:
        raise InvalidInputError(f"message is not valid JSON: {e}") from None
    except ValueError as e:  # e.g. an integer literal past Python's digit limit
        raise InvalidInputError(f"message is not usable JSON: {str(e)[:120]}") from None
    if not isinstance(obj, dict):
        raise InvalidInputError(f"message must be a JSON object, got {type(obj).__name__}")
    kind = obj.get("type")
    if not isinstance(kind, str) or kind not in CLIENT_SCHEMA:
        raise InvalidInputError(f"unknown message type {_short(kind)} (known: "
                                f"{sorted(CLIENT_SCHEMA)})")
    schema = CLIENT_SCHEMA[kind]
    extra = sorted(set(obj) - set(schema) - {"type"})
    if extra:
        raise InvalidInputError(f"{kind}: unknown field(s) {_short(extra)}")
    fields: dict[str, Any] = {}
    for name, (check, required) in schema.items():
        if name not in obj:
            if required:
                raise InvalidInputError(f"{kind}: missing field {name!r}")
            continue
        fields[name] = check(obj[name], f"{kind}.{name}")
    return ClientMessage(kind, fields)


def _reject_constant(name: str) -> float:
    raise InvalidInputError(f"message contains {name}, which is not a JSON number")


def dumps(message: dict[str, Any]) -> str:
    """Serialise a server message (compact; NaN is never sent)."""
    return json.dumps(message, separators=(",", ":"), allow_nan=False)
