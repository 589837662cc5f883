"""The message, record and enum classes of the default schema, as module attributes.

    from aharobot.protocol import messages as m
    m.JointTargets(targets=[m.JointTarget(joint=0, q_r=0.25)])
    m.ErrorCode.CRC_MISMATCH, m.JointMode.PWM_PID, m.BoardStatus.ESTOP

They are built from schema.toml on first use (see codec.Codec); `by_id` maps message ids
to classes.
"""

from __future__ import annotations

from typing import Any

from .codec import default_codec
from .schema import camel_case

_codec = default_codec()

by_id = _codec.by_id
by_name = _codec.messages

# Module attribute -> (table, key); later tables win a name clash, as enums over records.
_NAMES: dict[str, tuple[Any, str]] = {}
for _table in (_codec.messages, _codec.records, _codec.enums):
    _NAMES.update({camel_case(key): (_table, key) for key in _table})


def __getattr__(name: str) -> Any:
    """A class of the default schema, made on first use (see codec.Codec)."""
    try:
        table, key = _NAMES[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = globals()[name] = table[key]
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_NAMES})


__all__ = sorted([*_NAMES, "by_id", "by_name"])
