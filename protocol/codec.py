"""Payload codec driven by the schema: message classes, encode, decode, validation.

The classes are built from the schema at import, so Python never lags behind the
schema. Decoding runs two passes in the same order as the C++ decoder (structure, then
values), so both sides report the same error code, field and element for any input.

The field-by-field interpreter here (`decode_reference`, `encode_reference`) is the
reference. `decode_payload` and `encode_payload` first try the specialised functions of
`fastcodec` (generated per message on first use) and fall back to it for every input
those do not take, so results and errors are the reference's.
"""

from __future__ import annotations

import dataclasses
import math
import struct
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from enum import IntEnum, IntFlag
from functools import cache
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

from . import fastcodec
from .errors import ProtocolError
from .schema import (
    FieldSpec,
    MessageSpec,
    RecordSpec,
    Schema,
    camel_case,
    default_schema,
    load_schema,
    to_f32,
)

_PRINTABLE = frozenset(range(0x20, 0x7F))
GENERATE_AFTER_USES = 3  # uses of a message by the reference before its functions are made


class Record:
    """Base of the generated record classes (elements of array fields)."""

    __slots__ = ()
    SPEC: ClassVar[RecordSpec]


class Message:
    """Base of the generated message classes."""

    __slots__ = ()
    SPEC: ClassVar[MessageSpec]
    ID: ClassVar[int]
    NAME: ClassVar[str]
    CODEC: ClassVar[Codec]


class _Run(NamedTuple):
    """Consecutive required fixed-size fields, packed with one struct call."""

    fields: tuple[FieldSpec, ...]
    layout: struct.Struct
    bools: tuple[int, ...]  # positions of bool fields within the run
    lifted: tuple[int, ...]  # positions of bool and enum fields (turned into Python types)


def _segments(fields: tuple[FieldSpec, ...]) -> tuple[_Run | FieldSpec, ...]:
    out: list[_Run | FieldSpec] = []
    run: list[FieldSpec] = []

    def close() -> None:
        if run:
            fmt = "<" + "".join(f.scalar.fmt for f in run if f.scalar)
            bools = tuple(i for i, f in enumerate(run) if f.kind == "bool")
            lifted = tuple(i for i, f in enumerate(run) if f.kind in ("bool", "enum"))
            out.append(_Run(tuple(run), struct.Struct(fmt), bools, lifted))
            run.clear()

    for f in fields:
        if f.kind in ("number", "enum", "bool") and not f.optional:
            run.append(f)
        else:
            close()
            out.append(f)
    close()
    return tuple(out)


class Lazy(Mapping[Any, Any]):
    """A read-only mapping over fixed keys whose values are made on first access, once: a
    link's reader thread and the caller's thread must see the same class."""

    def __init__(self, keys: Iterable[Any], make: Callable[[Any], Any]):
        self._keys = tuple(keys)
        self._known = frozenset(self._keys)
        self._made: dict[Any, Any] = {}
        self._make = make
        self._lock = threading.RLock()

    def __getitem__(self, key: Any) -> Any:
        try:
            return self._made[key]
        except KeyError:
            if key not in self._known:
                raise
        with self._lock:
            if key not in self._made:
                self._made[key] = self._make(key)
            return self._made[key]

    def __contains__(self, key: object) -> bool:
        return key in self._known

    def __iter__(self) -> Iterator[Any]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


class Codec:
    """Encoder, decoder and validator for one schema, with its message classes."""

    def __init__(self, schema: Schema):
        self.schema = schema
        # Classes are made on first use: a command that exchanges three messages does not
        # pay for the other twenty (each dataclass compiles its methods).
        self.enums: Mapping[str, type[IntEnum] | type[IntFlag]] = Lazy(
            schema.enums, lambda name: self._make_enum(schema.enums[name])
        )
        self.records: Mapping[str, type[Record]] = Lazy(schema.records, self._make_record)
        self.messages: Mapping[str, type[Message]] = Lazy(schema.messages, self._make_message)
        self.by_id: Mapping[int, type[Message]] = Lazy(
            schema.by_id, lambda msg_id: self.messages[schema.by_id[msg_id].name]
        )
        self._segments: Mapping[str, tuple[_Run | FieldSpec, ...]] = Lazy(
            [*(f"m:{n}" for n in schema.messages), *(f"r:{n}" for n in schema.records)],
            self._make_segments,
        )
        self._decoders: dict[int, Callable[[bytes], Message]] = {}
        self._encoders: dict[int, Callable[[Message], bytes]] = {}
        self._uses: dict[tuple[str, int], int] = {}
        self.ErrorCode: type[IntEnum] = self.enums["error_code"]  # type: ignore[assignment]

    def _make_record(self, name: str) -> type[Record]:
        spec = self.schema.records[name]
        return self._make_class(name, spec.fields, Record, {"SPEC": spec})

    def _make_message(self, name: str) -> type[Message]:
        spec = self.schema.messages[name]
        attrs = {"SPEC": spec, "ID": spec.id, "NAME": spec.name, "CODEC": self}
        return self._make_class(name, spec.fields, Message, attrs)

    def _make_segments(self, key: str) -> tuple[_Run | FieldSpec, ...]:
        kind, name = key.split(":")
        table = self.schema.messages if kind == "m" else self.schema.records
        return _segments(table[name].fields)

    # -- class construction ------------------------------------------------------------
    @staticmethod
    def _make_enum(spec) -> type[IntEnum] | type[IntFlag]:
        if spec.is_bits:
            return IntFlag(
                camel_case(spec.name), {v.name.upper(): 1 << v.value for v in spec.values}
            )
        return IntEnum(camel_case(spec.name), {v.name.upper(): v.value for v in spec.values})

    def _python_type(self, f: FieldSpec) -> Any:
        if f.kind == "array":
            return list
        if f.kind == "enum":
            return self.enums[f.type_name]
        return {"bool": bool, "str": str}.get(
            f.kind, float if f.scalar and f.scalar.is_float else int
        )

    def default_of(self, f: FieldSpec) -> Any:
        """The Python value of an optional field's default (enum members for enums)."""
        if f.kind == "array":
            return []
        if f.kind == "enum":
            return self.enums[f.type_name][str(f.default).upper()]
        return f.default

    def _make_class(self, name: str, fields, base: type, attrs: dict[str, Any]) -> type:
        specs = []
        for f in fields:
            if not f.optional:
                specs.append((f.name, self._python_type(f)))
            elif f.kind == "array":
                specs.append((f.name, list, dataclasses.field(default_factory=list)))
            else:
                specs.append(
                    (f.name, self._python_type(f), dataclasses.field(default=self.default_of(f)))
                )
        # A doc of our own: without one, dataclasses derives it from inspect.signature,
        # which costs more than the rest of the class (start-up of every command).
        doc = attrs["SPEC"].doc or camel_case(name)
        cls = dataclasses.make_dataclass(
            camel_case(name), specs, bases=(base,), namespace={"__doc__": doc}, slots=True
        )
        for key, value in attrs.items():
            setattr(cls, key, value)
        cls.__module__ = "aharobot.protocol.messages"
        return cls

    def error(
        self,
        code: str,
        spec: MessageSpec | None = None,
        field: int | None = None,
        index: int | None = None,
        detail: str = "",
    ) -> ProtocolError:
        return ProtocolError(
            self.ErrorCode[code.upper()],
            field=field,
            index=index,
            message=spec.name if spec else None,
            field_path=spec.field_path(field) if spec else None,
            detail=detail,
        )

    # -- decode ---------------------------------------------------------------------------
    def decode_payload(self, msg_id: int, payload: bytes | bytearray | memoryview) -> Message:
        """Decode and validate one payload; raises ProtocolError (bad_length, out_of_range...)."""
        buf = payload if type(payload) is bytes else bytes(payload)
        decode = self._decoders.get(msg_id)
        if decode is None and msg_id in self.by_id and self._used("decode", msg_id):
            decode = self._decoders[msg_id] = fastcodec.build_decoder(
                self, self.by_id[msg_id].SPEC
            )
        if decode is not None:
            try:
                return decode(buf)
            except (fastcodec.Fallback, IndexError, struct.error):
                pass  # the reference decides: the exact error, or a default-filled field
        return self.decode_reference(msg_id, buf)

    def decode_reference(self, msg_id: int, payload: bytes | bytearray | memoryview) -> Message:
        """`decode_payload` by the field-by-field interpreter (the reference)."""
        cls = self.by_id.get(msg_id)
        if cls is None:
            raise self.error("unknown_message", detail=f"id 0x{msg_id:02x}")
        spec = cls.SPEC
        values, _ = self._read(self._segments["m:" + spec.name], bytes(payload), 0, spec, 0, None)
        message = cls(*values)
        self.validate(message, _decoded=True)
        return message

    def _read(
        self, segments, buf: bytes, pos: int, spec: MessageSpec, base: int, element: int | None
    ) -> tuple[list[Any], int]:
        values: list[Any] = []
        end = len(buf)
        for seg in segments:
            if isinstance(seg, _Run):
                if end - pos >= seg.layout.size:
                    raw = list(seg.layout.unpack_from(buf, pos))
                    for i in seg.bools:
                        if raw[i] > 1:
                            raise self.error(
                                "out_of_range", spec, base + seg.fields[i].index, element
                            )
                    for i in seg.lifted:
                        raw[i] = self._lift(seg.fields[i], raw[i])
                    values.extend(raw)
                    pos += seg.layout.size
                    continue
                for f in seg.fields:  # short payload: find the exact field it ends in
                    value, pos = self._read_scalar(f, buf, pos, spec, base, element)
                    values.append(value)
                continue
            f = seg
            if pos == end and f.optional:
                values.append(self.default_of(f))
            elif f.kind in ("number", "enum", "bool"):
                value, pos = self._read_scalar(f, buf, pos, spec, base, element)
                values.append(value)
            elif f.kind == "str":
                value, pos = self._read_text(f, buf, pos, spec, base + f.index, element)
                values.append(value)
            else:
                value, pos = self._read_array(f, buf, pos, spec, base)
                values.append(value)
        return values, pos

    def _read_scalar(self, f: FieldSpec, buf: bytes, pos: int, spec, base, element):
        assert f.scalar is not None
        if len(buf) - pos < f.scalar.size:
            raise self.error("bad_length", spec, base + f.index, element)
        (raw,) = struct.unpack_from("<" + f.scalar.fmt, buf, pos)
        if f.kind == "bool" and raw > 1:
            raise self.error("out_of_range", spec, base + f.index, element)
        return self._lift(f, raw), pos + f.scalar.size

    def _lift(self, f: FieldSpec, raw: Any) -> Any:
        if f.kind == "bool":
            return bool(raw)
        if f.kind == "enum":
            enum_cls = self.enums[f.type_name]
            if issubclass(enum_cls, IntFlag):
                return enum_cls(raw)
            return enum_cls._value2member_map_.get(raw, raw)
        return raw

    def _read_text(self, f: FieldSpec, buf: bytes, pos: int, spec, index, element):
        if len(buf) - pos < 1:
            raise self.error("bad_length", spec, index, element)
        length = buf[pos]
        pos += 1
        if length > f.max_len or len(buf) - pos < length:
            raise self.error("bad_length", spec, index, element)
        raw = buf[pos : pos + length]
        if not _PRINTABLE.issuperset(raw):
            raise self.error("bad_text", spec, index, element)
        return raw.decode("ascii"), pos + length

    def _read_array(self, f: FieldSpec, buf: bytes, pos: int, spec, base):
        assert f.record is not None
        if len(buf) - pos < 1:
            raise self.error("bad_length", spec, base + f.index, None)
        count = buf[pos]
        pos += 1
        if count > f.count_max:
            raise self.error(
                "bad_length", spec, base + f.index, None, f"{count} > {f.count_max} records"
            )
        rec_cls = self.records[f.record.name]
        segments = self._segments["r:" + f.record.name]
        items = []
        for i in range(count):
            values, pos = self._read(segments, buf, pos, spec, base + f.index + 1, i)
            items.append(rec_cls(*values))
        return items, pos

    # -- validate ------------------------------------------------------------------------------
    def validate(self, message: Message, *, _decoded: bool = False) -> None:
        """Check every value against the schema (ranges, finiteness, enums, counts, rules).

        For messages built in Python this also checks types, counts and text, so that
        encode never writes what a receiver would reject.
        """
        spec = message.SPEC
        self._check(spec.fields, message, spec, 0, None, structure=not _decoded)
        for rule in spec.rules:
            lhs, rhs = getattr(message, rule.lhs.name), getattr(message, rule.rhs.name)
            if not rule.holds(lhs, rhs):
                raise self.error(
                    "inconsistent",
                    spec,
                    rule.lhs.index,
                    None,
                    f"{rule.lhs.name} {rule.op} {rule.rhs.name} fails",
                )

    def _check(
        self, fields, obj, spec: MessageSpec, base: int, element: int | None, structure: bool
    ) -> None:
        for f in fields:
            value = getattr(obj, f.name)
            index = base + f.index
            kind = f.kind
            if kind == "number":
                self._check_number(f, value, spec, index, element, structure)
            elif kind == "enum":
                if structure and (isinstance(value, bool) or not isinstance(value, int)):
                    raise TypeError(f"{spec.name}.{f.name}: expected an int or enum, got {value!r}")
                assert f.enum is not None and f.scalar is not None
                if structure and not f.scalar.lo <= value <= f.scalar.hi and not f.enum.is_bits:
                    raise self.error("bad_enum", spec, index, element)
                if f.enum.is_bits:
                    if structure and not 0 <= value < 1 << (8 * f.scalar.size):
                        raise self.error("out_of_range", spec, index, element)
                elif not f.enum.is_open and value not in f.enum.known:
                    raise self.error("bad_enum", spec, index, element, f"{value}")
            elif kind == "bool":
                if structure and value not in (True, False):
                    raise self.error("out_of_range", spec, index, element)
            elif kind == "str":
                if structure:
                    self._check_text(f, value, spec, index, element)
            else:
                self._check_array(f, value, spec, base, structure)

    def _check_number(self, f: FieldSpec, value, spec, index, element, structure) -> None:
        assert f.scalar is not None and f.lo is not None and f.hi is not None
        if f.scalar.is_float:
            if structure and (isinstance(value, bool) or not isinstance(value, int | float)):
                raise TypeError(f"{spec.name}.{f.name}: expected a float, got {value!r}")
            if not math.isfinite(value):
                raise self.error("not_finite", spec, index, element)
            if f.lo <= value <= f.hi:
                return
            if structure:  # the receiver sees the float32 nearest to value
                try:
                    if f.lo <= to_f32(value) <= f.hi:
                        return
                except OverflowError:
                    pass
            raise self.error(
                "out_of_range", spec, index, element, f"{value} not in [{f.lo}, {f.hi}]"
            )
        if structure and (isinstance(value, bool) or not isinstance(value, int)):
            raise TypeError(f"{spec.name}.{f.name}: expected an int, got {value!r}")
        if not f.lo <= value <= f.hi:
            raise self.error(
                "out_of_range", spec, index, element, f"{value} not in [{f.lo}, {f.hi}]"
            )

    def _check_text(self, f: FieldSpec, value, spec, index, element) -> None:
        if not isinstance(value, str):
            raise TypeError(f"{spec.name}.{f.name}: expected str, got {value!r}")
        if not value.isascii() or not _PRINTABLE.issuperset(raw := value.encode("ascii")):
            raise self.error("bad_text", spec, index, element)
        if len(raw) > f.max_len:
            raise self.error("bad_length", spec, index, element, f"{len(raw)} > {f.max_len} chars")

    def _check_array(self, f: FieldSpec, items, spec, base, structure) -> None:
        assert f.record is not None
        index = base + f.index
        if structure:
            if not isinstance(items, list | tuple):
                raise TypeError(
                    f"{spec.name}.{f.name}: expected a list of {camel_case(f.record.name)}"
                )
            if len(items) > f.count_max:
                raise self.error(
                    "bad_length", spec, index, None, f"{len(items)} > {f.count_max} records"
                )
        if len(items) < f.count_min:
            raise self.error(
                "out_of_range", spec, index, None, f"{len(items)} < {f.count_min} records"
            )
        rec_cls = self.records[f.record.name]
        key = f.record.unique
        seen: set[int] = set()
        for i, item in enumerate(items):
            if structure and not isinstance(item, rec_cls):
                raise TypeError(f"{spec.name}.{f.name}[{i}]: expected {rec_cls.__name__}")
            self._check(f.record.fields, item, spec, index + 1, i, structure)
            if key is not None:
                k = getattr(item, key.name)
                if k in seen:
                    raise self.error("duplicate_key", spec, index + 1 + key.index, i)
                seen.add(k)

    # -- encode ---------------------------------------------------------------------------------
    def encode_payload(self, message: Message, *, validate: bool = True) -> bytes:
        """The payload bytes of `message`; validates first unless told not to (tests only)."""
        encode = self._encoders.get(message.ID)
        if encode is None and validate and self._used("encode", message.ID):
            encode = self._encoders[message.ID] = fastcodec.build_encoder(self, message.SPEC)
        if encode is not None and validate:
            try:
                return encode(message)
            except fastcodec.Fallback:
                pass  # the reference validates (and raises) or encodes what it accepts
        return self.encode_reference(message, validate=validate)

    def _used(self, what: str, msg_id: int) -> bool:
        """Count a use of the reference for `msg_id`; True once it is time to generate the
        specialised function (a message used once or twice, as by `aha estop`, costs less
        interpreted than compiled)."""
        uses = self._uses[what, msg_id] = self._uses.get((what, msg_id), 0) + 1
        return uses >= GENERATE_AFTER_USES

    def encode_reference(self, message: Message, *, validate: bool = True) -> bytes:
        """`encode_payload` by the field-by-field interpreter (the reference)."""
        if validate:
            self.validate(message)
        out = bytearray()
        self._write(self._segments["m:" + message.SPEC.name], message, out)
        return bytes(out)

    def _write(self, segments, obj, out: bytearray) -> None:
        for seg in segments:
            if isinstance(seg, _Run):
                out += seg.layout.pack(*(getattr(obj, f.name) for f in seg.fields))
                continue
            value = getattr(obj, seg.name)
            if seg.kind in ("number", "enum", "bool"):
                assert seg.scalar is not None
                out += struct.pack("<" + seg.scalar.fmt, value)
            elif seg.kind == "str":
                raw = value.encode("ascii")
                out.append(len(raw))
                out += raw
            else:
                assert seg.record is not None
                out.append(len(value))
                segments_r = self._segments["r:" + seg.record.name]
                for item in value:
                    self._write(segments_r, item, out)

    # -- JSON-friendly form (golden vectors, logs) ------------------------------------------------
    def to_plain(self, obj: Message | Record, *, enums_as_int: bool = False) -> dict[str, Any]:
        """Nested dict of the fields: closed enums by name (or as ints), bit sets as ints."""
        plain: dict[str, Any] = {}
        for f in obj.SPEC.fields:
            value = getattr(obj, f.name)
            if f.kind == "array":
                plain[f.name] = [self.to_plain(item, enums_as_int=enums_as_int) for item in value]
            elif f.kind != "enum":
                plain[f.name] = value
            elif enums_as_int or f.enum is None or f.enum.is_bits or f.enum.is_open:
                plain[f.name] = int(value)
            else:
                plain[f.name] = value.name.lower()
        return plain

    def from_plain(self, cls: type[Message] | type[Record], plain: dict[str, Any]) -> Any:
        kwargs: dict[str, Any] = {}
        for f in cls.SPEC.fields:
            if f.name not in plain:
                continue
            value = plain[f.name]
            if f.kind == "array":
                assert f.record is not None
                rec_cls = self.records[f.record.name]
                value = [self.from_plain(rec_cls, item) for item in value]
            elif f.kind == "enum":
                enum_cls = self.enums[f.type_name]
                if isinstance(value, str):
                    value = enum_cls[value.upper()]
                elif issubclass(enum_cls, IntFlag):
                    value = enum_cls(value)
                else:
                    value = enum_cls._value2member_map_.get(value, value)
            kwargs[f.name] = value
        return cls(**kwargs)


def load_codec(path: Path | str) -> Codec:
    """A codec for another schema file (compatibility tests, tools)."""
    return Codec(load_schema(path))


@cache
def default_codec() -> Codec:
    return Codec(default_schema())
