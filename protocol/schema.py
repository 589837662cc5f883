"""Load `schema.toml` into checked, derived specs: field indices, sizes, ranges, the hash.

Everything the Python codec and the C++ generator know about the wire comes from here,
so both sides are driven by one reading of one file.
"""

from __future__ import annotations

import contextlib
import os
import re
import struct
import sys
from functools import cache
from pathlib import Path
from typing import Any, NamedTuple

SCHEMA_PATH = Path(__file__).resolve().parent / "schema.toml"

HEADER_BYTES = 4  # version u8, message id u8, sequence u16 little-endian
CRC_BYTES = 4  # CRC-32/ISO-HDLC of header + payload, little-endian
NO_FIELD = 0xFF  # "none" in ERROR.field / ERROR.index

# Codes the framing layer itself produces; the schema's error_code enum must define them.
FRAMING_ERROR_CODES = (
    "crc_mismatch",
    "frame_overrun",
    "bad_cobs",
    "short_frame",
    "bad_version",
    "unknown_message",
    "wrong_direction",
    "bad_length",
    "bad_text",
    "not_finite",
    "out_of_range",
    "bad_enum",
    "duplicate_key",
    "inconsistent",
)

DIRECTIONS = ("to_board", "to_host", "both")
RULE_OPS = ("<", "<=")
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")
_CPP_KEYWORDS = """
    alignas alignof and asm auto bool break case catch char class const constexpr continue
    default delete do double else enum explicit export extern false float for friend goto if
    inline int long mutable namespace new noexcept not nullptr operator or private protected
    public register return short signed sizeof static struct switch template this throw true
    try typedef typeid typename union unsigned using virtual void volatile while xor
"""
_CPP_RESERVED = frozenset(_CPP_KEYWORDS.split())


class SchemaError(ValueError):
    """The schema file breaks one of the rules in protocol/README.md."""


# The specs are NamedTuples (immutable records): every `aha` command unpickles them at
# start-up, and a NamedTuple costs half a frozen dataclass to define.
class ScalarType(NamedTuple):
    name: str
    fmt: str  # struct format character (little-endian is added by users)
    size: int
    lo: int | float
    hi: int | float
    is_float: bool = False


FLT_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]

SCALARS: dict[str, ScalarType] = {
    t.name: t
    for t in (
        ScalarType("u8", "B", 1, 0, 0xFF),
        ScalarType("i8", "b", 1, -0x80, 0x7F),
        ScalarType("u16", "H", 2, 0, 0xFFFF),
        ScalarType("i16", "h", 2, -0x8000, 0x7FFF),
        ScalarType("u32", "I", 4, 0, 0xFFFF_FFFF),
        ScalarType("i32", "i", 4, -0x8000_0000, 0x7FFF_FFFF),
        ScalarType("f32", "f", 4, -FLT_MAX, FLT_MAX, is_float=True),
    )
}
BOOL = ScalarType("bool", "B", 1, 0, 1)


def to_f32(value: float) -> float:
    """The float32 nearest to `value`, as a Python float (raises OverflowError past FLT_MAX)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


class EnumValue(NamedTuple):
    name: str
    value: int
    doc: str = ""


class EnumSpec(NamedTuple):
    name: str
    base: ScalarType
    values: tuple[EnumValue, ...]
    is_bits: bool
    is_open: bool
    doc: str = ""

    @property
    def known(self) -> frozenset[int]:
        return frozenset(v.value for v in self.values)

    @property
    def mask(self) -> int:
        """For bit sets: the OR of all defined bits."""
        return sum(1 << v.value for v in self.values) if self.is_bits else 0


class FieldSpec(NamedTuple):
    """A field of a record or message. `index` is relative to its record or message."""

    name: str
    kind: str  # "number" | "enum" | "bool" | "str" | "array"
    type_name: str
    index: int
    doc: str = ""
    unit: str = ""
    scalar: ScalarType | None = None  # number, enum (the base type), bool
    lo: int | float | None = None
    hi: int | float | None = None
    enum: EnumSpec | None = None
    max_len: int = 0  # str
    record: RecordSpec | None = None  # array
    count_min: int = 0
    count_max: int = 0
    optional: bool = False
    default: Any = None

    @property
    def min_size(self) -> int:
        if self.optional:
            return 0
        if self.kind == "str":
            return 1
        if self.kind == "array":
            assert self.record is not None
            return 1 + self.count_min * self.record.min_size
        assert self.scalar is not None
        return self.scalar.size

    @property
    def max_size(self) -> int:
        if self.kind == "str":
            return 1 + self.max_len
        if self.kind == "array":
            assert self.record is not None
            return 1 + self.count_max * self.record.max_size
        assert self.scalar is not None
        return self.scalar.size

    @property
    def width(self) -> int:
        """Number of flattened field indices this field occupies (itself plus its record's)."""
        return 1 + (len(self.record.fields) if self.record else 0)


class RecordSpec(NamedTuple):
    name: str
    fields: tuple[FieldSpec, ...]
    unique: FieldSpec | None = None
    doc: str = ""

    @property
    def min_size(self) -> int:
        return sum(f.min_size for f in self.fields)

    @property
    def max_size(self) -> int:
        return sum(f.max_size for f in self.fields)


class RuleSpec(NamedTuple):
    lhs: FieldSpec
    op: str
    rhs: FieldSpec

    def holds(self, lhs: float, rhs: float) -> bool:
        return lhs < rhs if self.op == "<" else lhs <= rhs


class FlatField(NamedTuple):
    """One entry of a message's flattened field list (the numbering used by ERROR.field)."""

    index: int
    path: str  # "joints" or "joints.q"
    spec: FieldSpec


class MessageSpec(NamedTuple):
    name: str
    id: int
    direction: str
    fields: tuple[FieldSpec, ...]
    rules: tuple[RuleSpec, ...] = ()
    doc: str = ""
    idempotent: bool = False  # a host may resend it after a timeout (not hashed)

    @property
    def min_payload(self) -> int:
        return sum(f.min_size for f in self.fields)

    @property
    def max_payload(self) -> int:
        return sum(f.max_size for f in self.fields)

    @property
    def flat_fields(self) -> tuple[FlatField, ...]:
        flat: list[FlatField] = []
        for f in self.fields:
            flat.append(FlatField(f.index, f.name, f))
            if f.record is not None:
                flat.extend(
                    FlatField(f.index + 1 + r.index, f"{f.name}.{r.name}", r)
                    for r in f.record.fields
                )
        return tuple(flat)

    def field_path(self, index: int | None) -> str | None:
        """Name of flattened field `index` ("joints.q"), None when out of range or None."""
        if index is None:
            return None
        for flat in self.flat_fields:
            if flat.index == index:
                return flat.path
        return None

    def accepted_by(self, receiver: str) -> bool:
        """Whether a `receiver` ("board", "host" or "any") accepts this message."""
        if receiver == "any" or self.direction == "both":
            return True
        return self.direction == f"to_{receiver}"


class Conventions(NamedTuple):
    """The schema's [conventions]: shared facts that change no byte on the wire."""

    counts_per_turn: int  # encoder counts per turn of a motor shaft
    at_target_counts: int  # the at_target band of a counter-driven joint, motor-shaft counts
    lift_axis_names: tuple[str, ...]  # INFO joint name of each lift axis, by index
    at_target_counts_lone_pwm: int  # ... of a pwm_pid joint without counter-drive
    at_target_counts_lone_position: int  # ... of a servo_position joint
    drive_stall_factor: int  # a MOTOR_DRIVE's stall time in multiples of stall_ms

    def at_target_band(self, servo_position: bool, counter_drive: bool) -> int:
        """The at_target band of a servo joint, motor-shaft counts: the firmware's
        `app::at_target_counts` (counter-drive counts only in PWM mode)."""
        if servo_position:
            return self.at_target_counts_lone_position
        return self.at_target_counts if counter_drive else self.at_target_counts_lone_pwm


class Schema(NamedTuple):
    name: str
    version: int
    crc: str
    max_frame_bytes: int
    constants: dict[str, int | float]
    enums: dict[str, EnumSpec]
    records: dict[str, RecordSpec]
    messages: dict[str, MessageSpec]
    conventions: Conventions
    hash: int
    by_id: dict[int, MessageSpec]
    path: Path | None = None

    header_bytes: int = HEADER_BYTES
    crc_bytes: int = CRC_BYTES

    @property
    def max_payload_bytes(self) -> int:
        return self.max_frame_bytes - self.header_bytes - self.crc_bytes

    @property
    def max_wire_bytes(self) -> int:
        """Longest frame on the wire: COBS adds one byte per 254 (at least one), plus the 0x00."""
        return self.max_frame_bytes + self.max_frame_bytes // 254 + 1 + 1

    @property
    def hash_hex(self) -> str:
        return f"0x{self.hash:08x}"

    @property
    def idempotent(self) -> frozenset[str]:
        """Names of the messages marked `idempotent`: safe to resend after a timeout."""
        return frozenset(name for name, spec in self.messages.items() if spec.idempotent)


NOT_HASHED_SECTIONS = ("conventions",)
NOT_HASHED_MESSAGE_KEYS = ("idempotent",)


def wire_document(document: dict[str, Any]) -> dict[str, Any]:
    """The parsed schema without what changes no byte on the wire (the hashed part)."""
    wire = {k: v for k, v in document.items() if k not in NOT_HASHED_SECTIONS}
    if "messages" in document:
        wire["messages"] = {
            name: {k: v for k, v in table.items() if k not in NOT_HASHED_MESSAGE_KEYS}
            for name, table in document["messages"].items()
        }
    return wire


def schema_hash(document: dict[str, Any]) -> int:
    """32-bit hash of the parsed schema: the first 4 bytes of SHA-256 over canonical JSON.

    Hashing the parsed document (not the file bytes) makes the hash blind to formatting,
    comments and line endings, and sensitive to every name, number and doc string of the
    wire format (`wire_document`: [conventions] and `idempotent` marks are left out).
    """
    import hashlib
    import json

    canonical = json.dumps(
        wire_document(document), sort_keys=True, separators=(",", ":"), ensure_ascii=True
    )
    return int.from_bytes(hashlib.sha256(canonical.encode("ascii")).digest()[:4], "big")


class _Loader:
    def __init__(self, doc: dict[str, Any]):
        self.doc = doc
        self.constants: dict[str, int | float] = {}
        self.enums: dict[str, EnumSpec] = {}
        self.records: dict[str, RecordSpec] = {}

    # -- helpers ---------------------------------------------------------------------
    def value(self, raw: Any, where: str) -> int | float:
        """A number, or the name of a constant (optionally with a leading minus)."""
        if isinstance(raw, bool):
            raise SchemaError(f"{where}: expected a number, got a bool")
        if isinstance(raw, int | float):
            return raw
        if isinstance(raw, str):
            negative = raw.startswith("-")
            name = raw[1:] if negative else raw
            if name not in self.constants:
                raise SchemaError(f"{where}: unknown constant {name!r}")
            number = self.constants[name]
            return -number if negative else number
        raise SchemaError(f"{where}: expected a number or a constant name, got {raw!r}")

    @staticmethod
    def check_name(name: str, where: str, *, prefixed: bool = False) -> None:
        """`prefixed`: the name only reaches C++ as a kCamelCase enumerator, so a
        keyword ("auto") is harmless there."""
        if not _NAME_RE.match(name):
            raise SchemaError(f"{where}: name {name!r} must be snake_case ASCII")
        if name in _CPP_RESERVED and not prefixed:
            raise SchemaError(f"{where}: name {name!r} is a C++ keyword")

    # -- sections --------------------------------------------------------------------
    def load_constants(self) -> None:
        for name, raw in self.doc.get("constants", {}).items():
            self.check_name(name, "constants")
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                raise SchemaError(f"constants.{name}: must be a number")
            self.constants[name] = raw

    def load_conventions(self) -> Conventions:
        table = self.doc.get("conventions", {})
        counts = table.get("counts_per_turn")
        bands = ("at_target_counts", "at_target_counts_lone_pwm", "at_target_counts_lone_position")
        for key in ("counts_per_turn", "drive_stall_factor", *bands):
            value = table.get(key)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise SchemaError(f"conventions.{key}: must be a positive integer")
        names = table.get("lift_axis_names")
        max_len = self.constants.get("max_name_len", 0)
        if not isinstance(names, list) or len(names) != self.constants.get("max_lift_axes"):
            raise SchemaError("conventions.lift_axis_names: one name per lift axis")
        for name in names:
            self.check_name(name, "conventions.lift_axis_names")
            if len(name) > max_len:
                raise SchemaError(f"conventions.lift_axis_names: {name!r} too long")
        band, lone_pwm, lone_position = (table[key] for key in bands)
        factor = table["drive_stall_factor"]
        return Conventions(counts, band, tuple(names), lone_pwm, lone_position, factor)

    def load_enums(self) -> None:
        for name, table in self.doc.get("enums", {}).items():
            where = f"enums.{name}"
            self.check_name(name, where)
            base = SCALARS.get(table.get("type", "u8"))
            if base is None or base.is_float:
                raise SchemaError(f"{where}: type must be an integer type")
            is_bits = bool(table.get("bits", False))
            values = []
            for entry in table.get("values", []):
                self.check_name(entry["name"], where, prefixed=True)
                value = entry["value"]
                if is_bits and not 0 <= value < base.size * 8:
                    raise SchemaError(
                        f"{where}.{entry['name']}: bit {value} does not fit {base.name}"
                    )
                if not is_bits and not base.lo <= value <= base.hi:
                    raise SchemaError(f"{where}.{entry['name']}: {value} does not fit {base.name}")
                values.append(EnumValue(entry["name"], value, entry.get("doc", "")))
            if not values:
                raise SchemaError(f"{where}: no values")
            if len({v.name for v in values}) != len(values) or len(
                {v.value for v in values}
            ) != len(values):
                raise SchemaError(f"{where}: duplicate names or values")
            self.enums[name] = EnumSpec(
                name,
                base,
                tuple(values),
                is_bits,
                is_bits or bool(table.get("open", False)),
                table.get("doc", ""),
            )

    def field(self, raw: dict[str, Any], index: int, where: str, in_record: bool) -> FieldSpec:
        name = raw.get("name", "")
        self.check_name(name, where)
        where = f"{where}.{name}"
        type_name = raw.get("type", "")
        common: dict[str, Any] = {
            "name": name,
            "type_name": type_name,
            "index": index,
            "doc": raw.get("doc", ""),
            "unit": raw.get("unit", ""),
        }
        unknown_keys = set(raw) - {
            "name",
            "type",
            "doc",
            "unit",
            "min",
            "max",
            "default",
            "count",
            "max_len",
        }
        if unknown_keys:
            raise SchemaError(f"{where}: unknown keys {sorted(unknown_keys)}")
        if type_name in SCALARS:
            scalar = SCALARS[type_name]
            lo = self.value(raw.get("min", scalar.lo), f"{where}.min")
            hi = self.value(raw.get("max", scalar.hi), f"{where}.max")
            if scalar.is_float:
                # Both sides compare float32 values against float32 limits.
                lo, hi = to_f32(float(lo)), to_f32(float(hi))
            elif not (float(lo).is_integer() and float(hi).is_integer()):
                raise SchemaError(f"{where}: integer field with fractional limits")
            else:
                lo, hi = int(lo), int(hi)
            if not scalar.lo <= lo <= hi <= scalar.hi:
                raise SchemaError(f"{where}: limits [{lo}, {hi}] outside {type_name} or reversed")
            spec = FieldSpec(kind="number", scalar=scalar, lo=lo, hi=hi, **common)
        elif type_name == "bool":
            spec = FieldSpec(kind="bool", scalar=BOOL, **common)
        elif type_name == "str":
            max_len = int(self.value(raw.get("max_len", 0), f"{where}.max_len"))
            if not 1 <= max_len <= 254:
                raise SchemaError(f"{where}: max_len must be 1..254")
            spec = FieldSpec(kind="str", max_len=max_len, **common)
        elif type_name in self.enums:
            enum = self.enums[type_name]
            spec = FieldSpec(kind="enum", scalar=enum.base, enum=enum, **common)
        elif type_name in self.records:
            if in_record:
                raise SchemaError(f"{where}: records cannot nest arrays")
            count = raw.get("count")
            if not (isinstance(count, list) and len(count) == 2):
                raise SchemaError(f"{where}: array fields need count = [min, max]")
            cmin, cmax = (int(self.value(c, f"{where}.count")) for c in count)
            if not 0 <= cmin <= cmax <= 255 or cmax == 0:
                raise SchemaError(f"{where}: count must satisfy 0 <= min <= max <= 255, max > 0")
            spec = FieldSpec(
                kind="array",
                record=self.records[type_name],
                count_min=cmin,
                count_max=cmax,
                **common,
            )
        else:
            raise SchemaError(f"{where}: unknown type {type_name!r}")
        if spec.kind not in ("number",) and ("min" in raw or "max" in raw):
            raise SchemaError(f"{where}: min/max only apply to numbers")
        if "default" in raw:
            if in_record:
                raise SchemaError(
                    f"{where}: record fields cannot be optional (append to the message)"
                )
            spec = self.with_default(spec, raw["default"], where)
        return spec

    def with_default(self, spec: FieldSpec, default: Any, where: str) -> FieldSpec:
        ok = {
            "number": lambda d: (
                isinstance(d, int | float) and not isinstance(d, bool) and spec.lo <= d <= spec.hi
            ),
            "bool": lambda d: isinstance(d, bool),
            "str": lambda d: d == "",
            "array": lambda d: d == [],
            "enum": lambda d: (
                isinstance(d, str)
                and spec.enum is not None
                and d in {v.name for v in spec.enum.values}
            ),
        }[spec.kind](default)
        if not ok:
            raise SchemaError(f"{where}: default {default!r} does not suit the field")
        if spec.kind == "number" and spec.scalar is not None and spec.scalar.is_float:
            default = to_f32(float(default))
        return spec._replace(optional=True, default=default)

    def load_records(self) -> None:
        for name, table in self.doc.get("records", {}).items():
            where = f"records.{name}"
            self.check_name(name, where)
            fields = tuple(
                self.field(raw, i, where, in_record=True)
                for i, raw in enumerate(table.get("fields", []))
            )
            if not fields:
                raise SchemaError(f"{where}: no fields")
            self.check_unique_names(fields, where)
            unique = None
            if "unique" in table:
                unique = next((f for f in fields if f.name == table["unique"]), None)
                if unique is None or unique.type_name != "u8":
                    raise SchemaError(f"{where}: unique must name a u8 field")
            self.records[name] = RecordSpec(name, fields, unique, table.get("doc", ""))

    @staticmethod
    def check_unique_names(fields: tuple[FieldSpec, ...], where: str) -> None:
        names = [f.name for f in fields]
        if len(set(names)) != len(names):
            raise SchemaError(f"{where}: duplicate field names")

    def message(self, name: str, table: dict[str, Any]) -> MessageSpec:
        where = f"messages.{name}"
        self.check_name(name, where)
        msg_id = table.get("id")
        if not isinstance(msg_id, int) or not 0 < msg_id < 0xFF:
            raise SchemaError(f"{where}: id must be 1..254")
        direction = table.get("dir")
        if direction not in DIRECTIONS:
            raise SchemaError(f"{where}: dir must be one of {DIRECTIONS}")
        fields: list[FieldSpec] = []
        next_index = 0
        for raw in table.get("fields", []):
            spec = self.field(raw, next_index, where, in_record=False)
            fields.append(spec)
            next_index += spec.width
        if next_index >= NO_FIELD:
            raise SchemaError(f"{where}: more than {NO_FIELD - 1} flattened fields")
        self.check_unique_names(tuple(fields), where)
        seen_optional = False
        for spec in fields:
            if seen_optional and not spec.optional:
                raise SchemaError(
                    f"{where}.{spec.name}: fields after an appended field need defaults"
                )
            seen_optional = seen_optional or spec.optional
        by_name = {f.name: f for f in fields}
        rules = []
        for rule in table.get("rules", []):
            lhs, rhs, op = (
                by_name.get(rule.get("lhs")),
                by_name.get(rule.get("rhs")),
                rule.get("op"),
            )
            if lhs is None or rhs is None or op not in RULE_OPS:
                raise SchemaError(f"{where}: bad rule {rule!r}")
            if lhs.kind != "number" or rhs.kind != "number" or lhs.type_name != rhs.type_name:
                raise SchemaError(f"{where}: rules compare two numbers of one type")
            rules.append(RuleSpec(lhs, op, rhs))
        idempotent = table.get("idempotent", False)
        if not isinstance(idempotent, bool) or (idempotent and direction == "to_host"):
            raise SchemaError(f"{where}: idempotent is a bool, for messages to the board")
        return MessageSpec(
            name, msg_id, direction, tuple(fields), tuple(rules), table.get("doc", ""), idempotent
        )


def _camel(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


def parse_schema(document: dict[str, Any], path: Path | None = None) -> Schema:
    """Check a parsed schema document and derive its specs."""
    proto = document.get("protocol", {})
    loader = _Loader(document)
    loader.load_constants()
    conventions = loader.load_conventions()
    loader.load_enums()
    loader.load_records()
    messages = {
        name: loader.message(name, table) for name, table in document.get("messages", {}).items()
    }

    version = proto.get("version")
    if not isinstance(version, int) or not 0 < version < 256:
        raise SchemaError("protocol.version must be 1..255")
    if proto.get("crc") != "CRC-32/ISO-HDLC":
        raise SchemaError("protocol.crc: only CRC-32/ISO-HDLC is implemented")
    max_frame = proto.get("max_frame_bytes")
    if not isinstance(max_frame, int) or not HEADER_BYTES + CRC_BYTES < max_frame <= 1024:
        raise SchemaError("protocol.max_frame_bytes must be 9..1024")

    by_id: dict[int, MessageSpec] = {}
    for spec in messages.values():
        if spec.id in by_id:
            raise SchemaError(
                f"messages.{spec.name}: id 0x{spec.id:02x} already used by {by_id[spec.id].name}"
            )
        by_id[spec.id] = spec
        if spec.max_payload > max_frame - HEADER_BYTES - CRC_BYTES:
            raise SchemaError(
                f"messages.{spec.name}: up to {spec.max_payload} payload bytes, "
                f"more than the {max_frame - HEADER_BYTES - CRC_BYTES} a frame holds"
            )
    type_names = [_camel(n) for n in (*loader.enums, *loader.records, *messages)]
    if len(set(type_names)) != len(type_names):
        raise SchemaError("enum, record and message names must differ once CamelCased")
    errors = loader.enums.get("error_code")
    missing = [
        c for c in FRAMING_ERROR_CODES if errors is None or c not in {v.name for v in errors.values}
    ]
    if missing:
        raise SchemaError(f"enums.error_code lacks {missing}")
    for frozen_name, frozen_id in (("hello", 0x01), ("info", 0x02)):
        if frozen_name not in messages or messages[frozen_name].id != frozen_id:
            raise SchemaError(f"messages.{frozen_name} must keep id 0x{frozen_id:02x}")
    info_prefix = [(f.name, f.type_name) for f in messages["info"].fields[:3]]
    if info_prefix != [
        ("protocol_version", "u8"),
        ("schema_hash", "u32"),
        ("firmware_version", "str"),
    ]:
        raise SchemaError(
            "messages.info must start with protocol_version, schema_hash, firmware_version"
        )

    return Schema(
        name=proto.get("name", ""),
        version=version,
        crc=proto["crc"],
        max_frame_bytes=max_frame,
        constants=loader.constants,
        enums=loader.enums,
        records=loader.records,
        messages=messages,
        conventions=conventions,
        hash=schema_hash(document),
        path=path,
        by_id=dict(sorted(by_id.items())),
    )


def load_schema(path: Path | str | None = None) -> Schema:
    """Read and check a schema file (the package's own schema.toml by default)."""
    import tomllib

    path = Path(path) if path is not None else SCHEMA_PATH
    with path.open("rb") as fh:
        document = tomllib.load(fh)
    return parse_schema(document, path)


@cache
def default_schema() -> Schema:
    cache_name = f"schema.{sys.implementation.cache_tag}.pickle"
    cache_file = Path(__file__).with_name("__pycache__") / cache_name
    return cached_schema(SCHEMA_PATH, cache_file)


def _sources_key(path: Path) -> tuple[tuple[int, int], ...]:
    """What a cached reading of `path` depends on: the file and this module (time, size)."""
    stats = (path.stat(), Path(__file__).stat())
    return tuple((st.st_mtime_ns, st.st_size) for st in stats)


def cached_schema(path: Path, cache_file: Path) -> Schema:
    """load_schema(path) through a pickled copy in `cache_file`, used while `path` and this
    module are unchanged, as Python uses its .pyc files (and written, like them, unless
    sys.dont_write_bytecode). Parsing the TOML costs more than the rest of `aha --help`."""
    import pickle

    key = _sources_key(path)
    with contextlib.suppress(OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError):
        with cache_file.open("rb") as fh:
            stored_key, schema = pickle.load(fh)
        if stored_key == key and isinstance(schema, Schema):
            return schema
    schema = load_schema(path)
    if not sys.dont_write_bytecode:
        with contextlib.suppress(OSError):
            cache_file.parent.mkdir(exist_ok=True)
            partial = cache_file.with_name(f"{cache_file.name}.{os.getpid()}")
            partial.write_bytes(pickle.dumps((key, schema), pickle.HIGHEST_PROTOCOL))
            os.replace(partial, cache_file)
    return schema


camel_case = _camel
