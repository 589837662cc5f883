"""The whole robot: every board (found by probing serial ports with HELLO) and the
wheeled base, one joint namespace from the robot description.

    with Robot.connect(base=Base.open("socketcan", "can0")) as robot:
        robot.enable()
        robot.move({"left.shoulder": 0.3, "head.pan": -0.2, "right.lift": 0.4})
        robot.reach("left", pose([0.40, 0.35, 0.50]))     # a straight line of the tool
        robot.drive(0.2, 0.0, seconds=2.0)
        robot.status(); robot.estop()

    with Robot.simulated() as robot: ...                 # the same robot, simulated

Moves across boards are one stream: samples every arm tick to every board, ended with
one-shot targets. Time is the robot's timeline: the monotonic clock on hardware, the
simulator's clock in simulation (where streams and the base's loop run in lockstep).

No device paths are fixed: a board is known by the role and name it reports in INFO.
Ports probed: the system's serial ports (pyserial's list_ports), plus the entries of
AHA_PORTS (separated by the platform's path separator; globs allowed, such as the
pseudo-terminals of a simulator: AHA_PORTS=/tmp/aha-sim/*), plus AHA_PORT.
"""

from __future__ import annotations

import contextlib
import glob
import math
import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from aharobot.protocol import messages as m
from serial.tools import list_ports

from .board import NON_BLOCKING_FAULTS, Board, BoardInfo, JointInfo, JointState, flag_names
from .errors import AhaError, BoardFaultError, UnknownJointError, UsageError
from .link import DEFAULT_BAUD, DEFAULT_TIMEOUT_S, Link
from .units import PRISMATIC, REVOLUTE

if TYPE_CHECKING:
    from .base import Base, BaseStatus, Odometry
    from .kinematics import ArmKinematics, Description, JointStream, Limits

PROBE_TIMEOUT_S = 0.3
STREAM_PERIOD_S = 0.015  # one arm board tick: every board gets each sample
# A joint-space move is planned at this fraction of each joint's v_r and a_r: each board
# re-plans its own trapezoid (at the full v_r, a_r) towards every streamed sample, and
# with this headroom it keeps up with the stream instead of trailing it.
STREAM_LIMIT_FRACTION = 0.5
# "Arrived" after move(), reach() and park(): the trajectory done and each joint within
# this of its target.
# Wider than the boards' 3-count band: a lone wrist servo stops up to ~8 counts short on
# its static friction (no dither on single-servo joints), ~1 mm at the tool.
ARRIVAL_TOLERANCE = {REVOLUTE: math.radians(1.0), PRISMATIC: 0.001}
BASE_SETTLE_S = 3.0  # a controlled stop of the base may take this long
BASE_STILL_M_S = 0.002  # the base counts as still below these speeds
BASE_STILL_RAD_S = 0.005
# Where park() takes the arms and head: every joint at the description's zero (arms
# stretched forward, head level); the lifts stay where they are.
PARK_POSE = {
    f"{part}.{joint}": 0.0
    for part, joints in (
        ("left", ("shoulder", "elbow", "wrist_yaw", "wrist_pitch", "wrist_roll")),
        ("right", ("shoulder", "elbow", "wrist_yaw", "wrist_pitch", "wrist_roll")),
        ("head", ("pan", "tilt")),
    )
    for joint in joints
}


@dataclass(frozen=True)
class PortReport:
    """What one port said to HELLO: a board's INFO, or why not."""

    port: str
    description: str = ""
    info: BoardInfo | None = None
    problem: str | None = None  # one line when the port did not answer as a board


def candidate_ports() -> list[tuple[str, str]]:
    """(device, description) of every port worth probing, without duplicates."""
    seen: dict[str, str] = {}
    for port in sorted(list_ports.comports(), key=lambda p: p.device):
        description = port.description if port.description not in (None, "n/a") else ""
        seen.setdefault(port.device, description)
    extra = os.environ.get("AHA_PORTS", "")
    for pattern in filter(None, extra.split(os.pathsep)):
        matches = sorted(glob.glob(pattern)) if glob.has_magic(pattern) else [pattern]
        for path in matches:
            seen.setdefault(path, "from AHA_PORTS")
    if os.environ.get("AHA_PORT"):
        seen.setdefault(os.environ["AHA_PORT"], "from AHA_PORT")
    return list(seen.items())


def probe(
    port: str,
    description: str = "",
    *,
    timeout: float = PROBE_TIMEOUT_S,
    baudrate: int = DEFAULT_BAUD,
) -> PortReport:
    """Open `port`, send HELLO, close; never raises for a port that is not a board."""
    try:
        link = Link.open(port, baudrate=baudrate, timeout=timeout, retries=1)
    except AhaError as exc:
        return PortReport(port, description, problem=str(exc))
    try:
        board = Board(link, handshake=False)
        return PortReport(port, description, info=board.hello())
    except AhaError as exc:
        return PortReport(port, description, problem=str(exc))
    finally:
        link.close()


def probe_ports(
    ports: Iterable[str | tuple[str, str]] | None = None,
    *,
    timeout: float = PROBE_TIMEOUT_S,
    baudrate: int = DEFAULT_BAUD,
) -> list[PortReport]:
    """Probe ports in parallel (all candidate ports by default), in the order given."""
    items = [(p, "") if isinstance(p, str) else p for p in (ports or candidate_ports())]
    if not items:
        return []
    with ThreadPoolExecutor(max_workers=min(16, len(items))) as pool:
        return list(
            pool.map(
                lambda item: probe(item[0], item[1], timeout=timeout, baudrate=baudrate), items
            )
        )


@dataclass(frozen=True)
class RobotJoint:
    """A robot joint ("left.shoulder") and the board joint that drives it."""

    name: str
    board: str
    joint: str


@dataclass(frozen=True)
class BoardState:
    """One board at one telemetry tick: its status bits and its joints by robot name."""

    name: str
    role: str
    port: str
    flags: list[str]  # board status bits ("estop", "torque", ...), empty when all is well
    joints: dict[str, JointState]  # by robot joint name where it has one, else BOARD.JOINT

    @property
    def estopped(self) -> bool:
        return "estop" in self.flags

    @property
    def torque_off(self) -> bool:
        return all(not s.torque_on for s in self.joints.values())

    @property
    def stopped(self) -> bool:
        """E-stop latched and nothing driven: torque off, or on the lift board (whose
        stepper drivers stay energised to hold the carriages) no axis moving."""
        if self.role == "lift":
            return self.estopped and not any(s.moving for s in self.joints.values())
        return self.estopped and self.torque_off


@dataclass(frozen=True)
class RobotStatus:
    boards: dict[str, BoardState]
    base: BaseStatus | None
    problems: dict[str, str] = field(default_factory=dict)  # board or "base": why unread

    @property
    def all_stopped(self) -> bool:
        """Every board e-stopped (`BoardState.stopped`), the base e-stopped with both axes
        idle."""
        boards = all(b.stopped for b in self.boards.values())
        base = self.base is None or (
            self.base.estopped and all(w.state == "idle" for w in self.base.wheels)
        )
        return boards and base and not self.problems


@dataclass(frozen=True)
class ReachResult:
    arm: str
    target: Any  # 4x4 pose
    stream: JointStream
    q: Any  # the arm's measured joints at the end (lift first)
    tool: Any  # their forward kinematics

    @property
    def position_error_m(self) -> float:
        return float(((self.tool[:3, 3] - self.target[:3, 3]) ** 2).sum() ** 0.5)


class WallTimeline:
    """Time as the host sees it on real hardware: the monotonic clock, streams paced on
    the calling thread, the base's loop in its own thread."""

    def clock(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        time.sleep(max(0.0, seconds))

    def play(self, times: Sequence[float], send: Callable[[int], None],
             cancelled: Callable[[], bool] = lambda: False) -> None:
        start = time.monotonic()
        for k, t in enumerate(times):
            if cancelled():
                return
            delay = start + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            send(k)

    def run_base(self, base: Base) -> None:
        base.start()


class Robot:
    """Every board and the base, one joint namespace from the robot description.

    Boards are known by name (`robot["left_arm"]`); robot joints ("left.shoulder",
    "right.lift", "head.pan") by the description's drive table, and board joints as
    "BOARD.JOINT" ("left_arm.elbow") or "JOINT" when unique.
    """

    def __init__(
        self,
        boards: Iterable[Board],
        base: Base | None = None,
        *,
        description: Description | None = None,
        timeline: Any = None,
        sim: Any = None,
    ):
        self.boards: dict[str, Board] = {}
        for board in boards:
            if board.name in self.boards:
                raise UsageError(
                    f"two boards are named {board.name!r} ({self.boards[board.name].link.name} "
                    f"and {board.link.name}); give each board its own name"
                )
            self.boards[board.name] = board
        self.base = base
        self.timeline = timeline or WallTimeline()
        self.sim = sim  # the SimRobot behind a simulated robot
        self._description = description
        self._arms: dict[str, ArmKinematics] = {}
        self._base_running = False
        self._enabled_here = False  # __exit__ parks only a robot this object enabled
        self._cancel = threading.Event()  # set by estop(): a stream in progress stops

    # -- construction ----------------------------------------------------------------
    @classmethod
    def connect(
        cls,
        ports: Iterable[str] | None = None,
        *,
        timeout: float = PROBE_TIMEOUT_S,
        baudrate: int = DEFAULT_BAUD,
        base: Base | None = None,
        description: Description | None = None,
    ) -> Robot:
        """Connect to every port that answers HELLO (the candidate ports by default), and
        the base if given (`Base.open(...)`; the base is on CAN, not found by probing)."""
        candidates = list(ports) if ports is not None else [p for p, _ in candidate_ports()]

        def try_open(port: str) -> Board | None:
            try:
                board = Board.open(port, baudrate=baudrate, timeout=timeout, hello_retries=1)
            except AhaError:
                return None
            board.link.timeout = DEFAULT_TIMEOUT_S
            return board

        boards: list[Board] = []
        if candidates:
            with ThreadPoolExecutor(max_workers=min(16, len(candidates))) as pool:
                boards = [b for b in pool.map(try_open, candidates) if b is not None]
        try:
            return cls(boards, base, description=description)
        except BaseException:
            for board in boards:
                board.close()
            raise

    @classmethod
    def simulated(cls, seed: int = 0, *, speed: float = 0.0, base: bool = True) -> Robot:
        """The whole robot simulated in this process (`aharobot.sil.robot_sim.SimRobot`):
        four SIL boards and the base on one clock, lifts homed. `speed`: simulated
        seconds per wall second (0: as fast as it runs)."""
        from .sil.robot_sim import SimRobot

        sim = SimRobot(seed, speed=speed, base=base, start=False)
        try:
            sim.wait_homed()
            sim.start()
            boards = [Board(Link(t)) for t in sim.transports.values()]
            robot_base = None
            if sim.can_channel is not None:
                from .base import Base as BaseClass
                from .base.odrive_can import open_bus

                robot_base = BaseClass(open_bus("virtual", sim.can_channel),
                                       clock=sim.clock, sleep=sim.sleep)
        except BaseException:
            sim.close()
            raise
        return cls(boards, robot_base, timeline=sim, sim=sim)

    # -- names -----------------------------------------------------------------------
    @property
    def description(self) -> Description:
        if self._description is None:
            from .kinematics import load

            self._description = load()
        return self._description

    def arm(self, side: str) -> ArmKinematics:
        if side not in self._arms:
            from .kinematics import arm_kinematics

            self._arms[side] = arm_kinematics(side, self.description)
        return self._arms[side]

    @property
    def joints(self) -> dict[str, RobotJoint]:
        """Robot joints whose board is connected, from the description's drive table."""
        return {
            name: RobotJoint(name, d.board, d.joint)
            for name, d in self.description.drives().items()
            if d.board in self.boards
        }

    def robot_name(self, board: str, joint: str) -> str:
        for name, d in self.description.drives().items():
            if (d.board, d.joint) == (board, joint):
                return name
        return f"{board}.{joint}"

    def __getitem__(self, name: str) -> Board:
        try:
            return self.boards[name]
        except KeyError:
            known = ", ".join(self.boards) or "none found"
            raise UsageError(f"no board named {name!r} (boards: {known})") from None

    def by_role(self, role: str) -> list[Board]:
        return [b for b in self.boards.values() if b.info.role == role]

    def joint(self, path: str) -> tuple[Board, JointInfo]:
        """A robot joint ("left.elbow"), a board joint ("left_arm.elbow"), or "elbow" when
        exactly one board has a joint of that name."""
        drives = self.description.drives() if "." in path else {}
        if path in drives:
            drive = drives[path]
            return self[drive.board], self[drive.board].joint(drive.joint)
        if "." in path:
            board_name, joint_name = path.split(".", 1)
            if board_name not in self.boards and path.split(".")[0] in ("left", "right", "head"):
                known = sorted(self.joints) or ["none: no board of the description connected"]
                raise UnknownJointError(path, known)
            board = self[board_name]
            return board, board.joint(joint_name)
        hits = [(b, j) for b in self.boards.values() for j in b.info.joints if j.name == path]
        if len(hits) == 1:
            return hits[0]
        known = [f"{b.name}.{j.name}" for b in self.boards.values() for j in b.info.joints]
        if not hits:
            raise UnknownJointError(path, known)
        raise UsageError(f"joint {path!r} is on several boards: name it as BOARD.{path}")

    def _by_board(self, targets: Mapping[str, float]) -> dict[str, dict[str, float]]:
        out: dict[str, dict[str, float]] = {}
        for path, q in targets.items():
            board, info = self.joint(path)
            out.setdefault(board.name, {})[info.name] = float(q)
        return out

    # -- reading ---------------------------------------------------------------------
    def states(self, boards: Iterable[str] | None = None) -> dict[str, dict[str, JointState]]:
        """One telemetry reading of each board (all by default): {board: {joint: state}}."""
        names = list(boards) if boards is not None else list(self.boards)
        return {name: self[name].current_states() for name in names}

    def positions(self, joints: Iterable[str] | None = None) -> dict[str, float]:
        """Measured positions (rad, m) of robot joints (all connected ones by default)."""
        wanted = list(joints) if joints is not None else list(self.joints)
        located = {path: self.joint(path) for path in wanted}
        states = self.states({board.name for board, _ in located.values()})
        return {path: states[b.name][j.name].q for path, (b, j) in located.items()}

    def arm_joints(self, side: str) -> Any:
        """The arm's measured joints in the description's order (lift first), as an array."""
        import numpy as np

        arm = self.arm(side)
        names = [f"{side}.{n}" for n in arm.names]
        values = self.positions(names)
        return np.array([values[n] for n in names])

    def status(self) -> RobotStatus:
        """Every board's status bits and joints, and the base's, in one call; a board that
        does not answer is named in `problems` instead of raising."""
        boards: dict[str, BoardState] = {}
        problems: dict[str, str] = {}
        for name, board in self.boards.items():
            try:
                telemetry = board.current_telemetry()
            except AhaError as exc:
                problems[name] = str(exc)
                continue
            states = board.joint_states(telemetry)
            boards[name] = BoardState(
                name, board.info.role, board.link.name,
                flag_names(telemetry.status, m.BoardStatus),
                {self.robot_name(name, j): s for j, s in states.items()},
            )
        base_status = None
        if self.base is not None:
            try:
                base_status = self.base.status()
            except AhaError as exc:
                problems["base"] = str(exc)
        return RobotStatus(boards, base_status, problems)

    # -- power -----------------------------------------------------------------------
    def enable(self, boards: Iterable[str] | None = None) -> None:
        """Torque on every joint of the boards (all by default), after clearing faults;
        a base that drove before (then e-stopped, say) is armed again too."""
        for name in boards if boards is not None else self.boards:
            self[name].clear_fault()
            self[name].enable()
        if self.base is not None and self._base_running and boards is None:
            self.base.enable()
        self._cancel.clear()
        self._enabled_here = True

    def torque_off(self) -> None:
        """Torque off on the arm and head boards; the lift rails keep holding (a vertical
        carriage whose stepper is off would drop)."""
        for board in self.boards.values():
            if board.info.role != "lift":
                board.disable()

    def estop(self) -> list[str]:
        """E-stop every board and the base at once (a stream in progress stops first);
        returns the ones that could not be reached (each tried regardless)."""
        self._cancel.set()
        failed: list[str] = []
        for name, board in self.boards.items():
            try:
                board.estop()
            except AhaError:
                failed.append(name)
        if self.base is not None:
            try:
                self.base.estop()
            except AhaError:
                failed.append("base")
        return failed

    def clear(self) -> None:
        """Clear the e-stop and faults on every board (enable() then arms the boards and
        the base again)."""
        for board in self.boards.values():
            board.clear_fault()
        self._cancel.clear()

    # -- moves -----------------------------------------------------------------------
    def move(
        self,
        targets: Mapping[str, float],
        *,
        speed_scale: float = 1.0,
        wait: bool = True,
        timeout: float | None = None,
    ) -> float:
        """Move joints on any boards to `targets` (rad, m; robot or board joint names),
        all arriving together: one trapezoid of a path parameter, bounded by each joint's
        v_r and a_r (times STREAM_LIMIT_FRACTION and `speed_scale`), streamed to the
        boards every arm tick and ended with one-shot targets. With `wait`, returns once
        every joint settled in its band (NotSettledError otherwise). Returns the planned
        duration (s)."""
        import numpy as np

        from .kinematics import Trapezoid

        by_board = self._by_board(targets)
        states = self.states(by_board)
        starts: dict[str, dict[str, float]] = {}
        v_s = a_s = math.inf
        for name, joints in by_board.items():
            board = self[name]
            board_states = states[name]
            for joint, q in joints.items():
                board.check_target(joint, q)
                self._check_can_move(name, joint, board_states[joint])
                q0 = board_states[joint].q
                starts.setdefault(name, {})[joint] = q0
                distance = abs(q - q0)
                if distance > 0:
                    config = board.joint_config(joint)
                    scale = speed_scale * STREAM_LIMIT_FRACTION
                    v_s = min(v_s, scale * config.v_r / distance)
                    a_s = min(a_s, scale * config.a_r / distance)
        profile = Trapezoid(0.0, 1.0, 1.0) if math.isinf(v_s) else Trapezoid(1.0, v_s, a_s)
        count = max(1, math.ceil(profile.duration / STREAM_PERIOD_S))
        times = np.append(np.arange(count) * STREAM_PERIOD_S, profile.duration)
        s = profile.position(times)

        def sample(k: int) -> dict[str, dict[str, float]]:
            return {
                name: {j: starts[name][j] + float(s[k]) * (q - starts[name][j])
                       for j, q in joints.items()}
                for name, joints in by_board.items()
            }

        self._stream([sample(k) for k in range(len(times))], list(times))
        if wait:
            self._settle(by_board, timeout, ARRIVAL_TOLERANCE)
        return profile.duration

    def reach(
        self,
        side: str,
        target: Any,
        *,
        limits: Limits | None = None,
        wait: bool = True,
        timeout: float | None = None,
    ) -> ReachResult:
        """The tool of arm `side` to `target` (4x4 pose in the base frame) on a straight
        line from where the arm is (IK of the measured joints), streamed to the boards.
        Unreachable (one line: the reason) before anything moves."""
        import numpy as np

        arm = self.arm(side)
        states = self.states({d.board for d in arm.drives})
        for drive in arm.drives:
            self._check_can_move(drive.board, drive.joint, states[drive.board][drive.joint])
        # A joint read a hair beyond its limit (a lift on its home switch) starts the line
        # from the limit itself, or no solution would match the start.
        measured = [states[d.board][d.joint].q for d in arm.drives]
        q0 = np.clip(measured, arm.chain.lower, arm.chain.upper)
        stream = arm.linear_move(q0, target, limits)
        last = stream.by_board(len(stream.t) - 1)
        self._stream([stream.by_board(k) for k in range(len(stream.t))], list(stream.t))
        if wait:
            self._settle(last, timeout, ARRIVAL_TOLERANCE)
        q = self.arm_joints(side)
        return ReachResult(side, target, stream, q, arm.fk(q))

    def stream(self, targets: Mapping[str, float], *, one_shot: bool = False) -> None:
        """Position targets (rad, m; robot or board joint names) sent at once without
        waiting, one JOINT_TARGETS per board, as part of a stream (a teleoperation loop at
        30 Hz): each board's command watchdog holds its joints when the stream pauses for
        its timeout. `one_shot`: as one-shot targets instead, which end the stream (the
        boards run them to their end and hold, unwatched). Every target's limits are
        checked before anything is sent (LimitError); an e-stopped robot refuses
        (BoardFaultError); an ERROR a board sent for an earlier frame is raised here."""
        self._check_not_stopped()
        by_board = self._by_board(targets)
        for name, joints in by_board.items():
            for joint, q in joints.items():
                self[name].check_target(joint, q)
        self._send(by_board, one_shot=one_shot)

    def _send(self, by_board: Mapping[str, Mapping[str, float]], *, one_shot: bool) -> None:
        for name, joints in by_board.items():
            if one_shot:
                self[name].set_targets(joints, confirm=False)
            else:
                self[name].stream_targets(joints)

    def _check_not_stopped(self) -> None:
        if self._cancel.is_set():
            raise BoardFaultError("the robot is e-stopped; clear it and enable it first")

    def _check_can_move(self, board: str, joint: str, state: JointState) -> None:
        name = self.robot_name(board, joint)
        if state.fault & ~NON_BLOCKING_FAULTS:
            faults = ", ".join(flag_names(state.fault & ~NON_BLOCKING_FAULTS, m.JointFault))
            raise BoardFaultError(f"{name}: fault latched ({faults}); `aha robot clear` clears it")
        if not state.torque_on:
            raise BoardFaultError(f"{name}: torque is off; enable the robot first")
        if not state.status & m.JointStatus.HOMED:
            raise BoardFaultError(f"{name}: not homed yet (`aha home` on the lift board)")

    def _stream(self, samples: list[dict[str, dict[str, float]]], times: list[float]) -> None:
        """Samples as target streams at their times, then the last as one-shot targets
        (which end the streams: the boards hold there, their watchdogs quiet)."""
        self._check_not_stopped()
        last = len(samples) - 1

        def send(k: int) -> None:
            # the last at its time, not when this thread next runs: the watchdog waits
            self._send(samples[k], one_shot=k == last)

        self.timeline.play(times, send, self._cancel.is_set)
        if self._cancel.is_set():
            raise BoardFaultError("e-stop during the move")
        for name in samples[-1]:
            board = self[name]
            board.ping()  # the boards handle frames in order: an ERROR came before the PONG
            error = board._take_any_stream_error()
            if error is not None:
                raise board._targets_error(error)

    def _settle(
        self,
        by_board: Mapping[str, Mapping[str, float]],
        timeout: float | None,
        tolerance: Mapping[str, float] | None = None,
    ) -> None:
        """Wait until each board's joints settled: within `tolerance` by joint kind (the
        boards' own bands by default) and still; NotSettledError names the joints."""
        for name, joints in by_board.items():
            board = self[name]
            bands = None
            if tolerance is not None:
                bands = {j: tolerance[board.joint(j).kind] for j in joints}
            board.move_until_settled(joints, tolerance=bands, timeout=timeout)

    def park(self, *, torque_off: bool = True) -> None:
        """Arms and head to PARK_POSE (joint zero of the description), all arriving
        together, then torque off on the arm and head boards (the lifts hold)."""
        pose = {n: q for n, q in PARK_POSE.items() if n in self.joints}
        if pose:
            self.move(pose)
        if torque_off:
            self.torque_off()

    # -- the base --------------------------------------------------------------------
    def _need_base(self) -> Base:
        if self.base is None:
            raise UsageError("no base connected (give Robot.connect a Base)")
        return self.base

    def drive(self, v: float, w: float, seconds: float | None = None) -> Odometry:
        """The base at v (m/s forward) and w (rad/s counter-clockwise); the first call
        enables it and starts its loop. With `seconds`: for that long, then a controlled
        stop until the wheels are still. Returns the odometry."""
        base = self._need_base()
        if not self._base_running:
            base.enable()
            self.timeline.run_base(base)
            self._base_running = True
        base.drive(v, w)
        if seconds is not None:
            self.timeline.sleep(seconds)
            self.stop_base()
        return base.odometry()

    def stop_base(self, timeout: float = BASE_SETTLE_S) -> bool:
        """Controlled stop of the base; whether its wheels came to rest within `timeout`."""
        base = self._need_base()
        base.stop()
        end = self.timeline.clock() + timeout
        while self.timeline.clock() < end:
            odometry = base.odometry()
            if abs(odometry.v) < BASE_STILL_M_S and abs(odometry.w) < BASE_STILL_RAD_S:
                return True
            self.timeline.sleep(0.1)
        return False

    # -- closing ---------------------------------------------------------------------
    def close(self, *, park: bool = False) -> None:
        """Release every board (they hold their last targets unless `park`: park and
        torque off first), the base (stopped, both axes idle) and the simulator."""
        try:
            if park and not self._cancel.is_set():
                self.park()
        finally:
            if self._base_running and not self._cancel.is_set():
                with contextlib.suppress(AhaError):
                    self.stop_base()  # a controlled stop before the axes go idle
            if self.sim is not None:
                self.sim.stop()
            if self.base is not None:
                self.base.close()
            for board in self.boards.values():
                board.close()
            if self.sim is not None:
                self.sim.close()

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *_: object) -> None:
        """Leaving a with-block on a robot this object enabled: normally, park and torque
        off; on an exception or Ctrl-C, no motion: streams stop, torque off on the arms
        and head (the lifts hold). An e-stopped robot stays as it is. Then close()."""
        try:
            if self._enabled_here and not self._cancel.is_set():
                if exc_type is None:
                    self.park()
                else:
                    self._cancel.set()
                    self.torque_off()
        finally:
            self.close()
