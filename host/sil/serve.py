"""Serve simulated boards behind pseudo-terminals, so the unmodified host connects to them.

Each board is the firmware compiled for the host in lockstep with the simulated servos
(`SilBoard`). Its host link is the master side of a pty; the slave side's path is what a
user passes to `aha --port`, exactly as the /dev/ttyUSB* of a real ESP32. The simulator
owns time: every period one firmware tick runs, paced against the wall clock by `speed`.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import random
import signal
import sys
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from aharobot.errors import UsageError

if TYPE_CHECKING:
    from .sil_board import SilBoard


class SimulatedDevice(Protocol):
    """What the server needs of a simulated board."""

    tick_period_us: int

    def write_host(self, data: bytes) -> None: ...
    def read_host(self) -> bytes: ...
    def step(self) -> None: ...


@dataclass
class PtyEndpoint:
    """One board's pty: we keep the slave open too, so a client closing it is no error."""

    master_fd: int
    slave_fd: int
    path: str
    link: Path | None = None

    @classmethod
    def open(cls, link: Path | None = None) -> PtyEndpoint:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: bytes pass unchanged
        os.set_blocking(master, False)
        endpoint = cls(master, slave, os.ttyname(slave))
        if link is not None:
            if link.is_symlink() or link.exists():
                if not link.is_symlink():
                    os.close(master)
                    os.close(slave)
                    raise FileExistsError(f"{link} exists and is not a symlink; not replacing it")
                link.unlink()
            link.symlink_to(endpoint.path)
            endpoint.link = link
        return endpoint

    def read(self) -> bytes:
        try:
            return os.read(self.master_fd, 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:  # EIO: no client has the slave open
            if exc.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> int:
        """Write what fits; like a USB serial bridge with no reader, the rest is dropped."""
        try:
            return os.write(self.master_fd, data)
        except BlockingIOError:
            return 0
        except OSError as exc:
            if exc.errno == errno.EIO:
                return 0
            raise

    def close(self) -> None:
        for fd in (self.master_fd, self.slave_fd):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self.link is not None and self.link.is_symlink():
            self.link.unlink()


class BoardServer:
    """Runs simulated boards and moves bytes between them and their ptys."""

    def __init__(
        self,
        devices: Sequence[tuple[str, SimulatedDevice]],
        links: Sequence[Path | None] = (),
    ) -> None:
        if not devices:
            raise ValueError("no boards to serve")
        self.names = [name for name, _ in devices]
        self.devices = [device for _, device in devices]
        padded = list(links) + [None] * (len(devices) - len(links))
        self.endpoints: list[PtyEndpoint] = []
        try:
            for link in padded:
                self.endpoints.append(PtyEndpoint.open(link))
        except BaseException:
            self.close()
            raise
        self.ticks = 0
        # Simulated time, and when each board's next tick is due: boards of different tick
        # periods (an arm at 15 ms, a lift at 5 ms) and periods changed at run time
        # (SET_TICK_RATE) each tick on their own period.
        self.time_us = 0
        self._due_us = [0] * len(self.devices)

    @property
    def period_us(self) -> int:
        """The shortest tick period of the boards now."""
        return min(device.tick_period_us for device in self.devices)

    def step(self) -> int:
        """Each board due now gets host bytes in, its tick, host bytes out; then the time
        moves on to the next tick due. Returns the simulated us it moved on."""
        now = self.time_us
        for k, (device, endpoint) in enumerate(zip(self.devices, self.endpoints, strict=True)):
            if self._due_us[k] > now:
                continue
            incoming = endpoint.read()
            if incoming:
                device.write_host(incoming)
            device.step()  # one tick and one tick period of the plant, the period it has now
            self._due_us[k] = now + device.tick_period_us
            outgoing = device.read_host()
            if outgoing:
                endpoint.write(outgoing)
        self.ticks += 1
        self.time_us = min(self._due_us)
        return self.time_us - now

    def run(self, speed: float = 1.0, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Step forever (until `should_stop`), `speed` simulated seconds per wall second;
        speed 0 runs as fast as the simulator can."""
        start = time.monotonic()
        while not should_stop():
            self.step()
            if speed > 0:
                due = start + self.time_us * 1e-6 / speed
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -1.0:  # far behind (machine busy): do not try to catch up
                    start += -delay

    def close(self) -> None:
        for endpoint in self.endpoints:
            endpoint.close()
        self.endpoints = []


def serve_forever(server: BoardServer, speed: float, out=sys.stdout) -> int:
    """Print each board's device path on its own line, run until SIGINT/SIGTERM."""
    stop = False

    def request_stop(signum: int, frame: object) -> None:
        nonlocal stop
        stop = True

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        for name, endpoint in zip(server.names, server.endpoints, strict=True):
            shown = f"{endpoint.path}" + (f" (link {endpoint.link})" if endpoint.link else "")
            print(f"{name}: {shown}", file=out, flush=True)
        server.run(speed, lambda: stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        server.close()
    print(f"stopped after {server.ticks} ticks", file=out, flush=True)
    return 0


BOARD_KINDS = ("arm", "left_arm", "right_arm", "head", "lift")


def _report_storage(name: str, board: SilBoard) -> SilBoard:
    """Says on stderr when the board's storage file could not be read (it was set aside)."""
    if board.storage.set_aside is not None:
        print(f"aha sim: {name}: unreadable storage file kept as {board.storage.set_aside}; "
              "the board starts from its defaults", file=sys.stderr, flush=True)
    return board


# `--rate-hz` periods are whole multiples of this, so boards of different rates still
# share a coarse base period (66.7 Hz: 15 ms, 400 Hz: 2.5 ms).
RATE_STEP_US = 500


def tick_period_of(rate_hz: float) -> int:
    """The tick period (us) of `--rate-hz`: 1 .. 1000 Hz, rounded to RATE_STEP_US."""
    if not 1.0 <= rate_hz <= 1000.0:
        raise UsageError(f"--rate-hz must be within 1 .. 1000, got {rate_hz:g}")
    return max(2 * RATE_STEP_US, round(1e6 / rate_hz / RATE_STEP_US) * RATE_STEP_US)


def make_board(kind: str, seed: int, storage_dir: Path | None,
               plant: Any = None, tick_period_us: int | None = None,
               ) -> tuple[str, SimulatedDevice]:  # fmt: skip
    """A simulated board by kind; its configuration slots persist in storage_dir if given.
    `plant` is a `bench.session.SimSetup` (friction, backlash, parameter file, servos
    mounted the other way) for the arm and head; None: the default plant.
    `tick_period_us` is the arm and head boards' tick (None: the firmware's default)."""
    from aharobot.sim.board import SimulatedBoard
    from aharobot.sim.spec import arm_board_spec, head_board_spec

    from .sil_board import SilBoard  # builds/loads the firmware library

    boot_id = random.getrandbits(32)  # like the ESP32's hardware RNG: every start differs
    tick: dict[str, Any] = {} if tick_period_us is None else {"tick_period_us": tick_period_us}
    params = plant.params() if plant is not None else None
    if kind in ("arm", "left_arm", "right_arm"):
        side = "right" if kind == "right_arm" else "left"
        name = f"{side}_arm"
        path = storage_dir / f"{name}.json" if storage_dir else None
        spec = plant.board_spec(side) if plant is not None else arm_board_spec(side, seed)
        sim = SimulatedBoard(spec, params=params)
        return name, _report_storage(name, SilBoard(sim, role="arm", name=name, boot_id=boot_id,
                                                    storage_path=path, **tick))
    if kind == "head":
        path = storage_dir / "head.json" if storage_dir else None
        sim = SimulatedBoard(head_board_spec(seed), params=params)
        return "head", _report_storage("head", SilBoard(sim, role="head", boot_id=boot_id,
                                                        storage_path=path, **tick))
    if kind == "lift":
        # Two simulated rails; each carriage starts somewhere above its switch and the
        # board homes both at start-up.
        from aharobot.sim.rail import SimRail

        rng = random.Random(seed)
        rails = [SimRail(start_mm=rng.uniform(100.0, 400.0)) for _ in range(2)]
        path = storage_dir / "lift.json" if storage_dir else None
        return "lift", _report_storage("lift", SilBoard.lift(rails, boot_id=boot_id,
                                                             storage_path=path))
    raise ValueError(f"unknown board {kind!r}; choose from {', '.join(BOARD_KINDS)}")


class _OneLineErrors(argparse.ArgumentParser):
    """A usage error is one line and exit code 2, as for every other aha command."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (`{self.prog} --help` explains)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineErrors(
        prog="aha sim",
        description="Serve simulated boards (the firmware compiled for this machine, driving "
        "simulated STS3215 servos) behind pseudo-terminals. Each board's device path is printed "
        "on its own line; connect to it as to a real board, e.g. `aha --port PATH status`. "
        "Runs until interrupted (Ctrl-C).",
        epilog="Examples:\n"
        "  aha sim --boards left_arm,head --link /tmp/aha-arm --link /tmp/aha-head\n"
        "  aha sim --rate-hz 200 --link /tmp/aha-arm",
    )
    parser.add_argument(
        "--boards", default="arm",
        help=f"comma-separated boards to serve ({', '.join(BOARD_KINDS)}; default: arm)",
    )
    parser.add_argument(
        "--robot", action="store_true",
        help="the whole robot: left_arm, right_arm, head and lift in lockstep (instead of "
        "--boards); with --base-channel also the base",
    )
    parser.add_argument(
        "--base-channel", metavar="CAN", help="with --robot: serve the simulated base's ODrive "
        "on this SocketCAN interface (a vcan, e.g. vcan0) for `aha robot --can-channel CAN`",
    )
    parser.add_argument(
        "--speed", type=float, default=1.0,
        help="simulated seconds per wall second (default 1: real time; 0: as fast as possible)",
    )
    parser.add_argument(
        "--link", action="append", type=Path, default=[], metavar="PATH",
        help="create a symlink PATH to a board's device (once per board, in --boards order)",
    )
    parser.add_argument("--seed", type=int, default=0, help="plant parameter spread seed")
    parser.add_argument(
        "--rate-hz", type=float, metavar="HZ",
        help="joint loop rate of the arm and head boards, e.g. 200 (a 5 ms tick; rounded to "
        "0.5 ms; default: the firmware's 66.7 Hz); SET_TICK_RATE changes it at run time",
    )
    plant = parser.add_argument_group("simulated plant (arm and head boards)")
    plant.add_argument("--params", metavar="TOML", help="plant parameter overrides (sim/params)")
    plant.add_argument("--backlash-deg", type=float, help="backlash gap per servo (0.95)")
    plant.add_argument("--friction-scale", type=float, default=1.0,
                       help="static and Coulomb friction x this (1.0)")  # fmt: skip
    plant.add_argument("--flip", metavar="IDS", default="",
                       help="arm servo ids mounted the other way than the firmware's defaults, "
                       "e.g. 10,11 (a mis-wired board)")  # fmt: skip
    parser.add_argument(
        "--storage", type=Path, metavar="DIR",
        help="keep each board's saved configuration in DIR across runs (default: in memory)",
    )
    return parser


def servo_ids(text: str) -> tuple[int, ...]:
    """`--flip IDS` of aha sim and aha calibrate: servo ids separated by commas."""
    try:
        return tuple(int(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise UsageError(f"--flip takes servo ids separated by commas, got {text!r}") from None


def plant_setup(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Any:
    """The plant options as a SimSetup (the bench's), or None for the default plant."""
    try:
        flip = servo_ids(args.flip)
    except UsageError as exc:
        parser.error(str(exc))
    if args.params is None and args.backlash_deg is None and args.friction_scale == 1.0 \
            and not flip:
        return None
    if args.friction_scale < 0 or (args.backlash_deg is not None and args.backlash_deg < 0):
        parser.error("--friction-scale and --backlash-deg must be >= 0")
    from aharobot.bench.session import SimSetup

    return SimSetup(backlash_deg=args.backlash_deg, friction_scale=args.friction_scale,
                    seed=args.seed, params_file=args.params, flip_servos=flip)  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.robot:
        from .robot_sim import BOARD_NAMES

        args.boards = ",".join(BOARD_NAMES)
    elif args.base_channel:
        parser.error("--base-channel goes with --robot")
    kinds = [k.strip() for k in args.boards.split(",") if k.strip()]
    if not kinds:
        parser.error("--boards: name at least one board")
    unknown = [k for k in kinds if k not in BOARD_KINDS]
    if unknown:
        choices = ", ".join(BOARD_KINDS)
        parser.error(f"--boards: unknown board {unknown[0]!r}; choose from {choices}")
    if len(args.link) > len(kinds):
        parser.error(f"--link given {len(args.link)} times for {len(kinds)} board(s)")
    if args.speed < 0:
        parser.error("--speed must be >= 0")
    if args.storage is not None:
        args.storage.mkdir(parents=True, exist_ok=True)
    plant = plant_setup(parser, args)
    try:
        period = None if args.rate_hz is None else tick_period_of(args.rate_hz)
        devices = [make_board(kind, args.seed, args.storage, plant, period) for kind in kinds]
    except (UsageError, KeyError, ValueError, OSError) as exc:
        # A bad parameter file or servo id: one line, exit 2.
        parser.error(str(exc).strip("'\""))
    names = [name for name, _ in devices]
    if len(set(names)) != len(names):
        parser.error(f"--boards: each board once ({', '.join(names)})")
    try:
        server = _robot_server(devices, args) if args.robot else BoardServer(devices, args.link)
    except (FileExistsError, OSError) as exc:
        print(f"aha sim: {exc}", file=sys.stderr)
        return 2
    return serve_forever(server, args.speed)


def _robot_server(devices: list[tuple[str, SimulatedDevice]], args: argparse.Namespace) -> Any:
    from .robot_sim import RobotServer

    base = None
    if args.base_channel:
        import can
        from aharobot.sim.wheeled_base import SimWheeledBase

        try:
            base = SimWheeledBase(can.Bus(interface="socketcan", channel=args.base_channel))
        except (can.CanError, OSError) as exc:
            raise OSError(f"--base-channel {args.base_channel}: {exc}") from None
        print(f"base: ODrive nodes 0,1 on socketcan {args.base_channel}", flush=True)
    return RobotServer(devices, args.link, base)


if __name__ == "__main__":
    sys.exit(main())
