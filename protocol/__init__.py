"""The AhaRobot host-link protocol, driven by `schema.toml`.

    from aharobot.protocol import messages as m, encode_frame, FrameDecoder, check_board

    wire = encode_frame(m.Ping(token=1), seq=0)
    decoder = FrameDecoder(receiver="host")
    for event in decoder.feed(chunk):   # Frame or Rejection, in order
        ...

Wire format, limits and the compatibility rule: protocol/README.md.
"""

from importlib import import_module
from typing import Any

# Public name -> submodule. Imported on first use (PEP 562), so `from aharobot.protocol
# import SchemaMismatchError` does not load the codec: the CLI's start-up.
_SOURCES = {
    "BoardIdentity": "compat",
    "Codec": "codec",
    "Counters": "framing",
    "Frame": "framing",
    "FrameDecoder": "framing",
    "Message": "codec",
    "ProtocolError": "errors",
    "Record": "codec",
    "Rejection": "framing",
    "Schema": "schema",
    "SchemaMismatchError": "errors",
    "check_board": "compat",
    "crc32": "framing",
    "default_codec": "codec",
    "default_schema": "schema",
    "encode_frame": "framing",
    "encode_raw_frame": "framing",
    "identity_of": "compat",
    "load_codec": "codec",
    "load_schema": "schema",
    "read_identity": "compat",
}
__all__ = sorted(_SOURCES)

def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{_SOURCES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_SOURCES})
