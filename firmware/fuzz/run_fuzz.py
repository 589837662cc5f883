#!/usr/bin/env python3
"""Build the fuzzers with clang (ASan + UBSan), seed them from the golden vectors and
run each for a bounded time: the protocol targets, and the board target (the app on
the test fakes, driven by a script of host frames, servo behaviour and clock ticks).

    python firmware/fuzz/run_fuzz.py                 # 15 s per target (AHA_FUZZ_SECONDS)
    python firmware/fuzz/run_fuzz.py --seconds 300 --targets fuzz_frame_decoder

Exit status 0 when every target ran clean, 1 on a crash or a broken invariant (the
input is kept under <build>/artifacts/), 2 when clang or cmake is missing.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from aharobot.protocol.boards import default_boards
from aharobot.protocol.codec import default_codec
from aharobot.protocol.schema import default_schema
from cobs import cobs

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
VECTORS = REPO / "protocol" / "vectors"
DEFAULT_BUILD = REPO / "build" / "proto-fuzz"
TARGETS = ("fuzz_frame_decoder", "fuzz_message_codec", "fuzz_cobs", "fuzz_board")
RECEIVER_BYTE = {"board": 0, "host": 1, "any": 2}  # the frame decoder target's first byte
BOARD_HARNESS = Path(__file__).resolve().with_name("fuzz_board.cpp")
# fuzz_board's first byte: bit 0 head role (else arm); its next four the clock's base,
# here close to the 32-bit wrap so that every seed crosses it.
BOARD_ROLES = {"arm": 0, "head": 1}
BOARD_CLOCK_BASE = (0xFFFFFFFF - 2_000_000).to_bytes(4, "little")
# Servo ops below 128 pick the k-th servo of the board's table.
ARM_SERVOS = sum(len(joint.motors) for joint in default_boards()["arm"].joints)


@dataclass
class FuzzResult:
    target: str
    seconds: int
    returncode: int
    runs: int
    execs_per_sec: int
    new_units: int
    corpus_size: int
    log_tail: str = ""

    @property
    def clean(self) -> bool:
        return self.returncode == 0 and self.runs > 0


def missing_tools() -> list[str]:
    return [tool for tool in ("clang++", "cmake") if shutil.which(tool) is None]


def build(build_dir: Path = DEFAULT_BUILD, cmake_options: tuple[str, ...] = ()) -> Path:
    """Configure and build the fuzz targets (with extra -D options, e.g. coverage);
    returns the directory holding them."""
    configure = [
        "cmake",
        "-S",
        str(FIRMWARE),
        "-B",
        str(build_dir),
        "-DAHA_FUZZ=ON",
        "-DAHA_SANITIZE=ON",
        "-DCMAKE_CXX_COMPILER=clang++",
        "-DCMAKE_BUILD_TYPE=RelWithDebInfo",
        *cmake_options,
    ]
    jobs = str(os.cpu_count() or 2)
    for cmd in (configure, ["cmake", "--build", str(build_dir), "--target", "fuzzers", "-j", jobs]):
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{(done.stdout + done.stderr)[-4000:]}")
    return build_dir / "fuzz"


def golden() -> tuple[list[dict], dict, dict]:
    """The golden vectors: the good frames (and variants), rejects.json, reference.json."""
    frames = json.loads((VECTORS / "frames.json").read_text())
    rejects = json.loads((VECTORS / "rejects.json").read_text())
    reference = json.loads((VECTORS / "reference.json").read_text())
    return frames["frames"] + frames["variants"], rejects, reference


def seeds() -> dict[str, list[bytes]]:
    """Seed inputs per target, all taken from protocol/vectors/."""
    good, rejects, reference = golden()
    wires = [bytes.fromhex(v["wire"]) for v in good]
    decoder = [bytes([RECEIVER_BYTE["any"]]) + w for w in wires]
    decoder += [
        bytes([RECEIVER_BYTE[v["receiver"]]]) + bytes.fromhex(v["wire"]) for v in rejects["rejects"]
    ]
    decoder += [
        bytes([RECEIVER_BYTE[s["receiver"]]]) + bytes.fromhex(s["wire"]) for s in rejects["streams"]
    ]
    decoder.append(bytes([RECEIVER_BYTE["board"]]) + b"".join(wires))
    codec = [bytes([_message_id(v)]) + bytes.fromhex(v["payload"]) for v in good]
    bodies = [cobs.decode(w[:-1]) for w in wires]
    raw = [bytes.fromhex(v["raw"]) for v in reference["cobs"]]
    return {
        "fuzz_frame_decoder": decoder,
        "fuzz_message_codec": codec,
        "fuzz_cobs": bodies + raw,
        "fuzz_board": board_seeds(good, rejects),
    }


def board_ops() -> dict[str, int]:
    """fuzz_board's opcodes, read from its `enum class Op` (one owner of the numbers)."""
    source = BOARD_HARNESS.read_text()
    body = source[source.index("enum class Op") : source.index("};", source.index("enum class Op"))]
    names = re.findall(r"^\s*k(\w+)[,\s]", body, flags=re.MULTILINE)
    return {name: code for code, name in enumerate(names) if name != "Count"}


def fake_bus_ids() -> list[int]:
    """The servo ids on fuzz_board's fake bus, read from its `kBusIds`."""
    source = BOARD_HARNESS.read_text()
    found = re.search(r"kBusIds\[\]\s*=\s*\{([^}]*)\}", source)
    assert found is not None, "kBusIds not found in the harness"
    return [int(x) for x in found.group(1).split(",")]


class BoardScript:
    """fuzz_board's operations as bytes (the opcodes read from the harness)."""

    def __init__(self) -> None:
        self.op = board_ops()

    def message(self, vector: dict) -> bytes:
        return self.payload(_message_id(vector), bytes.fromhex(vector["payload"]))

    def payload(self, msg_id: int, payload: bytes) -> bytes:
        return bytes([self.op["Message"], msg_id, len(payload)]) + payload

    def raw_bytes(self, wire: bytes) -> bytes:
        return bytes([self.op["RawBytes"], len(wire)]) + wire

    def ticks(self, n: int) -> bytes:
        return bytes([self.op["Tick"], n - 1])

    def servo(self, index: int, *, deaf: bool = False, mute: bool = False) -> bytes:
        return bytes([self.op["ServoState"], index, int(deaf) | int(mute) << 1, 0])

    def head(self, role: str) -> bytes:
        return bytes([BOARD_ROLES[role]]) + BOARD_CLOCK_BASE + self.ticks(2)


def board_frames(good: list[dict]) -> list[dict]:
    """The golden frames a board accepts that fit an op (its length is one byte)."""
    messages = default_schema().messages
    return [
        v
        for v in good
        if messages[v["message"]].accepted_by("board") and len(bytes.fromhex(v["wire"])) < 256
    ]


def per_joint(vector: dict, role: str) -> list[tuple[int, bytes]]:
    """A golden frame that addresses joints, re-addressed to each joint of the role's
    default table (a per-motor list, MOTOR_DRIVE's PWMs, cut or repeated to the joint's
    motors; a joint mask also to all joints, last): (message id, payload) each."""
    fields = vector["fields"]
    joints = default_boards()[role].joints
    if "joint" in fields:
        variants = []
        for j, joint in enumerate(joints):
            plain = dict(fields, joint=j)
            if "pwm" in plain:
                pwms = fields["pwm"]
                plain["pwm"] = [pwms[i % len(pwms)] for i in range(len(joint.motors))]
            variants.append(plain)
    elif "joint_mask" in fields:
        masks = [1 << j for j in range(len(joints))] + [0xFF]
        variants = [dict(fields, joint_mask=mask) for mask in masks]
    else:
        return []
    codec = default_codec()
    cls = codec.messages[vector["message"]]
    return [
        (cls.SPEC.id, codec.encode_payload(codec.from_plain(cls, plain), validate=False))
        for plain in variants
    ]


def board_seeds(good: list[dict], rejects: dict) -> list[bytes]:
    """Scripts for fuzz_board: each golden frame to the board, as a message op and as raw
    bytes, after a few ticks with or without SET_TORQUE on, then ticks; each frame that
    addresses joints re-addressed to each joint; on the arm, every ordered pair of
    frames (those addressing joints sent to the last variant), alone and while a servo is
    away (deaf or mute) and back after them; the rejected frames as raw bytes; and one
    session of every frame in turn with the servos moving."""
    script = BoardScript()
    frames = board_frames(good)
    torque_on = script.message(next(v for v in good if v["name"] == "set_torque_all"))
    seeds = []
    for role in BOARD_ROLES:
        head = script.head(role)
        for vector in frames:
            wire = bytes.fromhex(vector["wire"])
            for prologue in (b"", torque_on + script.ticks(2)):
                seeds.append(head + prologue + script.message(vector) + script.ticks(8))
                seeds.append(head + prologue + script.raw_bytes(wire) + script.ticks(8))
            for msg_id, payload in per_joint(vector, role):
                seeds.append(head + script.payload(msg_id, payload) + script.ticks(8))
        session = bytes([script.op["Plant"], 1]) + torque_on
        session += b"".join(script.message(v) + script.ticks(4) for v in frames)
        seeds.append(head + session)
    head = script.head("arm")
    ops = [_last_joint(v, "arm", script) for v in frames]
    for k, (first, then) in enumerate(itertools.permutations(ops, 2)):
        seeds.append(head + first + script.ticks(2) + then + script.ticks(4))
        servo, deaf = k % ARM_SERVOS, (k // ARM_SERVOS) % 2 == 0
        away = script.servo(servo, deaf=deaf, mute=not deaf)
        seeds.append(
            head + torque_on + script.ticks(2) + away + first + script.ticks(1) + then
            + script.servo(servo) + script.ticks(8)
        )
    for reject in rejects["rejects"] + rejects["streams"]:
        wire = bytes.fromhex(reject["wire"])
        if reject["receiver"] == "board" and len(wire) < 256:
            seeds.append(head + script.raw_bytes(wire) + script.ticks(2))
    seeds.append(head + dropped_while_away(good, script, torque_on))
    return seeds


def dropped_while_away(good: list[dict], script: BoardScript, torque_on: bytes) -> bytes:
    """On the arm: wrist_yaw (joint 2, servo 12) on, servo 12 away through its torque off,
    then a JOINT_CONFIG that moves the joint to servo 20, and servo 12 back: the board owes
    it a torque off although the table no longer names it."""
    codec = default_codec()
    joint, servo_id, spare_id = 2, 12, 20
    # A servo operation's k from 128 picks the fake bus's servo k % (its servo count).
    ids = fake_bus_ids()
    by_bus_index = 128 + (ids.index(servo_id) - 128) % len(ids)
    off_cls = codec.messages["set_torque"]
    off_fields = {"joint_mask": 1 << joint, "enable": False}
    off = codec.encode_payload(codec.from_plain(off_cls, off_fields))
    wrist = next(v for v in good if v["name"] == "joint_config_wrist")
    motors = [dict(wrist["fields"]["motors"][0], servo_id=spare_id)]
    config_cls = codec.messages["joint_config"]
    config = codec.from_plain(config_cls, dict(wrist["fields"], joint=joint, motors=motors))
    return (
        torque_on + script.ticks(2) + script.servo(by_bus_index, deaf=True)
        + script.payload(off_cls.SPEC.id, off) + script.ticks(2)
        + script.payload(config_cls.SPEC.id, codec.encode_payload(config))
        + script.ticks(2) + script.servo(by_bus_index) + script.ticks(8)
    )  # fmt: skip


def _last_joint(vector: dict, role: str, script: BoardScript) -> bytes:
    addressed = per_joint(vector, role)
    return script.payload(*addressed[-1]) if addressed else script.message(vector)


def board_dictionary(good: list[dict]) -> list[bytes]:
    """libFuzzer dictionary of fuzz_board: whole operations (each golden frame as a
    message op, a servo going away and coming back, ticks), which mutations insert
    between the operations of an input."""
    script = BoardScript()
    entries = [script.message(v) for v in board_frames(good)]
    for index in range(ARM_SERVOS):
        away = [script.servo(index, deaf=True), script.servo(index, mute=True)]
        entries += [*away, script.servo(index)]
    entries += [script.ticks(1), script.ticks(8), bytes([script.op["Tick"], 0xFF])]
    return entries


def write_dictionary(path: Path, entries: list[bytes]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ['"' + "".join(f"\\x{b:02x}" for b in entry) + '"' for entry in entries]
    path.write_text("\n".join(lines) + "\n")
    return path


def _message_id(vector: dict) -> int:
    return cobs.decode(bytes.fromhex(vector["wire"])[:-1])[1]


def write_corpus(corpus_dir: Path, inputs: list[bytes]) -> None:
    corpus_dir.mkdir(parents=True, exist_ok=True)
    for i, data in enumerate(inputs):
        (corpus_dir / f"seed_{i:03d}").write_bytes(data)


def _stat(log: str, name: str) -> int:
    found = re.findall(rf"stat::{name}:\s+(\d+)", log)
    return int(found[-1]) if found else 0


def dictionaries() -> dict[str, list[bytes]]:
    """libFuzzer dictionaries per target (only fuzz_board has one)."""
    return {"fuzz_board": board_dictionary(golden()[0])}


def run_target(
    binary: Path, corpus_dir: Path, artifacts: Path, seconds: int, seed: int = 1
) -> FuzzResult:
    """Fuzzes one target for `seconds` from corpus_dir (which it grows), with its
    dictionary if it has one; a failing input goes to artifacts/."""
    artifacts.mkdir(parents=True, exist_ok=True)
    entries = dictionaries().get(binary.name)
    dict_args = []
    if entries:
        dict_path = write_dictionary(corpus_dir.parent / f"{binary.name}.dict", entries)
        dict_args.append(f"-dict={dict_path}")
    cmd = [
        str(binary),
        f"-max_total_time={seconds}",
        "-print_final_stats=1",
        f"-seed={seed}",
        "-timeout=10",
        "-rss_limit_mb=2048",
        "-max_len=2048",
        f"-artifact_prefix={artifacts}/{binary.name}-",
        *dict_args,
        str(corpus_dir),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=seconds + 120)
    log = done.stdout + done.stderr
    return FuzzResult(
        target=binary.name,
        seconds=seconds,
        returncode=done.returncode,
        runs=_stat(log, "number_of_executed_units"),
        execs_per_sec=_stat(log, "average_exec_per_sec"),
        new_units=_stat(log, "new_units_added"),
        corpus_size=sum(1 for _ in corpus_dir.iterdir()),
        log_tail="" if done.returncode == 0 else log[-6000:],
    )


def run(
    seconds: int, targets: tuple[str, ...] = TARGETS, build_dir: Path = DEFAULT_BUILD
) -> list[FuzzResult]:
    binaries = build(build_dir)
    seed_inputs = seeds()
    results = []
    for target in targets:
        corpus = build_dir / "corpus" / target
        write_corpus(corpus, seed_inputs[target])
        results.append(run_target(binaries / target, corpus, build_dir / "artifacts", seconds))
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--seconds", type=int, default=int(os.environ.get("AHA_FUZZ_SECONDS", "15"))
    )
    parser.add_argument("--targets", nargs="+", default=list(TARGETS), choices=TARGETS)
    parser.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD)
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args(argv)
    missing = missing_tools()
    if missing:
        print(
            f"cannot fuzz: {', '.join(missing)} not found (Debian: clang libclang-rt-dev)",
            file=sys.stderr,
        )
        return 2
    results = run(args.seconds, tuple(args.targets), args.build_dir)
    columns = ("seconds", 7), ("runs", 12), ("exec/s", 9), ("new", 6), ("corpus", 7)
    heading = " ".join(f"{name:>{width}s}" for name, width in columns)
    print(f"{'target':22s} {heading}  result")
    for r in results:
        print(
            f"{r.target:22s} {r.seconds:7d} {r.runs:12d} {r.execs_per_sec:9d} {r.new_units:6d} "
            f"{r.corpus_size:7d}  {'clean' if r.clean else 'FAILED'}"
        )
        if not r.clean:
            print(r.log_tail, file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=1))
    return 0 if all(r.clean for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
