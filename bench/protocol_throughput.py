"""Host-link throughput: Python encode/decode rate and wire load per control tick.

    python -m aharobot.bench.protocol_throughput [--seconds 0.5] [--runs 5] [--rate 66]

Frames/s for encoding and decoding one TELEMETRY frame of a 6-joint arm board (12
servos), for:

- the codec (`encode_frame`, `FrameDecoder.feed`): generated per-message functions,
  validating every field;
- its reference, the field-by-field interpreter the codec falls back to
  (`Codec.encode_reference` / `decode_reference`, the codec before the generated path);
- the baseline: the `cobs` C extension, `zlib.crc32` and one precompiled `struct.Struct`
  for this frame's whole layout (derived from the schema for these array counts), no
  validation. Decoding is timed to a tuple of raw values and to the message objects
  (records included, enums left as ints); encoding from the message objects.

Each run times every case once, in turn, for `--seconds` each; printed are the median
frames/s with the lowest and highest of the same runs, and the codec's factor to the
baseline (medians). Then the bytes per tick on the wire against the link's capacity (8N1:
ten bit times per byte). A benchmark, not a test: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import math
import struct
import zlib
from collections.abc import Callable
from operator import attrgetter

from aharobot.bench.timing import Runs, calls_per_second, interleaved
from aharobot.protocol import Codec, FrameDecoder, Message, default_codec, encode_frame
from aharobot.protocol import messages as m
from aharobot.protocol.framing import CRC, HEADER
from cobs import cobs

DECODE = "decode: codec (FrameDecoder.feed)"
DECODE_REF = "decode: reference interpreter"
DECODE_OBJECTS = "decode: baseline, message objects"
DECODE_RAW = "decode: baseline, raw tuple"
ENCODE = "encode: codec (encode_frame)"
ENCODE_REF = "encode: reference interpreter"
ENCODE_BASE = "encode: baseline, from the objects"
ARM_MOTORS_PER_JOINT = (4, 4, 1, 1, 1, 1)  # two counter-driven joints, three wrist joints, gripper


def telemetry(joints: int, motors: int) -> m.Telemetry:
    return m.Telemetry(
        tick=123456,
        time_us=1851840000,
        status=m.BoardStatus.TORQUE,
        joints=[
            m.JointTelemetry(
                q=0.1 * i,
                q_s=0.1 * i + 0.01,
                v_s=-0.3,
                q_r=0.5,
                u_o=-12.5 * i,
                status=m.JointStatus.TORQUE_ON | m.JointStatus.MOVING,
                fault=0,
            )
            for i in range(joints)
        ],
        motors=[m.MotorPwm(pwm=(-1) ** i * (150 + i)) for i in range(motors)],
    )


def targets(joints: int) -> m.JointTargets:
    return m.JointTargets(targets=[m.JointTarget(joint=i, q_r=0.25 * i) for i in range(joints)])


class ReferenceCodec(Codec):
    """The codec with the field-by-field interpreter only (what the codec falls back to)."""

    def decode_payload(self, msg_id: int, payload: bytes | bytearray | memoryview) -> Message:
        return self.decode_reference(msg_id, payload)

    def encode_payload(self, message: Message, *, validate: bool = True) -> bytes:
        return self.encode_reference(message, validate=validate)


class Baseline:
    """One message shape framed with cobs + zlib.crc32 + a single precompiled struct.Struct.

    The layout is the message's fields in schema order with each array expanded to the
    message's own record count; nothing is validated and enums stay ints.
    """

    def __init__(self, message: Message):
        self.cls = type(message)
        self.msg_id, self.version = message.ID, message.CODEC.schema.version
        fmt = HEADER.format
        self.plan: list[tuple[str, type | None, int, Callable[[object], tuple]] | str] = []
        for f in message.SPEC.fields:
            if f.kind != "array":
                assert f.scalar is not None, "fixed-size fields only"
                fmt += f.scalar.fmt
                self.plan.append(f.name)
                continue
            assert f.record is not None
            items = getattr(message, f.name)
            names = [r.name for r in f.record.fields]
            fmt += "B" + "".join(r.scalar.fmt for r in f.record.fields if r.scalar) * len(items)
            rec_cls = type(items[0]) if items else None
            self.plan.append((f.name, rec_cls, len(names), _tuple_getter(names)))
        self.layout = struct.Struct(fmt)

    def decode_raw(self, wire: bytes) -> tuple:
        body = cobs.decode(wire[:-1])
        if zlib.crc32(body[:-4]) != CRC.unpack_from(body, len(body) - 4)[0]:
            raise ValueError("CRC mismatch")
        return self.layout.unpack_from(body)

    def decode_objects(self, wire: bytes) -> Message:
        values = self.decode_raw(wire)
        pos, args = 3, []  # after the header's version, id and sequence
        for step in self.plan:
            if isinstance(step, str):
                args.append(values[pos])
                pos += 1
                continue
            _, rec_cls, width, _ = step
            count = values[pos]
            pos += 1
            end = pos + count * width
            args.append([rec_cls(*values[p : p + width]) for p in range(pos, end, width)])
            pos = end
        return self.cls(*args)

    def encode(self, message: Message, seq: int) -> bytes:
        flat: list[object] = [self.version, self.msg_id, seq]
        for step in self.plan:
            if isinstance(step, str):
                flat.append(getattr(message, step))
                continue
            name, _, _, values_of = step
            items = getattr(message, name)
            flat.append(len(items))
            for item in items:
                flat.extend(values_of(item))
        body = self.layout.pack(*flat)
        return cobs.encode(body + CRC.pack(zlib.crc32(body))) + b"\x00"


def _factor(results: dict[str, Runs], numerator: str, denominator: str) -> float:
    return results[numerator].median / results[denominator].median


def _tuple_getter(names: list[str]) -> Callable[[object], tuple]:
    """The named attributes of an object as a tuple (attrgetter gives a bare value for one)."""
    getter = attrgetter(*names)
    return getter if len(names) > 1 else lambda item: (getter(item),)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=0.5, help="timing per case and run")
    parser.add_argument("--runs", type=int, default=5, help="runs (each times every case)")
    parser.add_argument("--rate", type=float, default=66.0, help="control ticks per second")
    parser.add_argument("--baud", type=int, default=921600, help="host link baud rate (8N1)")
    args = parser.parse_args(argv)

    arm = telemetry(len(ARM_MOTORS_PER_JOINT), sum(ARM_MOTORS_PER_JOINT))
    wire = encode_frame(arm, seq=1)
    reference = ReferenceCodec(default_codec().schema)
    arm_ref = reference.from_plain(reference.messages["telemetry"], default_codec().to_plain(arm))
    baseline = Baseline(arm)
    decoders = {"codec": FrameDecoder(receiver="host"), "ref": FrameDecoder(reference, "host")}
    # Every case must produce the same frame or message before it is timed.
    assert encode_frame(arm_ref, seq=1) == wire == baseline.encode(arm, 1)
    decoded = decoders["codec"].feed(wire)[0].message  # float32 values of arm's
    assert reference.to_plain(decoders["ref"].feed(wire)[0].message) == reference.to_plain(decoded)
    assert baseline.decode_objects(wire) == decoded

    def timed(work: Callable[[], object]) -> Callable[[], float]:
        return lambda: calls_per_second(work, args.seconds)

    cases = {
        DECODE: timed(lambda: decoders["codec"].feed(wire)),
        DECODE_REF: timed(lambda: decoders["ref"].feed(wire)),
        DECODE_OBJECTS: timed(lambda: baseline.decode_objects(wire)),
        DECODE_RAW: timed(lambda: baseline.decode_raw(wire)),
        ENCODE: timed(lambda: encode_frame(arm, seq=1)),
        ENCODE_REF: timed(lambda: encode_frame(arm_ref, seq=1)),
        ENCODE_BASE: timed(lambda: baseline.encode(arm, 1)),
    }
    results = interleaved(cases, max(1, args.runs))
    for decoder in decoders.values():
        assert decoder.counters.frames_ok > 1 and sum(decoder.counters.as_dict().values()) == (
            decoder.counters.frames_ok
        )

    print(
        f"Python codec, TELEMETRY of a 6-joint arm board (12 servos, {len(wire)} bytes on the "
        f"wire), one frame per call; {args.runs} runs of {args.seconds:g} s per case"
    )
    print(f"  {'case':36s} {'frames/s':>9s} {'us/frame':>8s}  runs: lowest..highest (spread)")
    for name, runs in results.items():
        print(
            f"  {name:36s} {runs.median:9,.0f} {1e6 / runs.median:8.1f}  "
            f"{runs.low:,.0f}..{runs.high:,.0f} ({runs.spread_percent:.0f} %)"
        )
    print("  factor (medians; above 1: the codec is slower):")
    for label, codec_case, base_case in (
        ("decode, to message objects", DECODE, DECODE_OBJECTS),
        ("decode, to a raw tuple", DECODE, DECODE_RAW),
        ("encode", ENCODE, ENCODE_BASE),
    ):
        print(f"    baseline / codec, {label:27s} {_factor(results, base_case, codec_case):5.2f}")
    for label, codec_case, ref_case in (
        ("decode", DECODE, DECODE_REF),
        ("encode", ENCODE, ENCODE_REF),
    ):
        print(f"    codec / reference, {label:27s} {_factor(results, codec_case, ref_case):5.2f}")

    capacity = args.baud / 10  # bytes/s: start bit, 8 data bits, stop bit
    per_tick = capacity / args.rate
    print(
        f"\nWire load at {args.rate:g} Hz on {args.baud} baud (8N1: {capacity:,.0f} B/s, "
        f"{per_tick:,.0f} B per tick)"
    )
    print(f"  {'frame':44s} {'payload':>7s} {'wire B':>7s} {'B/s':>8s} {'of link':>8s}")
    rows = (
        ("TELEMETRY, arm: 6 joints, 12 servos", arm),
        ("TELEMETRY, full board: 8 joints, 16 servos", telemetry(8, 16)),
        ("JOINT_TARGETS, 6 joints (host -> board)", targets(6)),
    )
    for name, message in rows:
        frame = encode_frame(message, seq=1)
        payload = len(message.CODEC.encode_payload(message))
        load = len(frame) * args.rate
        print(
            f"  {name:44s} {payload:7d} {len(frame):7d} {load:8,.0f} {100 * load / capacity:7.1f}%"
        )
    frame = len(wire)
    fits = math.floor(per_tick / frame)
    print(f"\n  one tick's share of the link holds {fits} arm telemetry frames;")
    print(f"  at one such frame per tick the link would carry {capacity / frame:,.0f} ticks/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
