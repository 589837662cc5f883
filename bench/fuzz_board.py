"""Board fuzzer benchmark: a long fuzz_board run and the board code's line coverage.

Fuzzes firmware/fuzz/fuzz_board (the board application on the test fakes, ASan + UBSan)
from its golden-vector seeds for --seconds, then replays the grown corpus once through
a build instrumented for clang's source-based coverage and reports the line coverage of
firmware/lib/app and firmware/lib/control (llvm-profdata / llvm-cov, Debian's llvm-14).

Run: python -m aharobot.bench.fuzz_board --seconds 600 [--json out.json]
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

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "firmware" / "fuzz"))
import run_fuzz  # noqa: E402  (a script beside the fuzzers, not a package)

TARGET = "fuzz_board"
COVERED_DIRS = ("firmware/lib/app", "firmware/lib/control")
DEFAULT_BUILD = REPO / "build" / "fuzz-bench"


@dataclass
class Coverage:
    directory: str
    lines: int
    covered: int

    @property
    def percent(self) -> float:
        return 100.0 * self.covered / self.lines if self.lines else 0.0


@dataclass
class BoardFuzzReport:
    fuzz: run_fuzz.FuzzResult
    coverage: list[Coverage]


def llvm_tool(name: str) -> str:
    """llvm-<name>-14 (Debian's llvm-14), else an unversioned llvm-<name>."""
    for candidate in (f"llvm-{name}-14", f"llvm-{name}"):
        if shutil.which(candidate):
            return candidate
    raise SystemExit(f"cannot measure coverage: llvm-{name} not found (Debian: llvm-14)")


def line_coverage(binary: Path, corpus: Path, work: Path) -> list[Coverage]:
    """Replays every corpus input once through the coverage build; line totals per dir."""
    raw = work / "profraw"
    shutil.rmtree(raw, ignore_errors=True)
    env = dict(os.environ, LLVM_PROFILE_FILE=str(raw / "board-%p.profraw"))
    subprocess.run(
        [str(binary), "-runs=0", str(corpus)], env=env, capture_output=True, check=True
    )
    profile = work / "board.profdata"
    merge = [llvm_tool("profdata"), "merge", "-sparse", *map(str, raw.glob("*.profraw"))]
    subprocess.run([*merge, "-o", str(profile)], check=True)
    result = []
    for directory in COVERED_DIRS:
        report = subprocess.run(
            [llvm_tool("cov"), "report", str(binary), f"-instr-profile={profile}",
             str(REPO / directory)],
            capture_output=True, text=True, check=True,
        ).stdout
        result.append(_total_lines(directory, report))
    return result


def _total_lines(directory: str, report: str) -> Coverage:
    # TOTAL  regions missed cover  functions missed executed  lines missed cover ...
    total = next(line for line in report.splitlines() if line.startswith("TOTAL"))
    numbers = re.findall(r"(\d+(?:\.\d+)?)%?", total)
    lines, missed = int(numbers[6]), int(numbers[7])
    return Coverage(directory, lines, lines - missed)


def run(seconds: int, build_dir: Path, seed: int) -> BoardFuzzReport:
    binaries = run_fuzz.build(build_dir / "fuzz")
    corpus = build_dir / "corpus"
    shutil.rmtree(corpus, ignore_errors=True)
    run_fuzz.write_corpus(corpus, run_fuzz.seeds()[TARGET])
    result = run_fuzz.run_target(binaries / TARGET, corpus, build_dir / "artifacts", seconds, seed)
    if not result.clean:
        print(result.log_tail, file=sys.stderr)
    covered = run_fuzz.build(build_dir / "coverage", ("-DAHA_FUZZ_COVERAGE=ON",))
    coverage = line_coverage(covered / TARGET, corpus, build_dir)
    return BoardFuzzReport(result, coverage)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=int, default=600, help="fuzzing time (default 600)")
    parser.add_argument("--seed", type=int, default=1, help="libFuzzer's random seed")
    parser.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD)
    parser.add_argument("--json", type=Path, help="also write the report here")
    args = parser.parse_args(argv)
    if run_fuzz.missing_tools():
        print(f"cannot fuzz: {', '.join(run_fuzz.missing_tools())} not found", file=sys.stderr)
        return 2
    print(f"fuzzing {TARGET} for {args.seconds} s, then its coverage ...", flush=True)
    report = run(args.seconds, args.build_dir, args.seed)
    f = report.fuzz
    print(
        f"{TARGET}: {f.runs} runs in {f.seconds} s ({f.execs_per_sec} exec/s), "
        f"{f.new_units} new units, corpus {f.corpus_size}, {'clean' if f.clean else 'FAILED'}"
    )
    for c in report.coverage:
        print(f"  line coverage {c.directory}: {c.covered}/{c.lines} ({c.percent:.1f} %)")
    if args.json:
        args.json.write_text(json.dumps(asdict(report), indent=1))
    return 0 if f.clean else 1


if __name__ == "__main__":
    sys.exit(main())
