"""Generate the C++ side of the protocol from schema.toml (and the golden vectors).

    python -m aharobot.protocol.generate          write the generated files
    python -m aharobot.protocol.generate --check  exit 1 if any generated file is stale

Outputs (committed, marked generated):
    firmware/lib/proto/src/proto_schema.hpp           constants, enums, message structs
    firmware/test/test_proto_vectors/golden_vectors.hpp  the golden vectors for doctest
    firmware/lib/app/src/role_defaults.hpp         the role defaults, from boards.toml
    protocol/README.md                                 the message table between its markers
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .boards import JointLayout, RoleLayout, default_boards
from .schema import (
    CRC_BYTES,
    HEADER_BYTES,
    EnumSpec,
    FieldSpec,
    MessageSpec,
    RecordSpec,
    Schema,
    camel_case,
    load_schema,
    to_f32,
)

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent
SCHEMA_HEADER = Path("firmware/lib/proto/src/proto_schema.hpp")
VECTORS_HEADER = Path("firmware/test/test_proto_vectors/golden_vectors.hpp")
ROLE_DEFAULTS_HEADER = Path("firmware/lib/app/src/role_defaults.hpp")
VECTORS_DIR = PACKAGE_DIR / "vectors"
README = Path("protocol/README.md")
TABLE_BEGIN = "<!-- generated message table: begin -->"
TABLE_END = "<!-- generated message table: end -->"

CPP_TYPES = {
    "u8": "uint8_t",
    "i8": "int8_t",
    "u16": "uint16_t",
    "i16": "int16_t",
    "u32": "uint32_t",
    "i32": "int32_t",
    "f32": "float",
    "bool": "bool",
}


# -- literals ---------------------------------------------------------------------------------
def float_literal(value: float) -> str:
    """Shortest decimal that reads back as the same float32, with an f suffix."""
    value = to_f32(value)
    if value == 0.0:
        return "-0.0f" if math.copysign(1.0, value) < 0 else "0.0f"
    if value.is_integer() and abs(value) < 1e9:
        return f"{int(value)}.0f"
    for digits in range(1, 10):
        text = f"{value:.{digits}g}"
        if to_f32(float(text)) == value:
            break
    if "e" not in text and "." not in text:
        text += ".0"
    return text + "f"


def int_literal(value: int, type_name: str) -> str:
    if type_name.startswith("u"):
        return f"{value}u"
    if value == -(2**31):
        return "(-2147483647 - 1)"
    return str(value)


def literal(f: FieldSpec, value: Any) -> str:
    if f.kind == "bool":
        return "true" if value else "false"
    if f.kind == "enum":
        assert f.enum is not None
        if f.enum.is_bits or isinstance(value, int):
            if f.enum.is_bits:
                return int_literal(int(value), f.enum.base.name)
            return f"static_cast<{camel_case(f.enum.name)}>({int(value)})"
        return f"{camel_case(f.enum.name)}::k{camel_case(value)}"
    assert f.scalar is not None
    if f.scalar.is_float:
        return float_literal(float(value))
    return int_literal(int(value), f.scalar.name)


def cpp_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def comment_lines(text: str, indent: str = "") -> list[str]:
    return [f"{indent}// {line}" for line in text.splitlines() if line] if text else []


# -- schema header -----------------------------------------------------------------------------
def cpp_field_type(f: FieldSpec) -> str:
    if f.kind == "enum":
        assert f.enum is not None
        return CPP_TYPES[f.enum.base.name] if f.enum.is_bits else camel_case(f.enum.name)
    return CPP_TYPES[f.type_name]


def member_lines(f: FieldSpec) -> list[str]:
    note = f.doc
    if f.unit:
        note = f"[{f.unit}] {note}".strip()
    if f.kind == "enum" and f.enum is not None and f.enum.is_bits:
        note = f"{f.enum.name} bits. {note}".strip()
    if f.optional:
        note = f"{note} (appended: optional on the wire)".strip()
    lines = comment_lines(note, "  ")
    if f.kind == "str":
        lines.append(
            f"  char {f.name}[{f.max_len + 1}];  // NUL-terminated, at most {f.max_len} chars"
        )
    elif f.kind == "array":
        assert f.record is not None
        lines.append(f"  uint8_t {f.name}_count;")
        lines.append(f"  {camel_case(f.record.name)} {f.name}[{f.count_max}];")
    else:
        lines.append(f"  {cpp_field_type(f)} {f.name};")
    return lines


def visit_call(f: FieldSpec) -> str:
    opt = "true" if f.optional else "false"
    name = cpp_string(f.name)
    if f.kind == "number" or (f.kind == "enum" and f.enum is not None and f.enum.is_bits):
        ctype = cpp_field_type(f)
        if f.kind == "enum":
            assert f.scalar is not None
            lo, hi = f.scalar.lo, f.scalar.hi
            fallback = 0 if f.default is None else f.default
        else:
            lo, hi = f.lo, f.hi
            fallback = f.default if f.optional else (0.0 if ctype == "float" else 0)
        return (
            f"v.number(NumInfo<{ctype}>{{{f.index}, {name}, {literal(f, lo)}, {literal(f, hi)}, "
            f"{opt}, {literal(f, fallback)}}}, s.{f.name})"
        )
    if f.kind == "enum":
        assert f.enum is not None
        fallback = f.default if f.optional else f.enum.values[0].name
        is_open = "true" if f.enum.is_open else "false"
        return (
            f"v.enumeration(EnumInfo<{camel_case(f.enum.name)}>"
            f"{{{f.index}, {name}, {is_open}, {opt}, "
            f"{literal(f, fallback)}}}, s.{f.name})"
        )
    if f.kind == "bool":
        fallback = "true" if f.default else "false"
        return f"v.boolean(BoolInfo{{{f.index}, {name}, {opt}, {fallback}}}, s.{f.name})"
    if f.kind == "str":
        return f"v.text(TextInfo{{{f.index}, {name}, {f.max_len}u, {opt}}}, s.{f.name})"
    return (
        f"v.array(ArrayInfo{{{f.index}, {name}, {f.count_min}u, {f.count_max}u, {opt}}}, "
        f"s.{f.name}, s.{f.name}_count)"
    )


def visit_lines(fields: Iterable[FieldSpec]) -> list[str]:
    calls = [visit_call(f) for f in fields]
    if not calls:
        return ["  template <class V, class S>", "  static bool visit(V&, S&) { return true; }"]
    lines = ["  template <class V, class S>", "  static bool visit(V& v, S& s) {"]
    for i, call in enumerate(calls):
        prefix = "    return " if i == 0 else "        && "
        lines.append(prefix + call + (";" if i == len(calls) - 1 else ""))
    lines.append("  }")
    return lines


def enum_lines(spec: EnumSpec) -> list[str]:
    cname = camel_case(spec.name)
    base = CPP_TYPES[spec.base.name]
    lines = comment_lines(spec.doc)
    if spec.is_bits:
        lines.append(f"namespace {spec.name} {{")
        for v in spec.values:
            lines.extend(comment_lines(v.doc))
            lines.append(
                f"constexpr {base} k{camel_case(v.name)} = "
                f"0x{1 << v.value:0{spec.base.size * 2}x}u;"
            )
        lines.append(f"constexpr {base} kKnownMask = 0x{spec.mask:0{spec.base.size * 2}x}u;")
        lines.append(f"}}  // namespace {spec.name}")
        return lines
    kind = "open: unknown values pass" if spec.is_open else "closed: unknown values are rejected"
    lines.append(f"// ({kind})")
    lines.append(f"enum class {cname} : {base} {{")
    for v in spec.values:
        doc = f"  // {v.doc}" if v.doc else ""
        lines.append(f"  k{camel_case(v.name)} = {v.value},{doc}")
    lines.append("};")
    lines.append(f"template <>\nstruct EnumBase<{cname}> {{\n  using type = {base};\n}};")
    lines.append(f"constexpr bool is_known({cname} v) {{")
    lines.append("  switch (v) {")
    lines.extend(f"    case {cname}::k{camel_case(v.name)}:" for v in spec.values)
    lines.append("      return true;")
    lines.append("  }")
    lines.append("  return false;")
    lines.append("}")
    lines.append(f"constexpr const char* name_of({cname} v) {{")
    lines.append("  switch (v) {")
    for v in spec.values:
        lines.append(f"    case {cname}::k{camel_case(v.name)}:")
        lines.append(f'      return "{v.name}";')
    lines.append("  }")
    lines.append('  return "?";')
    lines.append("}")
    return lines


def record_lines(spec: RecordSpec) -> list[str]:
    cname = camel_case(spec.name)
    lines = comment_lines(spec.doc)
    lines.append(f"struct {cname} {{")
    for f in spec.fields:
        lines.extend(member_lines(f))
    lines.append("")
    if spec.unique is not None:
        lines.append("  // Records of one array must differ in this field.")
        lines.append("  static constexpr bool kHasKey = true;")
        lines.append(f"  static constexpr uint8_t kKeyField = {spec.unique.index};")
        lines.append(f"  static uint8_t key(const {cname}& r) {{ return r.{spec.unique.name}; }}")
    else:
        lines.append("  static constexpr bool kHasKey = false;")
        lines.append("  static constexpr uint8_t kKeyField = kNoField;")
        lines.append(f"  static uint8_t key(const {cname}&) {{ return 0; }}")
    lines.extend(visit_lines(spec.fields))
    lines.append("};")
    return lines


def rule_lines(spec: MessageSpec) -> list[str]:
    cname = camel_case(spec.name)
    if not spec.rules:
        return [f"  static uint8_t broken_rule(const {cname}&) {{ return kNoField; }}"]
    lines = [
        "  // Index of the lhs field of the first rule that fails, kNoField when all hold.",
        f"  static uint8_t broken_rule(const {cname}& m) {{",
    ]
    for rule in spec.rules:
        lines.append(
            f"    if (!(m.{rule.lhs.name} {rule.op} m.{rule.rhs.name})) return {rule.lhs.index};"
        )
    lines.append("    return kNoField;")
    lines.append("  }")
    return lines


def message_lines(spec: MessageSpec) -> list[str]:
    cname = camel_case(spec.name)
    direction = {"to_board": "kToBoard", "to_host": "kToHost", "both": "kBoth"}[spec.direction]
    lines = comment_lines(spec.doc)
    lines.append(f"struct {cname} {{")
    lines.append(f"  static constexpr MsgId kId = MsgId::k{cname};")
    lines.append(f"  static constexpr Direction kDirection = Direction::{direction};")
    lines.append(f"  static constexpr size_t kMinPayload = {spec.min_payload};")
    lines.append(f"  static constexpr size_t kMaxPayload = {spec.max_payload};")
    for f in spec.fields:
        lines.extend(member_lines(f))
    lines.append("")
    lines.extend(visit_lines(spec.fields))
    lines.extend(rule_lines(spec))
    lines.append("};")
    return lines


def constant_lines(schema: Schema) -> list[str]:
    lines = []
    for name, value in schema.constants.items():
        if isinstance(value, float):
            lines.append(f"constexpr float k{camel_case(name)} = {float_literal(value)};")
        else:
            lines.append(f"constexpr size_t k{camel_case(name)} = {value};")
    return lines


def convention_lines(schema: Schema) -> list[str]:
    conv = schema.conventions
    names = ", ".join(cpp_string(name) for name in conv.lift_axis_names)
    return [
        "// Encoder counts per turn of a motor shaft.",
        f"constexpr int32_t kCountsPerTurn = {conv.counts_per_turn};",
        "// joint_status.at_target: |q_r - q| within this many motor-shaft counts, of a",
        "// counter-driven joint, a pwm_pid joint without counter-drive, a servo_position joint.",
        f"constexpr int32_t kAtTargetCounts = {conv.at_target_counts};",
        f"constexpr int32_t kAtTargetCountsLonePwm = {conv.at_target_counts_lone_pwm};",
        f"constexpr int32_t kAtTargetCountsLonePosition = {conv.at_target_counts_lone_position};",
        "// A MOTOR_DRIVE's stall time, in multiples of the joint's stall_ms.",
        f"constexpr int32_t kDriveStallFactor = {conv.drive_stall_factor};",
        "// INFO joint name of each lift axis, by axis index.",
        f"constexpr const char* const kLiftAxisNames[kMaxLiftAxes] = {{{names}}};",
    ]


def schema_header(schema: Schema) -> str:
    messages = list(schema.messages.values())
    out: list[str] = [
        "// GENERATED from protocol/schema.toml by protocol/generate.py -- do not edit.",
        "// Regenerate: python -m aharobot.protocol.generate",
        "#pragma once",
        "",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "",
        '#include "proto_types.hpp"',
        "",
        "namespace aha {",
        "namespace proto {",
        "",
        f"constexpr uint8_t kProtocolVersion = {schema.version};",
        "// First 4 bytes of SHA-256 over the parsed schema; reported in INFO.",
        f"constexpr uint32_t kSchemaHash = 0x{schema.hash:08x}u;",
        "// Header: version u8, message id u8, sequence u16 LE.",
        f"constexpr size_t kHeaderBytes = {HEADER_BYTES};",
        f"constexpr size_t kCrcBytes = {CRC_BYTES};     // CRC-32/ISO-HDLC of header + payload, LE",
        "// Header + payload + CRC, before COBS.",
        f"constexpr size_t kMaxFrameBytes = {schema.max_frame_bytes};",
        f"constexpr size_t kMaxPayloadBytes = {schema.max_payload_bytes};",
        "// COBS worst case plus the 0x00 delimiter.",
        f"constexpr size_t kMaxWireBytes = {schema.max_wire_bytes};",
        "",
        "// Schema constants",
        *constant_lines(schema),
        "",
        "// Conventions: shared facts that change no byte on the wire (not in the hash)",
        *convention_lines(schema),
        "",
    ]
    for spec in schema.enums.values():
        out.extend(enum_lines(spec))
        out.append("")
    out.append("enum class MsgId : uint8_t {")
    out.extend(f"  k{camel_case(m.name)} = 0x{m.id:02x}," for m in messages)
    out.append("};")
    out.append("")
    for spec in schema.records.values():
        out.extend(record_lines(spec))
        out.append("")
    for spec in messages:
        out.extend(message_lines(spec))
        out.append("")
    out.append("// Any message, tagged by id.")
    out.append("struct Message {")
    out.append("  MsgId id;")
    out.append("  union Body {")
    out.extend(f"    {camel_case(m.name)} {m.name};" for m in messages)
    out.append("  } body;")
    out.append("};")
    out.append("")
    out.append(
        "// Calls f(body) with the active member of msg (const or not); f.unknown() for other ids."
    )
    out.append("template <class M, class F>")
    out.append("auto with_body(M& msg, F& f) -> decltype(f.unknown()) {")
    out.append("  switch (msg.id) {")
    for m in messages:
        out.append(f"    case MsgId::k{camel_case(m.name)}:")
        out.append(f"      return f(msg.body.{m.name});")
    out.append("  }")
    out.append("  return f.unknown();")
    out.append("}")
    out.append("")
    for m in messages:
        names = ", ".join(cpp_string(flat.path) for flat in m.flat_fields) or "nullptr"
        out.append(f"constexpr const char* const k{camel_case(m.name)}FieldNames[] = {{{names}}};")
    out.append("")
    out.append("constexpr MessageMeta kMessages[] = {")
    for m in messages:
        direction = {"to_board": "kToBoard", "to_host": "kToHost", "both": "kBoth"}[m.direction]
        out.append(
            f"    {{0x{m.id:02x}, {cpp_string(m.name)}, Direction::{direction}, {m.min_payload}, "
            f"{m.max_payload}, {len(m.flat_fields)}, k{camel_case(m.name)}FieldNames}},"
        )
    out.append("};")
    out.append(f"constexpr size_t kMessageCount = {len(messages)};")
    out.append("")
    out.append("constexpr const MessageMeta* find_message(uint8_t id) {")
    out.append("  for (const MessageMeta& meta : kMessages) {")
    out.append("    if (meta.id == id) return &meta;")
    out.append("  }")
    out.append("  return nullptr;")
    out.append("}")
    out.append("")
    out.append("}  // namespace proto")
    out.append("}  // namespace aha")
    return "\n".join(out) + "\n"


# -- role defaults header (boards.toml) ------------------------------------------------------
# JOINT_CONFIG fields that boards.toml gives per encoder count, and the keys it uses.
PER_COUNT = {"kp": "kp_per_count", "kp_near": "kp_near_per_count"}
IN_COUNTS = {"near_band": "near_band_counts", "tracking_limit": "tracking_limit_counts",
             "limit_margin": "limit_margin_counts"}  # fmt: skip


def joint_defaults_lines(schema: Schema, index: int, joint: JointLayout) -> list[str]:
    """One joint's default proto::JointConfig, its fields in schema order, three a line."""
    settings = joint.settings
    offset = settings["encoder_zero_counts"] * 2.0 * math.pi / schema.conventions.counts_per_turn
    values: dict[str, Any] = {
        **settings,
        "joint": index,
        "mode": joint.mode,
        "q_min": joint.q_min,
        "q_max": joint.q_max,
        "motors": [
            {"servo_id": m.servo_id, "mount": sign_name(m.mount), "bias": sign_name(m.bias),
             "offset": offset}
            for m in joint.motors
        ],
    }
    out = [f"    {{{cpp_string(joint.name)}, {{"]
    scalars: list[tuple[str, str]] = []
    for f in schema.messages["joint_config"].fields:
        if f.kind == "array":
            assert f.record is not None
            records = [
                "{" + ", ".join(literal(r, item[r.name]) for r in f.record.fields) + "}"
                for item in values[f.name]
            ]
            scalars.append((f"{len(records)}u", f"{f.name}_count"))
            out.extend(scalar_row(scalars))
            scalars = []
            out.append("      {")
            out.extend(f"          {record}," for record in records)
            out.append("      },")
        elif f.name in PER_COUNT:  # PWM per rad, as the firmware computes it from counts
            per_count = float_literal(settings[PER_COUNT[f.name]])
            scalars.append((f"{per_count} * kCountsPerRad", f.name))
        elif f.name in IN_COUNTS:  # rad, from encoder counts
            scalars.append((f"{float_literal(settings[IN_COUNTS[f.name]])} / kCountsPerRad",
                            f.name))  # fmt: skip
        else:
            scalars.append((literal(f, values[f.name]), f.name))
        if len(scalars) == 3:
            out.extend(scalar_row(scalars))
            scalars = []
    out.extend(scalar_row(scalars))
    out[-1] = out[-1].replace(",  //", "}},  //", 1)
    return out


def scalar_row(items: list[tuple[str, str]]) -> list[str]:
    if not items:
        return []
    return [f"      {', '.join(v for v, _ in items)},  // {', '.join(n for _, n in items)}"]


def sign_name(sign: int) -> str:
    return "positive" if sign > 0 else "negative"


def role_table_lines(schema: Schema, layout: RoleLayout) -> list[str]:
    name = f"k{camel_case(layout.role)}Joints"
    if not layout.joints:
        return [f"// {layout.role}: no servo joints.", f"constexpr size_t {name}Count = 0;"]
    out = [f"constexpr JointDefaults {name}[] = {{"]
    for index, joint in enumerate(layout.joints):
        out.extend(joint_defaults_lines(schema, index, joint))
    out.append("};")
    out.append(f"constexpr size_t {name}Count = {len(layout.joints)};")
    return out


def role_defaults_header(schema: Schema, boards: dict[str, RoleLayout]) -> str:
    out = [
        "// GENERATED from protocol/boards.toml by protocol/generate.py -- do not edit.",
        "// Regenerate: python -m aharobot.protocol.generate",
        "// The default joint table of each board role (app_config.cpp default_table).",
        "#pragma once",
        "",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "",
        '#include "fmath.hpp"',
        '#include "proto.hpp"',
        "",
        "namespace aha {",
        "namespace app {",
        "namespace role_defaults {",
        "",
        "using proto::JointMode;",
        "using proto::Sign;",
        "",
        "constexpr float kCountsPerRad = static_cast<float>(proto::kCountsPerTurn) / "
        "(2.0f * control::kPi);",
        "",
        "struct JointDefaults {",
        "  const char* name;",
        "  proto::JointConfig cfg;",
        "};",
        "",
    ]
    for layout in boards.values():
        out.extend(role_table_lines(schema, layout))
        out.append("")
    out += ["}  // namespace role_defaults", "}  // namespace app", "}  // namespace aha"]
    return "\n".join(out) + "\n"


# -- golden vectors header ------------------------------------------------------------------------
def byte_array(name: str, data: bytes) -> list[str]:
    if not data:
        return [f"const uint8_t {name}[1] = {{0}};  // empty"]
    rows = [", ".join(f"0x{b:02x}" for b in data[i : i + 12]) for i in range(0, len(data), 12)]
    return [f"const uint8_t {name}[] = {{", *(f"    {row}," for row in rows), "};"]


def fill_lines(
    schema: Schema, fields: tuple[FieldSpec, ...], plain: dict[str, Any], target: str
) -> list[str]:
    lines = []
    for f in fields:
        if f.name not in plain:
            continue
        value = plain[f.name]
        if f.kind == "array":
            assert f.record is not None
            lines.append(f"  {target}.{f.name}_count = {len(value)};")
            for i, item in enumerate(value):
                lines.extend(fill_lines(schema, f.record.fields, item, f"{target}.{f.name}[{i}]"))
        elif f.kind == "str":
            lines.append(f"  set_text({target}.{f.name}, {cpp_string(value)});")
        else:
            lines.append(f"  {target}.{f.name} = {literal(f, value)};")
    return lines


def fill_function(schema: Schema, name: str, message: str, plain: dict[str, Any]) -> list[str]:
    spec = schema.messages[message]
    lines = [
        f"inline void {name}(aha::proto::Message& m) {{",
        f"  m.id = aha::proto::MsgId::k{camel_case(message)};",
        f"  m.body.{message} = aha::proto::{camel_case(message)}{{}};",
        f"  auto& b = m.body.{message};",
    ]
    body = fill_lines(schema, spec.fields, plain, "b")
    lines.extend(body if body else ["  (void)b;"])
    lines.append("}")
    return lines


def code_literal(name: str | None) -> str:
    return f"ErrorCode::k{camel_case(name)}" if name else "ErrorCode::kNone"


def opt_u8(value: int | None) -> str:
    return "kNoField" if value is None else str(value)


def vectors_header(schema: Schema, vectors_dir: Path = VECTORS_DIR) -> str:
    frames = json.loads((vectors_dir / "frames.json").read_text())
    rejects = json.loads((vectors_dir / "rejects.json").read_text())
    reference = json.loads((vectors_dir / "reference.json").read_text())
    out = [
        "// GENERATED from protocol/vectors/*.json by protocol/generate.py -- do not edit.",
        "// The golden vectors, checked by these doctest suites and by the Python tests.",
        "#pragma once",
        "",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "",
        '#include "proto.hpp"',
        "",
        "namespace golden {",
        "",
        "using namespace aha::proto;",
        "",
        "template <size_t N>",
        "inline void set_text(char (&dst)[N], const char* src) {",
        "  size_t i = 0;",
        "  for (; src[i] != '\\0' && i + 1 < N; ++i) dst[i] = src[i];",
        "  dst[i] = '\\0';",
        "}",
        "",
        "struct FrameVector {",
        "  const char* name;",
        "  uint16_t seq;",
        "  const uint8_t* wire;",
        "  size_t wire_len;",
        "  const uint8_t* payload;",
        "  size_t payload_len;",
        "  void (*fill)(Message&);",
        "  bool canonical;  // encoding the message gives exactly these bytes",
        "};",
        "",
        "struct RejectVector {",
        "  const char* name;",
        "  Receiver receiver;",
        "  const uint8_t* wire;",
        "  size_t wire_len;",
        "  ErrorCode code;",
        "  bool has_header;",
        "  uint16_t seq;",
        "  uint8_t msg_id;",
        "  uint8_t field;",
        "  uint8_t index;",
        "};",
        "",
        "struct StreamEvent {",
        "  bool accepted;",
        "  ErrorCode code;  // kNone when accepted",
        "  uint16_t seq;",
        "  uint8_t msg_id;",
        "};",
        "",
        "struct BytesPair {",
        "  const uint8_t* raw;",
        "  size_t raw_len;",
        "  const uint8_t* encoded;",
        "  size_t encoded_len;",
        "};",
        "",
        "struct CrcCheck {",
        "  const uint8_t* data;",
        "  size_t len;",
        "  uint32_t crc;",
        "};",
        "",
    ]
    entries: list[str] = []
    for i, vec in enumerate(frames["frames"] + frames["variants"]):
        canonical = i < len(frames["frames"])
        out.extend(byte_array(f"kFrameWire{i}", bytes.fromhex(vec["wire"])))
        out.extend(byte_array(f"kFramePayload{i}", bytes.fromhex(vec["payload"])))
        out.extend(fill_function(schema, f"fill_frame{i}", vec["message"], vec["fields"]))
        out.append("")
        entries.append(
            f"    {{{cpp_string(vec['name'])}, {vec['seq']}, kFrameWire{i}, sizeof(kFrameWire{i}), "
            f"kFramePayload{i}, {len(bytes.fromhex(vec['payload']))}, fill_frame{i}, "
            f"{'true' if canonical else 'false'}}},"
        )
    out.append("const FrameVector kFrames[] = {")
    out.extend(entries)
    out.append("};")
    out.append("")
    entries = []
    for i, vec in enumerate(rejects["rejects"]):
        out.extend(byte_array(f"kRejectWire{i}", bytes.fromhex(vec["wire"])))
        receiver = {"board": "kBoard", "host": "kHost", "any": "kAny"}[vec["receiver"]]
        has_header = vec["seq"] is not None
        entries.append(
            f"    {{{cpp_string(vec['name'])}, Receiver::{receiver}, "
            f"kRejectWire{i}, sizeof(kRejectWire{i}), "
            f"{code_literal(vec['code'])}, {'true' if has_header else 'false'}, {vec['seq'] or 0}, "
            f"{vec['msg_id'] or 0}, {opt_u8(vec['field'])}, {opt_u8(vec['index'])}}},"
        )
    out.append("const RejectVector kRejects[] = {")
    out.extend(entries)
    out.append("};")
    out.append("")
    for s, stream in enumerate(rejects["streams"]):
        out.extend(byte_array(f"kStream{s}", bytes.fromhex(stream["wire"])))
        receiver = {"board": "kBoard", "host": "kHost", "any": "kAny"}[stream["receiver"]]
        out.append(f"constexpr Receiver kStream{s}Receiver = Receiver::{receiver};")
        out.append(f"const StreamEvent kStream{s}Events[] = {{")
        for ev in stream["events"]:
            accepted = ev["code"] is None
            out.append(
                f"    {{{'true' if accepted else 'false'}, {code_literal(ev['code'])}, "
                f"{ev['seq'] if ev['seq'] is not None else 0}, "
                f"{ev['msg_id'] if ev['msg_id'] is not None else 0}}},"
            )
        out.append("};")
        counters = stream["counters"]
        out.append(f"// counters after the stream: {', '.join(counters)}")
        out.append(
            f"const uint32_t kStream{s}Counters[] = "
            f"{{{', '.join(str(v) for v in counters.values())}}};"
        )
        out.append("")
    out.append(f"constexpr size_t kStreamCount = {len(rejects['streams'])};")
    out.append("")
    entries = []
    for i, vec in enumerate(reference["cobs"]):
        out.extend(byte_array(f"kCobsRaw{i}", bytes.fromhex(vec["raw"])))
        out.extend(byte_array(f"kCobsEncoded{i}", bytes.fromhex(vec["encoded"])))
        entries.append(
            f"    {{kCobsRaw{i}, {len(bytes.fromhex(vec['raw']))}, kCobsEncoded{i}, "
            f"{len(bytes.fromhex(vec['encoded']))}}},"
        )
    out.append("const BytesPair kCobs[] = {")
    out.extend(entries)
    out.append("};")
    out.append("")
    entries = []
    for i, vec in enumerate(reference["crc32"]):
        data = vec["ascii"].encode("ascii")
        out.extend(byte_array(f"kCrcData{i}", data))
        entries.append(f"    {{kCrcData{i}, {len(data)}, 0x{int(vec['crc'], 16):08x}u}},")
    out.append("const CrcCheck kCrcChecks[] = {")
    out.extend(entries)
    out.append("};")
    out.append("")
    out.append("}  // namespace golden")
    return "\n".join(out) + "\n"


# -- README message table -------------------------------------------------------------------------
def message_table(schema: Schema) -> str:
    rows = ["| id | message | direction | payload bytes | fields |", "|---|---|---|---|---|"]
    arrow = {"to_board": "host → board", "to_host": "board → host", "both": "both"}
    for spec in schema.by_id.values():
        parts = []
        for f in spec.fields:
            if f.kind == "array":
                assert f.record is not None
                inner = ", ".join(r.name for r in f.record.fields)
                parts.append(f"{f.name}[{f.count_min}..{f.count_max}] {{{inner}}}")
            else:
                parts.append(f.name)
        size = (
            f"{spec.min_payload}"
            if spec.min_payload == spec.max_payload
            else f"{spec.min_payload}-{spec.max_payload}"
        )
        rows.append(
            f"| 0x{spec.id:02x} | {spec.name.upper()} | {arrow[spec.direction]} | {size} | "
            f"{', '.join(parts) or '(empty)'} |"
        )
    return "\n".join(rows)


def readme_with_table(text: str, schema: Schema) -> str:
    start, end = text.find(TABLE_BEGIN), text.find(TABLE_END)
    if start < 0 or end < start:
        return text
    return text[: start + len(TABLE_BEGIN)] + "\n" + message_table(schema) + "\n" + text[end:]


# -- driver ----------------------------------------------------------------------------------------
def outputs(root: Path = REPO_ROOT, schema: Schema | None = None) -> dict[Path, str]:
    schema = schema or load_schema()
    result = {
        root / SCHEMA_HEADER: schema_header(schema),
        root / ROLE_DEFAULTS_HEADER: role_defaults_header(schema, default_boards()),
    }
    if (VECTORS_DIR / "frames.json").exists():
        result[root / VECTORS_HEADER] = vectors_header(schema)
    readme = root / README
    if readme.exists():
        result[readme] = readme_with_table(readme.read_text(), schema)
    return result


def stale_files(root: Path = REPO_ROOT) -> list[Path]:
    """Generated files whose content differs from what the generator would write now."""
    return [
        path
        for path, text in outputs(root).items()
        if not path.exists() or path.read_text() != text
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--check", action="store_true", help="only report stale files (exit 1)")
    parser.add_argument("--root", type=Path, default=REPO_ROOT, help="repository root")
    args = parser.parse_args(argv)
    if args.check:
        stale = stale_files(args.root)
        for path in stale:
            print(f"stale: {path.relative_to(args.root)}", file=sys.stderr)
        if stale:
            print("run: python -m aharobot.protocol.generate", file=sys.stderr)
        return 1 if stale else 0
    for path, text in outputs(args.root).items():
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
            print(f"wrote {path.relative_to(args.root)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
