"""Python access to the firmware's control core (``firmware/lib/control``) through ctypes.

Every class here drives the real C++ objects in ``libaha_sil.so`` (see
``aharobot.sil.native``); no control logic is re-implemented in Python. Units follow the
firmware: rad, rad/s, rad/s^2, s; PWM in servo units (+-1000 = +-100 % duty); encoder
readings in raw counts (0..4095, -1 for a failed read).

A setter that the firmware rejects raises :class:`ControlError`, whose ``status`` names
the reason (``Status.NOT_FINITE``, ``Status.OUT_OF_RANGE``, ...); the object is then
exactly as it was before the call.
"""

from __future__ import annotations

import ctypes
import enum
from collections.abc import Sequence
from ctypes import (
    POINTER,
    Structure,
    c_bool,
    c_char_p,
    c_float,
    c_int8,
    c_int16,
    c_int32,
    c_uint8,
    c_uint16,
    c_uint32,
    c_void_p,
)
from typing import ClassVar

import numpy as np
from aharobot.protocol import default_schema

from .binding import Binding, NativeObject, StatusError

ABI_VERSION = 3
MAX_MOTORS = 4
COUNTS_PER_TURN = default_schema().conventions.counts_per_turn
RAD_PER_COUNT = 2.0 * np.pi / COUNTS_PER_TURN
PWM_DIRECTION_BIT = 0x400


class Status(enum.IntEnum):
    """Result codes of the control core (``aha::control::Status``)."""

    OK = 0
    NOT_FINITE = 1
    NEGATIVE = 2
    NOT_POSITIVE = 3
    OUT_OF_RANGE = 4
    BAD_RANGE = 5
    BAD_SIGN = 6
    BAD_COUNT = 7
    UNBALANCED = 8
    DISABLED = 9
    BUSY = 10
    NULL_POINTER = 11


class JointState(enum.IntEnum):
    """State of a :class:`JointController`."""

    DISABLED = 0
    ENABLING = 1
    ENABLED = 2


class MeasurementFlag(enum.IntFlag):
    """Why a joint measurement is invalid."""

    NONE = 0
    NO_VALID_MOTOR = 1
    SPREAD = 2


# ---- structs mirrored from the C++ headers ----------------------------------------


class PidGains(Structure):
    """``aha::control::PidGains``: kp PWM/rad, ki PWM/(rad*s), kd PWM*s/rad (on the
    measurement), d_filter_s s, band_rad rad (0: off), kp_band PWM/rad, band_stepped
    (u = kp * e outside the band instead of continuing from its edge)."""

    _fields_: ClassVar = [
        ("kp", c_float),
        ("ki", c_float),
        ("kd", c_float),
        ("d_filter_s", c_float),
        ("band_rad", c_float),
        ("kp_band", c_float),
        ("band_stepped", c_bool),
    ]


class PidTerms(Structure):
    """Terms of the last PID update, PWM."""

    _fields_: ClassVar = [
        ("p", c_float),
        ("i", c_float),
        ("d", c_float),
        ("u", c_float),
        ("saturated", c_bool),
    ]


class StictionLevelConfig(Structure):
    """``aha::control::StictionLevelConfig``: bounds PWM, rates PWM/s, still_s s, counts."""

    _fields_: ClassVar = [
        ("floor", c_float),
        ("ceiling", c_float),
        ("rise_per_s", c_float),
        ("fall_per_s", c_float),
        ("still_s", c_float),
        ("error_counts", c_float),
        ("motion_counts", c_float),
        ("mean_s", c_float),
    ]


class StallConfig(Structure):
    """``aha::control::StallConfig``: effort_pwm PWM (0: off), time_s s, motion_counts."""

    _fields_: ClassVar = [
        ("effort_pwm", c_float),
        ("time_s", c_float),
        ("motion_counts", c_float),
    ]


class JointConfig(Structure):
    """``aha::control::JointConfig``: everything a joint controller is configured with."""

    _fields_: ClassVar = [
        ("period_s", c_float),
        ("q_min", c_float),
        ("q_max", c_float),
        ("v_max", c_float),
        ("a_max", c_float),
        ("gains", PidGains),
        ("i_max", c_float),
        ("u_max", c_float),
        ("u_bias", c_float),
        ("u_dither", c_float),
        ("dither_period", c_uint8),
        ("n_motors", c_uint8),
        ("mount", c_int8 * MAX_MOTORS),
        ("bias", c_int8 * MAX_MOTORS),
        ("offset_counts", c_int16 * MAX_MOTORS),
        ("spread_limit_counts", c_uint16),
        ("dither_on", c_bool),
        ("counter_drive_on", c_bool),
        ("stiction_adapt", c_bool),
        ("reserved", c_uint8),
        ("stiction", StictionLevelConfig),
        ("stall", StallConfig),
        ("q_filter_s", c_float),
        ("hold_counts", c_float),
    ]

    def copy(self) -> JointConfig:
        """An independent copy."""
        out = JointConfig()
        ctypes.memmove(ctypes.byref(out), ctypes.byref(self), ctypes.sizeof(JointConfig))
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, JointConfig):
            return NotImplemented
        return bytes(self) == bytes(other)

    __hash__ = None  # type: ignore[assignment]


class JointTelemetry(Structure):
    """``aha::control::JointTelemetry``: the signals of one control tick."""

    _fields_: ClassVar = [
        ("tick", c_uint32),
        ("q_target", c_float),
        ("q_s", c_float),
        ("v_s", c_float),
        ("q", c_float),
        ("q_counts", c_float),
        ("u_o", c_float),
        ("u_d", c_float),
        ("u_p", c_float),
        ("u_i", c_float),
        ("u_dterm", c_float),
        ("u_lo", c_float),
        ("u_hi", c_float),
        ("u", c_float * MAX_MOTORS),
        ("pwm", c_int16 * MAX_MOTORS),  # signed duty per motor
        ("invalid_run", c_uint16),
        ("n_motors", c_uint8),
        ("n_used", c_uint8),
        ("meas_flags", c_uint8),
        ("state", c_uint8),
        ("valid", c_bool),
        ("fault", c_bool),
        ("saturated", c_bool),
        ("stalled", c_bool),
        ("stuck", c_bool),
        ("u_s", c_float),
        ("holding", c_bool),
    ]


class JointMeasurement(Structure):
    """``aha::control::JointMeasurement``."""

    _fields_: ClassVar = [
        ("q_rad", c_float),
        ("q_counts", c_float),
        ("spread_counts", c_float),
        ("n_used", c_uint8),
        ("flags", c_uint8),
        ("valid", c_bool),
    ]


class TrapInfo(Structure):
    """State of a trapezoid generator: command, target, limits, plan timing (s)."""

    _fields_: ClassVar = [
        ("q", c_float),
        ("v", c_float),
        ("target", c_float),
        ("v_max", c_float),
        ("a_max", c_float),
        ("duration", c_float),
        ("remaining", c_float),
        ("done", c_uint8),
    ]


_STRUCT_IDS: dict[int, type[Structure]] = {
    0: PidGains,
    1: PidTerms,
    2: JointConfig,
    3: JointTelemetry,
    4: JointMeasurement,
    5: TrapInfo,
}

# name: (restype, argtypes)
_F = c_float
_P = c_void_p
_U8 = c_uint8
_SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "aha_ctl_abi_version": (c_uint32, []),
    "aha_ctl_status_name": (c_char_p, [_U8]),
    "aha_ctl_struct_size": (c_uint32, [_U8]),
    "aha_trap_create": (_P, []),
    "aha_trap_destroy": (None, [_P]),
    "aha_trap_set_limits": (_U8, [_P, _F, _F]),
    "aha_trap_set_target": (_U8, [_P, _F]),
    "aha_trap_reset": (_U8, [_P, _F, _F]),
    "aha_trap_advance": (None, [_P, _F, POINTER(_F), POINTER(_F)]),
    "aha_trap_run": (c_uint32, [_P, _F, c_uint32, POINTER(_F), POINTER(_F)]),
    "aha_trap_get": (None, [_P, POINTER(TrapInfo)]),
    "aha_pid_create": (_P, []),
    "aha_pid_destroy": (None, [_P]),
    "aha_pid_set_gains": (_U8, [_P, POINTER(PidGains)]),
    "aha_pid_get_gains": (None, [_P, POINTER(PidGains)]),
    "aha_pid_set_period": (_U8, [_P, _F]),
    "aha_pid_period": (_F, [_P]),
    "aha_pid_set_integral_limit": (_U8, [_P, _F]),
    "aha_pid_integral_limit": (_F, [_P]),
    "aha_pid_reset": (None, [_P, _F]),
    "aha_pid_resync": (None, [_P, _F]),
    "aha_pid_update": (_F, [_P, _F, _F, _F, _F]),
    "aha_pid_terms": (None, [_P, POINTER(PidTerms)]),
    "aha_pid_integrator": (_F, [_P]),
    "aha_pid_proportional": (_F, [_P, _F]),
    "aha_dither_create": (_P, []),
    "aha_dither_destroy": (None, [_P]),
    "aha_dither_set_amplitude": (_U8, [_P, _F]),
    "aha_dither_set_period": (_U8, [_P, c_uint32]),
    "aha_dither_period": (c_uint32, [_P]),
    "aha_dither_set_enabled": (None, [_P, _U8]),
    "aha_dither_value": (_F, [_P, c_uint32]),
    "aha_dither_amplitude": (_F, [_P]),
    "aha_dither_enabled": (_U8, [_P]),
    "aha_mixer_create": (_P, []),
    "aha_mixer_destroy": (None, [_P]),
    "aha_mixer_configure": (_U8, [_P, _U8, POINTER(c_int8), POINTER(c_int8)]),
    "aha_mixer_set_u_max": (_U8, [_P, _F]),
    "aha_mixer_set_bias": (_U8, [_P, _F]),
    "aha_mixer_set_counter_drive": (None, [_P, _U8]),
    "aha_mixer_mix": (None, [_P, _F, _F, POINTER(_F)]),
    "aha_mixer_authority": (None, [_P, _F, POINTER(_F), POINTER(_F)]),
    "aha_mixer_linear_range": (None, [_P, _F, POINTER(_F), POINTER(_F)]),
    "aha_mixer_get": (
        None,
        [_P, POINTER(_U8), POINTER(c_int8), POINTER(c_int8), POINTER(_F), POINTER(_F),
         POINTER(_U8)],
    ),
    "aha_pwm_encode": (c_uint16, [_F]),
    "aha_pwm_encode_checked": (_U8, [_F, POINTER(c_uint16)]),
    "aha_pwm_decode": (_U8, [c_uint16, POINTER(c_int16)]),
    "aha_sensor_create": (_P, []),
    "aha_sensor_destroy": (None, [_P]),
    "aha_sensor_configure": (_U8, [_P, _U8, POINTER(c_int16), POINTER(c_int8), c_uint16]),
    "aha_sensor_measure": (None, [_P, POINTER(c_int32), _U8, POINTER(JointMeasurement)]),
    "aha_sensor_get": (
        None, [_P, POINTER(_U8), POINTER(c_int16), POINTER(c_int8), POINTER(c_uint16)]
    ),
    "aha_wrap_counts": (c_int32, [c_int32]),
    "aha_joint_create": (_P, []),
    "aha_joint_destroy": (None, [_P]),
    "aha_joint_default_config": (None, [POINTER(JointConfig)]),
    "aha_joint_validate": (_U8, [POINTER(JointConfig)]),
    "aha_joint_configure": (_U8, [_P, POINTER(JointConfig)]),
    "aha_joint_get_config": (None, [_P, POINTER(JointConfig)]),
    "aha_joint_set_target": (_U8, [_P, _F]),
    "aha_joint_set_gains": (_U8, [_P, POINTER(PidGains)]),
    "aha_joint_set_motion_limits": (_U8, [_P, _F, _F]),
    "aha_joint_set_position_limits": (_U8, [_P, _F, _F]),
    "aha_joint_set_dither": (_U8, [_P, _F, _U8]),
    "aha_joint_set_counter_drive": (_U8, [_P, _F, _U8]),
    "aha_joint_set_u_max": (_U8, [_P, _F]),
    "aha_joint_set_period": (_U8, [_P, _F]),
    "aha_joint_enable": (None, [_P]),
    "aha_joint_disable": (None, [_P]),
    "aha_joint_state": (_U8, [_P]),
    "aha_joint_step": (None, [_P, POINTER(c_int32), _U8, POINTER(JointTelemetry)]),
    "aha_joint_telemetry": (None, [_P, POINTER(JointTelemetry)]),
    "aha_joint_trajectory": (None, [_P, POINTER(TrapInfo)]),
    "aha_joint_integrator": (_F, [_P]),
}


_BINDING = Binding(
    _SIGNATURES,
    abi=("aha_ctl_abi_version", ABI_VERSION),
    struct_sizes=[("aha_ctl_struct_size", (which,), s) for which, s in _STRUCT_IDS.items()],
)
_lib = _BINDING.library


class ControlError(StatusError, statuses=Status, named_by=(_BINDING, "aha_ctl_status_name")):
    """A setter of the control core rejected its input; nothing was changed."""


_check = ControlError.check


def _gains_with(gains: PidGains, fields: dict[str, float]) -> PidGains:
    """`gains` with some fields replaced (in place)."""
    for name, value in fields.items():
        setattr(gains, name, value)
    return gains


def _array(ctype: type, values: Sequence[int], size: int = MAX_MOTORS) -> ctypes.Array:
    if len(values) > size:
        raise ValueError(f"at most {size} values, got {len(values)}")
    return (ctype * size)(*values)


class _Handle(NativeObject):
    """A control-core object: made by its `_create` function, freed by `_destroy`."""

    _create: ClassVar[str]

    def __init__(self) -> None:
        self._open(_lib(), self._create)


# ---- Trapezoid ----------------------------------------------------------------------


class Trapezoid(_Handle):
    """Time-optimal trapezoidal command generator (``aha::control::Trapezoid``).

    ``set_target`` re-plans from the current command state; ``advance(dt)`` moves the
    plan forward and returns the new ``(q, v)``.
    """

    _create = "aha_trap_create"
    _destroy = "aha_trap_destroy"

    MAX_ABS_POSITION = 1.0e4
    MIN_VELOCITY = 1.0e-4
    MAX_VELOCITY = 1.0e4
    MIN_ACCEL = 1.0e-4
    MAX_ACCEL = 1.0e6

    def set_limits(self, v_max: float, a_max: float) -> None:
        """Velocity (rad/s) and acceleration (rad/s^2) limits; re-plans."""
        _check(self._lib.aha_trap_set_limits(self.handle, v_max, a_max), "set_limits")

    def set_target(self, q: float) -> None:
        """Plan to q from the current command state."""
        _check(self._lib.aha_trap_set_target(self.handle, q), "set_target")

    def reset(self, q: float, v: float = 0.0) -> None:
        """Set the command state (the target becomes q)."""
        _check(self._lib.aha_trap_reset(self.handle, q, v), "reset")

    def advance(self, dt: float) -> tuple[float, float]:
        """Advance by dt seconds; returns the new (q, v)."""
        q = c_float()
        v = c_float()
        self._lib.aha_trap_advance(self.handle, dt, ctypes.byref(q), ctypes.byref(v))
        return q.value, v.value

    def run(self, dt: float, max_ticks: int) -> tuple[np.ndarray, np.ndarray]:
        """Advance tick by tick until the plan ends (or max_ticks); float32 samples."""
        q = np.empty(max_ticks, dtype=np.float32)
        v = np.empty(max_ticks, dtype=np.float32)
        fp = POINTER(c_float)
        n = self._lib.aha_trap_run(
            self.handle, dt, max_ticks, q.ctypes.data_as(fp), v.ctypes.data_as(fp)
        )
        return q[:n], v[:n]

    def info(self) -> TrapInfo:
        return self._read("aha_trap_get", TrapInfo)

    @property
    def position(self) -> float:
        return self.info().q

    @property
    def velocity(self) -> float:
        return self.info().v

    @property
    def target(self) -> float:
        return self.info().target

    @property
    def done(self) -> bool:
        return bool(self.info().done)

    @property
    def duration(self) -> float:
        """Length of the current plan from its planning instant, s."""
        return self.info().duration


# ---- PID ------------------------------------------------------------------------


class Pid(_Handle):
    """PID with derivative on measurement and headroom-aware anti-windup."""

    _create = "aha_pid_create"
    _destroy = "aha_pid_destroy"

    def set_gains(self, gains: PidGains | None = None, **fields: float) -> None:
        """Set all gains (a PidGains, or keyword fields over the current gains)."""
        g = _gains_with(self.gains if gains is None else gains, fields)
        _check(self._lib.aha_pid_set_gains(self.handle, ctypes.byref(g)), "set_gains")

    @property
    def gains(self) -> PidGains:
        return self._read("aha_pid_get_gains", PidGains)

    def set_period(self, period_s: float) -> None:
        _check(self._lib.aha_pid_set_period(self.handle, period_s), "set_period")

    @property
    def period(self) -> float:
        return self._lib.aha_pid_period(self.handle)

    def set_integral_limit(self, i_max: float) -> None:
        _check(self._lib.aha_pid_set_integral_limit(self.handle, i_max), "set_integral_limit")

    @property
    def integral_limit(self) -> float:
        return self._lib.aha_pid_integral_limit(self.handle)

    def reset(self, measurement: float) -> None:
        """Clear the integrator; prime the derivative on this measurement."""
        self._lib.aha_pid_reset(self.handle, measurement)

    def resync(self, measurement: float) -> None:
        """Prime the derivative only."""
        self._lib.aha_pid_resync(self.handle, measurement)

    def update(self, setpoint: float, measurement: float, lo: float, hi: float) -> float:
        """One tick; the output is clamped to [lo, hi] PWM."""
        return self._lib.aha_pid_update(self.handle, setpoint, measurement, lo, hi)

    @property
    def terms(self) -> PidTerms:
        return self._read("aha_pid_terms", PidTerms)

    @property
    def integrator(self) -> float:
        return self._lib.aha_pid_integrator(self.handle)

    def proportional(self, error: float) -> float:
        """The P term for this error (with the optional high-gain band)."""
        return self._lib.aha_pid_proportional(self.handle, error)


# ---- Dither, mixer, PWM encoding --------------------------------------------------


class Dither(_Handle):
    """u_d = (-1)^floor(2k/T) * u_s, T the period in ticks."""

    _create = "aha_dither_create"
    _destroy = "aha_dither_destroy"

    def set_amplitude(self, u_s: float) -> None:
        _check(self._lib.aha_dither_set_amplitude(self.handle, u_s), "set_amplitude")

    def set_period(self, ticks: int) -> None:
        _check(self._lib.aha_dither_set_period(self.handle, ticks), "set_period")

    @property
    def period(self) -> int:
        return self._lib.aha_dither_period(self.handle)

    @property
    def amplitude(self) -> float:
        return self._lib.aha_dither_amplitude(self.handle)

    @property
    def enabled(self) -> bool:
        return bool(self._lib.aha_dither_enabled(self.handle))

    @enabled.setter
    def enabled(self, on: bool) -> None:
        self._lib.aha_dither_set_enabled(self.handle, int(bool(on)))

    def value(self, tick: int) -> float:
        return self._lib.aha_dither_value(self.handle, tick)


class Mixer(_Handle):
    """Counter-drive mixer: u_i = m_i * sat(u_o + u_d + b_i * u_b, u_max)."""

    _create = "aha_mixer_create"
    _destroy = "aha_mixer_destroy"

    def configure(self, mount: Sequence[int], bias: Sequence[int]) -> None:
        """Mount signs (-1/+1) and bias signs (-1/0/+1, summing to 0), one per motor."""
        if len(mount) != len(bias):
            raise ValueError("mount and bias need one entry per motor")
        n = len(mount)
        m = _array(c_int8, mount) if n <= MAX_MOTORS else (c_int8 * n)(*mount)
        b = _array(c_int8, bias) if n <= MAX_MOTORS else (c_int8 * n)(*bias)
        _check(self._lib.aha_mixer_configure(self.handle, n, m, b), "configure")

    def set_u_max(self, u_max: float) -> None:
        _check(self._lib.aha_mixer_set_u_max(self.handle, u_max), "set_u_max")

    def set_bias(self, u_b: float) -> None:
        _check(self._lib.aha_mixer_set_bias(self.handle, u_b), "set_bias")

    @property
    def counter_drive(self) -> bool:
        return self.layout()["counter_drive"]

    @counter_drive.setter
    def counter_drive(self, on: bool) -> None:
        self._lib.aha_mixer_set_counter_drive(self.handle, int(bool(on)))

    def layout(self) -> dict:
        """n, mount, bias, u_max, u_b, counter_drive."""
        n = c_uint8()
        mount = (c_int8 * MAX_MOTORS)()
        bias = (c_int8 * MAX_MOTORS)()
        u_max = c_float()
        u_b = c_float()
        cd = c_uint8()
        self._lib.aha_mixer_get(
            self.handle, ctypes.byref(n), mount, bias, ctypes.byref(u_max), ctypes.byref(u_b),
            ctypes.byref(cd),
        )
        k = n.value
        return {
            "n": k, "mount": list(mount)[:k], "bias": list(bias)[:k],
            "u_max": u_max.value, "u_b": u_b.value, "counter_drive": bool(cd.value),
        }

    def mix(self, u_o: float, u_d: float = 0.0) -> list[float]:
        """Per-motor PWM (after the mount sign), one per configured motor."""
        out = (c_float * MAX_MOTORS)()
        self._lib.aha_mixer_mix(self.handle, u_o, u_d, out)
        return list(out)[: self.layout()["n"]]

    def authority(self, u_d: float = 0.0) -> tuple[float, float]:
        """u_o range beyond which every motor is saturated."""
        lo = c_float()
        hi = c_float()
        self._lib.aha_mixer_authority(self.handle, u_d, ctypes.byref(lo), ctypes.byref(hi))
        return lo.value, hi.value

    def linear_range(self, u_d: float = 0.0) -> tuple[float, float]:
        """u_o range in which no motor saturates."""
        lo = c_float()
        hi = c_float()
        self._lib.aha_mixer_linear_range(self.handle, u_d, ctypes.byref(lo), ctypes.byref(hi))
        return lo.value, hi.value


def pwm_encode(u: float) -> int:
    """STS3215 PWM goal register value: round to nearest, clamp to +-1000, bit 10 = negative."""
    return _lib().aha_pwm_encode(u)


def pwm_encode_checked(u: float) -> int:
    """Like pwm_encode, but raises ControlError for non-finite or |u| > 1000.5."""
    out = c_uint16()
    _check(_lib().aha_pwm_encode_checked(u, ctypes.byref(out)), "pwm_encode_checked")
    return out.value


def pwm_decode(reg: int) -> int:
    """Signed PWM from a register value; raises ControlError if malformed."""
    out = c_int16()
    _check(_lib().aha_pwm_decode(reg, ctypes.byref(out)), "pwm_decode")
    return out.value


def wrap_counts(counts: int) -> int:
    """Counts wrapped into one turn centred on zero, [-2048, 2048)."""
    return _lib().aha_wrap_counts(counts)


# ---- Joint measurement -------------------------------------------------------------


class JointSensor(_Handle):
    """Joint position from the motors' encoders (offsets, mount signs, wrap, validity)."""

    _create = "aha_sensor_create"
    _destroy = "aha_sensor_destroy"

    def configure(
        self, offsets: Sequence[int], signs: Sequence[int], spread_limit: int = 128
    ) -> None:
        """Per-motor offsets (counts at joint zero) and mount signs; spread limit in counts
        (0: no agreement check)."""
        if len(offsets) != len(signs):
            raise ValueError("offsets and signs need one entry per motor")
        n = len(offsets)
        size = max(n, MAX_MOTORS)
        off = _array(c_int16, offsets, size)
        sg = _array(c_int8, signs, size)
        _check(
            self._lib.aha_sensor_configure(self.handle, n, off, sg, spread_limit), "configure"
        )

    def calibration(self) -> dict:
        """n, offsets, signs, spread_limit."""
        n = c_uint8()
        off = (c_int16 * MAX_MOTORS)()
        sg = (c_int8 * MAX_MOTORS)()
        spread = c_uint16()
        self._lib.aha_sensor_get(self.handle, ctypes.byref(n), off, sg, ctypes.byref(spread))
        k = n.value
        return {"n": k, "offsets": list(off)[:k], "signs": list(sg)[:k],
                "spread_limit": spread.value}

    def measure(self, raw: Sequence[int]) -> JointMeasurement:
        """Measure from raw readings (-1 or > 4095: failed)."""
        arr = (c_int32 * max(len(raw), 1))(*raw)
        out = JointMeasurement()
        self._lib.aha_sensor_measure(self.handle, arr, len(raw), ctypes.byref(out))
        return out


# ---- Joint controller --------------------------------------------------------------


class JointController(_Handle):
    """One joint: trapezoid -> PID -> dither -> counter-drive mixer -> PWM per motor."""

    _create = "aha_joint_create"
    _destroy = "aha_joint_destroy"

    @staticmethod
    def default_config() -> JointConfig:
        out = JointConfig()
        _lib().aha_joint_default_config(ctypes.byref(out))
        return out

    @staticmethod
    def validate(config: JointConfig) -> Status:
        """The status configure() would return when disabled."""
        return Status(_lib().aha_joint_validate(ctypes.byref(config)))

    def configure(self, config: JointConfig) -> None:
        """Apply a whole configuration atomically."""
        _check(self._lib.aha_joint_configure(self.handle, ctypes.byref(config)), "configure")

    @property
    def config(self) -> JointConfig:
        return self._read("aha_joint_get_config", JointConfig)

    def set_target(self, q: float) -> None:
        """Joint target, rad, within [q_min, q_max]."""
        _check(self._lib.aha_joint_set_target(self.handle, q), "set_target")

    def set_gains(self, gains: PidGains | None = None, **fields: float) -> None:
        """Set all gains (a PidGains, or keyword fields over the current gains)."""
        g = _gains_with(self.config.gains if gains is None else gains, fields)
        _check(self._lib.aha_joint_set_gains(self.handle, ctypes.byref(g)), "set_gains")

    def set_motion_limits(self, v_max: float, a_max: float) -> None:
        _check(
            self._lib.aha_joint_set_motion_limits(self.handle, v_max, a_max), "set_motion_limits"
        )

    def set_position_limits(self, q_min: float, q_max: float) -> None:
        _check(
            self._lib.aha_joint_set_position_limits(self.handle, q_min, q_max),
            "set_position_limits",
        )

    def set_dither(self, u_s: float, on: bool = True) -> None:
        _check(self._lib.aha_joint_set_dither(self.handle, u_s, int(on)), "set_dither")

    def set_counter_drive(self, u_b: float, on: bool = True) -> None:
        _check(
            self._lib.aha_joint_set_counter_drive(self.handle, u_b, int(on)), "set_counter_drive"
        )

    def set_u_max(self, u_max: float) -> None:
        _check(self._lib.aha_joint_set_u_max(self.handle, u_max), "set_u_max")

    def set_period(self, period_s: float) -> None:
        _check(self._lib.aha_joint_set_period(self.handle, period_s), "set_period")

    def enable(self) -> None:
        """Torque on at the next tick with a valid measurement (bumpless)."""
        self._lib.aha_joint_enable(self.handle)

    def disable(self) -> None:
        self._lib.aha_joint_disable(self.handle)

    @property
    def state(self) -> JointState:
        return JointState(self._lib.aha_joint_state(self.handle))

    def step(self, raw: Sequence[int]) -> JointTelemetry:
        """One control tick with the raw encoder readings; returns a copy of the telemetry."""
        arr = (c_int32 * max(len(raw), 1))(*raw)
        out = JointTelemetry()
        self._lib.aha_joint_step(self.handle, arr, len(raw), ctypes.byref(out))
        return out

    @property
    def telemetry(self) -> JointTelemetry:
        return self._read("aha_joint_telemetry", JointTelemetry)

    @property
    def trajectory(self) -> TrapInfo:
        return self._read("aha_joint_trajectory", TrapInfo)

    @property
    def integrator(self) -> float:
        return self._lib.aha_joint_integrator(self.handle)


def raw_counts(q_rad: float, offset: int, sign: int) -> int:
    """The raw reading (0..4095) of a motor at joint angle q_rad: inverse of the sensor."""
    c = round(q_rad / RAD_PER_COUNT)
    return (offset + sign * c) % COUNTS_PER_TURN
