"""Specialised payload encoders and decoders, generated from the schema per message.

`codec.Codec` interprets the schema field by field (`Codec.decode_reference`,
`Codec.encode_reference`); that is the reference, and it decides every error. The
functions built here do the same work for one message with the field list unrolled:
one precompiled `struct.Struct` per run of fixed-size fields, `iter_unpack` over the
records of an array, the range checks inlined. They accept exactly what the reference
accepts; on anything else (a short payload, a value out of range, a Python value of an
unexpected type) they raise `Fallback`, and the codec runs the reference, which raises
the exact error (code, field, element) or, for the cases kept off the fast path (an int
given for a float, a text of a wrong type...), produces the same bytes. Each function is
compiled the first time its message is used, so start-up pays only for what it uses.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from enum import IntFlag
from typing import TYPE_CHECKING, Any

from .schema import FieldSpec, MessageSpec, RecordSpec

if TYPE_CHECKING:
    from .codec import Codec

PRINTABLE_BYTES = bytes(range(0x20, 0x7F))
_FIXED_KINDS = ("number", "enum", "bool")


class Fallback(Exception):  # not an error: "take the reference path"
    """The fast path does not take this input; the reference codec decides."""


def _is_fixed(f: FieldSpec) -> bool:
    return f.kind in _FIXED_KINDS and not f.optional


def _runs(fields: tuple[FieldSpec, ...]) -> list[list[FieldSpec] | FieldSpec]:
    """Consecutive required fixed-size fields grouped; every other field alone."""
    out: list[list[FieldSpec] | FieldSpec] = []
    for f in fields:
        if _is_fixed(f) and out and isinstance(out[-1], list):
            out[-1].append(f)
        else:
            out.append([f] if _is_fixed(f) else f)
    return out


def _fmt(fields: list[FieldSpec]) -> str:
    return "<" + "".join(f.scalar.fmt for f in fields if f.scalar)


def _finite_bounds(f: FieldSpec) -> bool:
    return math.isfinite(f.lo) and math.isfinite(f.hi)  # type: ignore[arg-type]


class _Source:
    """Lines of one generated function and the constants it refers to by name."""

    def __init__(self, codec: Codec, names: dict[str, Any]) -> None:
        self.codec = codec
        self.names = names
        self.lines: list[str] = []
        self._count = 0

    def const(self, value: Any, stem: str) -> str:
        self._count += 1
        name = f"{stem}{self._count}"
        self.names[name] = value
        return name

    def var(self, stem: str = "v") -> str:
        self._count += 1
        return f"{stem}{self._count}"

    def emit(self, depth: int, line: str) -> None:
        self.lines.append("    " * depth + line)

    def fail_unless(self, depth: int, condition: str) -> None:
        self.emit(depth, f"if not ({condition}): raise Fallback")

    def range_check(self, f: FieldSpec, v: str, depth: int) -> None:
        """Pass 2 of a decoded number (finite, min/max) or a closed enum's known values."""
        if f.kind == "number":
            assert f.scalar is not None
            if f.scalar.is_float or (f.lo, f.hi) != (f.scalar.lo, f.scalar.hi):
                self.fail_unless(depth, f"{f.lo!r} <= {v} <= {f.hi!r}")
            if f.scalar.is_float and not _finite_bounds(f):
                self.fail_unless(depth, f"{v} - {v} == 0.0")
        elif f.kind == "enum":
            assert f.enum is not None
            if not f.enum.is_bits and not f.enum.is_open:
                self.fail_unless(depth, f"{v} in {self.const(f.enum.known, 'K')}")

    def lifted(self, f: FieldSpec, v: str) -> str:
        """Expression turning raw value `v` into the field's Python value (bool, enum)."""
        if f.kind == "bool":
            return f"{self.const((False, True), 'B')}[{v}]"  # IndexError past 1: bad byte
        if f.kind == "enum":
            enum_cls = self.codec.enums[f.type_name]
            members = self.const(enum_cls._value2member_map_, "E")
            if issubclass(enum_cls, IntFlag):
                make = self.const(enum_cls, "F")
                return f"({members}.get({v}) or {make}({v}))"
            return f"{members}.get({v}, {v})"
        return v

    def value_check(self, f: FieldSpec, v: str, depth: int) -> None:
        """What the reference validates of a value built in Python (types included)."""
        if f.kind == "bool":
            self.fail_unless(depth, f"{v} is True or {v} is False")
            return
        if f.kind == "str":
            self.fail_unless(
                depth,
                f"type({v}) is str and {v}.isascii() and {v}.isprintable() "
                f"and len({v}) <= {f.max_len}",
            )
            return
        assert f.scalar is not None
        if f.kind == "number" and f.scalar.is_float:
            self.fail_unless(depth, f"type({v}) is float and {f.lo!r} <= {v} <= {f.hi!r}")
            if not _finite_bounds(f):
                self.fail_unless(depth, f"{v} - {v} == 0.0")
            return
        if f.kind == "number":
            self.fail_unless(depth, f"type({v}) is int and {f.lo!r} <= {v} <= {f.hi!r}")
            return
        assert f.enum is not None
        enum_cls = self.const(self.codec.enums[f.type_name], "T")
        typed = f"(type({v}) is {enum_cls} or type({v}) is int)"
        if f.enum.is_bits:
            self.fail_unless(depth, f"{typed} and 0 <= {v} < {1 << (8 * f.scalar.size)}")
        elif f.enum.is_open:
            self.fail_unless(depth, f"{typed} and {f.scalar.lo} <= {v} <= {f.scalar.hi}")
        else:
            self.fail_unless(depth, f"{typed} and {v} in {self.const(f.enum.known, 'K')}")

    def compile(self, name: str) -> Callable[..., Any]:
        namespace = dict(self.names, Fallback=Fallback)
        exec(compile("\n".join(self.lines), f"<aharobot.protocol {name}>", "exec"), namespace)
        return namespace[name]


# -- decode -------------------------------------------------------------------------------
def _decode_fields(src: _Source, fields: tuple[FieldSpec, ...], depth: int) -> list[str]:
    """Lines reading `fields` from `buf` at `pos` (advanced); returns the value names."""
    values: list[str] = []
    for item in _runs(fields):
        if isinstance(item, list):
            layout = struct.Struct(_fmt(item))
            names = [src.var() for _ in item]
            src.emit(depth, f"{', '.join(names)}, = {src.const(layout, 'S')}.unpack_from(buf, pos)")
            src.emit(depth, f"pos += {layout.size}")
            for f, v in zip(item, names, strict=True):
                src.range_check(f, v, depth)
                values.append(src.lifted(f, v))
            continue
        f = item
        v = src.var()
        inner = depth
        if f.optional:
            src.emit(depth, f"if pos == len(buf): {v} = {_default_expr(src, f)}")
            src.emit(depth, "else:")
            inner = depth + 1
        if f.kind in _FIXED_KINDS:
            assert f.scalar is not None
            layout = struct.Struct("<" + f.scalar.fmt)
            src.emit(inner, f"{v}, = {src.const(layout, 'S')}.unpack_from(buf, pos)")
            src.emit(inner, f"pos += {layout.size}")
            src.range_check(f, v, inner)
            if (lifted := src.lifted(f, v)) != v:
                src.emit(inner, f"{v} = {lifted}")
        elif f.kind == "str":
            _decode_text(src, f, v, inner)
        else:
            _decode_array(src, f, v, inner)
        values.append(v)
    return values


def _default_expr(src: _Source, f: FieldSpec) -> str:
    if f.kind == "array":
        return "[]"
    return src.const(src.codec.default_of(f), "D")


def _decode_text(src: _Source, f: FieldSpec, v: str, depth: int) -> None:
    n = src.var("n")
    src.emit(depth, f"{n} = buf[pos]")
    src.emit(depth, f"{v} = buf[pos + 1 : pos + 1 + {n}]")
    src.fail_unless(depth, f"{n} <= {f.max_len} and len({v}) == {n}")
    src.fail_unless(depth, f"not {v}.translate(None, {src.const(PRINTABLE_BYTES, 'P')})")
    src.emit(depth, f"{v} = {v}.decode('ascii')")
    src.emit(depth, f"pos += 1 + {n}")


def _decode_array(src: _Source, f: FieldSpec, v: str, depth: int) -> None:
    assert f.record is not None
    record = f.record
    rec_cls = src.const(src.codec.records[record.name], "R")
    n = src.var("n")
    src.emit(depth, f"{n} = buf[pos]")
    src.emit(depth, "pos += 1")
    src.fail_unless(depth, f"{f.count_min} <= {n} <= {f.count_max}")
    if all(_is_fixed(r) for r in record.fields):
        layout = struct.Struct(_fmt(list(record.fields)))
        end = src.var("end")
        src.emit(depth, f"{end} = pos + {n} * {layout.size}")
        src.fail_unless(depth, f"{end} <= len(buf)")
        rows = f"{src.const(layout, 'S')}.iter_unpack(buf[pos:{end}])"
        names = [src.var() for _ in record.fields]
        plain = all(r.kind == "number" and _unchecked(r) for r in record.fields)
        if plain:
            src.emit(depth, f"{v} = [{rec_cls}(*row) for row in {rows}]")
        else:
            src.emit(depth, f"{v} = []")
            src.emit(depth, f"for {', '.join(names)}, in {rows}:")
            for r, name in zip(record.fields, names, strict=True):
                src.range_check(r, name, depth + 1)
            pairs = zip(record.fields, names, strict=True)
            args = ", ".join(src.lifted(r, name) for r, name in pairs)
            src.emit(depth + 1, f"{v}.append({rec_cls}({args}))")
        src.emit(depth, f"pos = {end}")
    else:
        src.emit(depth, f"{v} = []")
        src.emit(depth, f"for _ in range({n}):")
        args = _decode_fields(src, record.fields, depth + 1)
        src.emit(depth + 1, f"{v}.append({rec_cls}({', '.join(args)}))")
    if record.unique is not None:
        key = record.unique.name
        src.fail_unless(depth, f"len({{item.{key} for item in {v}}}) == {n}")


def _unchecked(f: FieldSpec) -> bool:
    """A number whose whole type range is valid: nothing to check after unpacking."""
    assert f.scalar is not None
    return not f.scalar.is_float and (f.lo, f.hi) == (f.scalar.lo, f.scalar.hi)


def _rule_checks(src: _Source, spec: MessageSpec, value_of: dict[str, str], depth: int) -> None:
    for rule in spec.rules:
        lhs, rhs = value_of[rule.lhs.name], value_of[rule.rhs.name]
        src.fail_unless(depth, f"{lhs} {rule.op} {rhs}")


def build_decoder(codec: Codec, spec: MessageSpec) -> Callable[[bytes], Any]:
    """decode(payload: bytes) -> message, or raises Fallback (or IndexError, struct.error)."""
    src = _Source(codec, {})
    src.emit(0, "def decode(buf):")
    src.emit(1, "pos = 0")
    values = _decode_fields(src, spec.fields, 1)
    message = src.var("m")
    src.emit(1, f"{message} = {src.const(codec.messages[spec.name], 'M')}({', '.join(values)})")
    _rule_checks(src, spec, {f.name: f"{message}.{f.name}" for f in spec.fields}, 1)
    src.emit(1, f"return {message}")
    return src.compile("decode")


# -- encode -------------------------------------------------------------------------------
def _encode_fields(src: _Source, fields: tuple[FieldSpec, ...], obj: str, depth: int) -> None:
    """Lines checking the fields of `obj` and appending their bytes to `out`."""
    for item in _runs(fields):
        group = item if isinstance(item, list) else [item]
        names = [src.var() for _ in group]
        src.emit(depth, f"{', '.join(names)}, = {', '.join(f'{obj}.{f.name}' for f in group)},")
        for f, v in zip(group, names, strict=True):
            if f.kind != "array":
                src.value_check(f, v, depth)
        f, v = group[0], names[0]
        if isinstance(item, list) or f.kind in _FIXED_KINDS:
            layout = struct.Struct(_fmt(group))
            src.emit(depth, f"out.append({src.const(layout, 'S')}.pack({', '.join(names)}))")
        elif f.kind == "str":
            src.emit(depth, f"out.append(bytes((len({v}),)))")
            src.emit(depth, f"out.append({v}.encode('ascii'))")
        else:
            _encode_array(src, f, v, depth)


def _encode_array(src: _Source, f: FieldSpec, v: str, depth: int) -> None:
    assert f.record is not None
    record: RecordSpec = f.record
    rec_cls = src.const(src.codec.records[record.name], "R")
    src.fail_unless(depth, f"type({v}) is list or type({v}) is tuple")
    src.fail_unless(depth, f"{f.count_min} <= len({v}) <= {f.count_max}")
    src.emit(depth, f"out.append(bytes((len({v}),)))")
    item = src.var("item")
    src.emit(depth, f"for {item} in {v}:")
    src.fail_unless(depth + 1, f"type({item}) is {rec_cls}")
    _encode_fields(src, record.fields, item, depth + 1)
    if record.unique is not None:
        key = record.unique.name
        src.fail_unless(depth, f"len({{i.{key} for i in {v}}}) == len({v})")


def build_encoder(codec: Codec, spec: MessageSpec) -> Callable[[Any], bytes]:
    """encode(message) -> validated payload bytes, or raises Fallback."""
    src = _Source(codec, {})
    src.emit(0, "def encode(msg):")
    src.fail_unless(1, f"type(msg) is {src.const(codec.messages[spec.name], 'M')}")
    src.emit(1, "out = []")
    _encode_fields(src, spec.fields, "msg", 1)
    _rule_checks(src, spec, {f.name: f"msg.{f.name}" for f in spec.fields}, 1)
    src.emit(1, "return b''.join(out)")
    return src.compile("encode")
