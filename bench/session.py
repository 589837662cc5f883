"""A bench session: one board (real on a port, or the SIL firmware on simulated servos),
one joint, a reference streamed every tick and every tick's telemetry collected.

On a real board the board's clock paces the run: each TELEMETRY frame releases the next
target. On the simulator the session owns time: it streams a target, steps the firmware
one tick and goes on without waiting, so a run takes a fraction of real time; the
telemetry is drained from the link's queue afterwards, in chunks.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from aharobot.board import TELEMETRY_GAP_S, Board
from aharobot.errors import UsageError
from aharobot.link import Link
from aharobot.protocol import messages as m
from aharobot.units import RAD_PER_COUNT

CHUNK_TICKS = 1000  # telemetry drained every this many ticks (the queue holds more)
# A simulated board has sent its frames when its tick returns; only the link's reader
# thread still has to hand them over, which on a loaded host (a sweep on every core) can
# take longer than the real board's telemetry gap.
SIM_TELEMETRY_GAP_S = 30.0


@dataclass(frozen=True)
class SimSetup:
    """The simulated board of a --sim run: plant overrides (sim/params.py sections)."""

    backlash_deg: float | None = None
    friction_scale: float = 1.0
    seed: int = 0
    params_file: str | None = None
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    flip_servos: tuple[int, ...] = ()  # servo ids mounted the other way than the firmware assumes
    encoder_zeros: Mapping[int, int] = field(default_factory=dict)  # servo id -> count at joint 0
    tick_period_us: int | None = None  # the board's tick (None: the firmware's default)

    def params(self) -> Any:
        from aharobot.sim.params import default_params, load_params

        base = default_params()
        extra: dict[str, dict[str, Any]] = {k: dict(v) for k, v in self.overrides.items()}
        if self.backlash_deg is not None:
            extra.setdefault("backlash", {})["gap_deg"] = self.backlash_deg
        if self.friction_scale != 1.0:
            fr = extra.setdefault("friction", {})
            fr["static_Nm"] = base.friction.static_Nm * self.friction_scale
            fr["coulomb_Nm"] = base.friction.coulomb_Nm * self.friction_scale
        return load_params(self.params_file, overrides=extra)

    def board_spec(self, side: str = "left") -> Any:
        """The arm board's description with the flipped mounts and encoder zeros applied."""
        from aharobot.sim.spec import BoardSpec, arm_board_spec

        spec = arm_board_spec(side, self.seed)
        known = set(spec.servo_ids)
        unknown = (set(self.flip_servos) | set(self.encoder_zeros)) - known
        if unknown:
            raise UsageError(
                f"no servo {sorted(unknown)} on the simulated arm (ids {sorted(known)})"
            )
        joints = []
        for j in spec.joints:
            servos = tuple(
                dataclasses.replace(
                    s,
                    mount=-s.mount if s.servo_id in self.flip_servos else s.mount,
                    encoder_zero_counts=self.encoder_zeros.get(s.servo_id, s.encoder_zero_counts),
                )
                for s in j.servos
            )
            joints.append(dataclasses.replace(j, servos=servos))
        return BoardSpec(spec.name, tuple(joints), spec.seed)

    def label(self) -> str:
        """What a simulated figure must say about the plant it shows."""
        p = self.params()
        return (
            f"SIMULATED (SIL firmware, STS3215 model): backlash {p.backlash.gap_deg:.2f} deg, "
            f"static friction {p.friction.static_Nm:.3f} N m, "
            f"Coulomb {p.friction.coulomb_Nm:.3f} N m, seed {self.seed}"
        )


@dataclass
class Trace:
    """Every tick of one run. Positions in rad (joint frame), PWM in servo units."""

    joint: str
    counts_per_rad: float
    tick: np.ndarray
    time_us: np.ndarray
    q_r: np.ndarray
    q_s: np.ndarray
    v_s: np.ndarray
    q: np.ndarray
    u_o: np.ndarray
    status: np.ndarray
    fault: np.ndarray
    pwm: np.ndarray  # ticks x motors
    q_true: np.ndarray | None = None  # the simulated shaft (sim only)
    tick_s: float = 0.015
    base: float = 0.0  # joint position that counts are measured from

    @property
    def t_s(self) -> np.ndarray:
        return (self.tick - self.tick[0]) * self.tick_s

    def counts(self, q: np.ndarray) -> np.ndarray:
        return (q - self.base) * self.counts_per_rad

    @property
    def error_counts(self) -> np.ndarray:
        return (self.q_r - self.q) * self.counts_per_rad


class Session:
    """An open board for bench runs; use `Session.sim(...)` or `Session.port(...)`."""

    def __init__(self, board: Board, transport: Any = None, sil: Any = None) -> None:
        self.board = board
        self.transport = transport  # SilTransport in --sim mode
        self.sil = sil
        self._saved: dict[int, m.JointConfig] = {}

    @classmethod
    def sim(cls, setup: SimSetup | None = None, side: str = "left") -> Session:
        from aharobot.sil.sil_board import SilBoard
        from aharobot.sil.sil_transport import SilTransport
        from aharobot.sim.board import SimulatedBoard

        setup = setup or SimSetup()
        plant = SimulatedBoard(setup.board_spec(side), params=setup.params())
        tick = {} if setup.tick_period_us is None else {"tick_period_us": setup.tick_period_us}
        sil = SilBoard(plant, role="arm", name=f"{side}_arm", **tick)
        transport = SilTransport(sil)
        return cls(Board(Link(transport)), transport, sil)

    @classmethod
    def port(cls, port: str) -> Session:
        return cls(Board.open(port))

    @property
    def telemetry_gap_s(self) -> float:
        """How long to wait for a telemetry frame before the board counts as gone."""
        return SIM_TELEMETRY_GAP_S if self.transport is not None else TELEMETRY_GAP_S

    @property
    def simulated(self) -> bool:
        return self.transport is not None

    def close(self) -> None:
        try:
            self.restore()
        finally:
            self.board.close()
            if self.sil is not None:
                self.sil.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # -- configuration --------------------------------------------------------------------
    def check_joint(self, joint: str) -> None:
        names = self.board.info.joint_names
        if joint not in names:
            raise UsageError(f"unknown joint {joint!r} (this board has {', '.join(names)})")

    def configure(self, joint: str, **changes: Any) -> m.JointConfig:
        """Change JOINT_CONFIG fields of a joint (torque off first: mode changes need it);
        the original is put back by `restore()`."""
        self.check_joint(joint)
        config = self.board.joint_config(joint, refresh=True)
        self._saved.setdefault(config.joint, config)
        if not changes:
            return config
        if "mode" in changes and isinstance(changes["mode"], str):
            changes["mode"] = m.JointMode[changes["mode"].upper()]
        self.board.disable(joint)
        new = dataclasses.replace(config, **changes)
        self.board.set_joint_config(new)
        return new

    def restore(self) -> None:
        for index, config in self._saved.items():
            self.board.disable(index)
            self.board.set_joint_config(config)
        self._saved.clear()

    # -- runs -----------------------------------------------------------------------------
    def position(self, joint: str) -> float:
        """The joint's measured position now (rad)."""
        with self.board.link.queue("telemetry") as stream, self.board.telemetry_on(None):
            if self.transport is not None:
                self.transport.step()
            tel = self.board.next_telemetry(stream, self.telemetry_gap_s)
            return self.board.joint_states(tel)[joint].q

    def run(self, joint: str, offsets_counts: np.ndarray) -> Trace:
        """Stream base + offsets (encoder counts, one per tick) to the enabled joint and
        return every tick's telemetry. The base is the joint's position at the start,
        rounded to a whole count so that targets sit on the encoder grid."""
        self.check_joint(joint)
        board = self.board
        info = board.info.joint(joint)
        ratio = board.joint_config(joint).ratio
        counts_per_rad = ratio / RAD_PER_COUNT
        board.enable(joint)
        base = round(self.position(joint) * counts_per_rad) / counts_per_rad
        refs = base + np.asarray(offsets_counts, dtype=float) / counts_per_rad
        frames: list[Any] = []
        truth: list[float] = []
        with (
            board.link.queue("telemetry", maxsize=4 * CHUNK_TICKS) as stream,
            board.telemetry_on(None),
        ):
            if self.transport is not None:
                plant = self.sil.sim.plant
                for start in range(0, refs.size, CHUNK_TICKS):
                    chunk = refs[start : start + CHUNK_TICKS]
                    for q_r in chunk:
                        board.stream_targets({joint: float(q_r)})
                        self.transport.step()
                        truth.append(plant.joint_angle_rad(joint))
                    frames.extend(board.next_telemetry(stream, SIM_TELEMETRY_GAP_S) for _ in chunk)
            else:
                board.next_telemetry(stream)  # align with the board's ticks
                for q_r in refs:
                    board.stream_targets({joint: float(q_r)})
                    frames.append(board.next_telemetry(stream))
        return _trace(board, info, frames, counts_per_rad, base, truth or None)


def _trace(
    board: Board, info: Any, frames: list[Any], counts_per_rad: float, base: float,
    truth: list[float] | None,
) -> Trace:  # fmt: skip
    joints = [f.joints[info.index] for f in frames]
    pwm = np.array(
        [[p.pwm for p in f.motors[info.first_motor : info.first_motor + info.motor_count]]
         for f in frames],
        dtype=float,
    )  # fmt: skip

    def col(name: str) -> np.ndarray:
        return np.array([float(getattr(j, name)) for j in joints])

    return Trace(
        joint=info.name,
        counts_per_rad=counts_per_rad,
        tick=np.array([f.tick for f in frames], dtype=np.int64),
        time_us=np.array([f.time_us for f in frames], dtype=np.int64),
        q_r=col("q_r"), q_s=col("q_s"), v_s=col("v_s"), q=col("q"), u_o=col("u_o"),
        status=np.array([int(j.status) for j in joints]),
        fault=np.array([int(j.fault) for j in joints]),
        pwm=pwm,
        q_true=np.array(truth) if truth is not None else None,
        tick_s=board.info.tick_period_s,
        base=base,
    )  # fmt: skip


def counts_to_deg(counts: float | np.ndarray, counts_per_rad: float) -> Any:
    return np.degrees(np.asarray(counts) / counts_per_rad)


def counts_to_mm(counts: float | np.ndarray, counts_per_rad: float, radius_mm: float) -> Any:
    return np.asarray(counts) / counts_per_rad * radius_mm


