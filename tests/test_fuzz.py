"""Coverage-guided fuzzing of the C++ firmware (libFuzzer, ASan + UBSan), bounded in time:
the protocol decoders, and the whole board (firmware/lib/app on the test fakes, with its
safety invariants checked after every operation; fuzz_board).

Each target runs for AHA_FUZZ_SECONDS (default 15 s), its corpus seeded from the golden
vectors. Without clang the test is skipped, unless AHA_REQUIRE_TOOLS=1 (CI), where a
missing tool fails it.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

RUNNER_PATH = Path(__file__).resolve().parents[1] / "firmware" / "fuzz" / "run_fuzz.py"


def _runner():
    spec = importlib.util.spec_from_file_location("aha_run_fuzz", RUNNER_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


runner = _runner()


@pytest.fixture(scope="module")
def fuzz_binaries() -> Path:
    missing = runner.missing_tools()
    if missing:
        message = f"fuzzing needs {', '.join(missing)} (Debian: clang, libclang-rt-14-dev)"
        if os.environ.get("AHA_REQUIRE_TOOLS") == "1":
            pytest.fail(message)
        pytest.skip(message)
    return runner.build()


def test_seeds_come_from_every_vector():
    seeds = runner.seeds()
    assert set(seeds) == set(runner.TARGETS)
    assert all(len(inputs) > 20 for inputs in seeds.values())


def test_board_scripts_use_the_harness_opcodes():
    ops = runner.board_ops()
    # The numbering is the harness's enum, read from its source.
    assert list(ops.values()) == list(range(len(ops)))
    assert {"Tick", "Message", "RawBytes", "ServoState", "Reset"} <= set(ops)
    script = runner.BoardScript()
    seeds = runner.seeds()["fuzz_board"]
    assert all(seed[5] == ops["Tick"] for seed in seeds)  # after the 5-byte header
    dictionary = runner.dictionaries()["fuzz_board"]
    assert script.ticks(1) in dictionary and script.servo(0, deaf=True) in dictionary


def test_board_seeds_drive_every_joint_of_the_arm():
    drives = [
        payload
        for vector in runner.board_frames(runner.golden()[0])
        if vector["message"] == "motor_drive"
        for _, payload in runner.per_joint(vector, "arm")
    ]
    joints = runner.default_boards()["arm"].joints
    assert len(drives) == len(joints)
    # joint, pwm count, one int16 per motor, the duration: consistent for each joint
    assert [(p[0], p[1], len(p)) for p in drives] == [
        (j, len(joint.motors), 2 + 2 * len(joint.motors) + 2) for j, joint in enumerate(joints)
    ]


@pytest.mark.parametrize("target", runner.TARGETS)
def test_fuzzer_runs_clean_for_its_time(fuzz_binaries, target, record_property):
    seconds = int(os.environ.get("AHA_FUZZ_SECONDS", "15"))
    corpus = runner.DEFAULT_BUILD / "corpus" / target
    runner.write_corpus(corpus, runner.seeds()[target])
    result = runner.run_target(
        fuzz_binaries / target, corpus, runner.DEFAULT_BUILD / "artifacts", seconds
    )
    record_property("fuzz_runs", result.runs)
    record_property("fuzz_execs_per_sec", result.execs_per_sec)
    print(
        f"{target}: {result.runs} runs in {seconds} s, {result.execs_per_sec} exec/s, "
        f"corpus {result.corpus_size}"
    )
    assert result.returncode == 0, f"{target} found a failure:\n{result.log_tail}"
    assert result.runs > 1000
