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
import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from cobs import cobs

from aharobot.protocol.schema import default_schema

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


def build(build_dir: Path = DEFAULT_BUILD) -> Path:
    """Configure and build the fuzz targets; returns the directory holding them."""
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
    ]
    jobs = str(os.cpu_count() or 2)
    for cmd in (configure, ["cmake", "--build", str(build_dir), "--target", "fuzzers", "-j", jobs]):
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{(done.stdout + done.stderr)[-4000:]}")
    return build_dir / "fuzz"


def seeds() -> dict[str, list[bytes]]:
    """Seed inputs per target, all taken from protocol/vectors/."""
    frames = json.loads((VECTORS / "frames.json").read_text())
    rejects = json.loads((VECTORS / "rejects.json").read_text())
    reference = json.loads((VECTORS / "reference.json").read_text())
    good = frames["frames"] + frames["variants"]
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


def board_seeds(good: list[dict], rejects: dict) -> list[bytes]:
    """Scripts for fuzz_board: each golden frame to the board, as a message op and as raw
    bytes, after a few ticks with or without SET_TORQUE on, then ticks; the rejected
    frames as raw bytes; and one session of every frame in turn with the servos moving."""
    op = board_ops()
    messages = default_schema().messages
    to_board = [v for v in good if messages[v["message"]].accepted_by("board")]
    by_name = {v["name"]: v for v in good}

    def message(vector: dict) -> bytes:
        payload = bytes.fromhex(vector["payload"])
        return bytes([op["Message"], _message_id(vector), len(payload)]) + payload

    def raw_bytes(wire: bytes) -> bytes:
        return bytes([op["RawBytes"], len(wire)]) + wire

    def ticks(n: int) -> bytes:
        return bytes([op["Tick"], n - 1])

    torque_on = message(by_name["set_torque_all"])
    seeds = []
    for role in BOARD_ROLES.values():
        head = bytes([role]) + BOARD_CLOCK_BASE + ticks(2)
        # An op's length is one byte: longer frames stay out.
        short = [v for v in to_board if len(bytes.fromhex(v["wire"])) < 256]
        for vector in short:
            for prologue in (b"", torque_on + ticks(2)):
                seeds.append(head + prologue + message(vector) + ticks(8))
                seeds.append(head + prologue + raw_bytes(bytes.fromhex(vector["wire"])) + ticks(8))
        session = bytes([op["Plant"], 1]) + torque_on
        session += b"".join(message(v) + ticks(4) for v in short)
        seeds.append(head + session)
    arm = bytes([BOARD_ROLES["arm"]]) + BOARD_CLOCK_BASE + ticks(2)
    for reject in rejects["rejects"] + rejects["streams"]:
        wire = bytes.fromhex(reject["wire"])
        if reject["receiver"] == "board" and len(wire) < 256:
            seeds.append(arm + raw_bytes(wire) + ticks(2))
    return seeds




def _message_id(vector: dict) -> int:
    return cobs.decode(bytes.fromhex(vector["wire"])[:-1])[1]


def write_corpus(corpus_dir: Path, inputs: list[bytes]) -> None:
    corpus_dir.mkdir(parents=True, exist_ok=True)
    for i, data in enumerate(inputs):
        (corpus_dir / f"seed_{i:03d}").write_bytes(data)


def _stat(log: str, name: str) -> int:
    found = re.findall(rf"stat::{name}:\s+(\d+)", log)
    return int(found[-1]) if found else 0


def run_target(binary: Path, corpus_dir: Path, artifacts: Path, seconds: int) -> FuzzResult:
    artifacts.mkdir(parents=True, exist_ok=True)
    cmd = [
        str(binary),
        f"-max_total_time={seconds}",
        "-print_final_stats=1",
        "-seed=1",
        "-timeout=10",
        "-rss_limit_mb=2048",
        "-max_len=2048",
        f"-artifact_prefix={artifacts}/{binary.name}-",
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
