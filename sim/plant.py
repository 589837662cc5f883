"""Board plant: the STS3215 servos and the joint shafts they drive, stepped in fixed sub-steps.

Each servo is a DC motor (R, Kt, Ke, optional L) on a reflected rotor inertia behind a
1:345 gearbox with efficiency, with static/Coulomb/viscous friction on the gear train and
a backlash dead zone (contact stiffness and damping) between the gear train and the
shaft. A joint is 1-4 such servos on one shaft plus the link (and payload) inertia and an
optional external torque. The dynamics and the integrator are in `sim.dynamics`; the
linear parts as python-control systems in `sim.linear`.

Encoders. The STS3215's magnet sits on its output shaft and the free play is in the gear
train between motor and output shaft, so by default each servo's encoder reads the joint
shaft (behind its own backlash), with its own zero offset and optional noise, quantised to
4096 counts/rev. With `[encoder] reads = "gear_train"` each encoder reads its own gear
train instead (the motor side of its gap). The default is the one that reproduces the
paper's observation: feedback from behind the backlash is what makes a high-gain loop
hunt around the target (a limit cycle) unless counter-drive keeps the gaps closed.

Sign conventions: joint-frame quantities (angles, torques) are positive in the joint's
positive direction; servo-frame quantities (PWM, encoder counts, current) are the servo's
own, related by the servo's mount sign.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import dynamics as dyn
from .linear import joint_matrices, joint_state_space
from .params import PWM_FULL_SCALE, Sts3215Params, default_params
from .spec import BoardSpec, ServoSpec


class Readout(NamedTuple):
    """What the servos' sensors show after the last step (servo frame, one entry per servo)."""

    position_counts: np.ndarray  # 0..4095, wrapped, quantised
    speed_counts_per_s: np.ndarray  # signed integers
    current_A: np.ndarray  # mean over the last step, signed
    duty: np.ndarray  # applied duty at the end of the step, -1..1
    temperature_C: np.ndarray
    moving: np.ndarray  # bool


def _constants(params: Sts3215Params) -> np.ndarray:
    """The board-wide constants row of the sub-step loop (`dynamics.K_*`)."""
    consts = np.zeros(dyn.N_CONSTS)
    consts[dyn.K_GEAR_INERTIA] = params.gear_inertia_kg_m2
    consts[dyn.K_KT] = params.torque_constant_Nm_per_A
    consts[dyn.K_KE] = params.motor.back_emf_V_s_per_rad
    consts[dyn.K_R] = params.motor.resistance_ohm
    consts[dyn.K_L] = params.motor.inductance_H
    consts[dyn.K_SUPPLY] = params.supply.voltage_V
    consts[dyn.K_STIFFNESS] = params.backlash.contact_stiffness_Nm_per_rad
    consts[dyn.K_DAMPING] = params.backlash.contact_damping_Nm_s_per_rad
    consts[dyn.K_COUNTS_PER_RAD] = params.encoder.counts_per_rad
    consts[dyn.K_COUNTS_PER_REV] = params.encoder.counts_per_rev
    consts[dyn.K_LOOP_PERIOD] = params.position_loop.period_s
    consts[dyn.K_ENCODER_ON_GEAR] = 1.0 if params.encoder.reads == "gear_train" else 0.0
    th = params.thermal
    consts[dyn.K_AMBIENT] = th.ambient_C
    consts[dyn.K_THERMAL_R] = th.resistance_K_per_W
    consts[dyn.K_THERMAL_TAU] = th.resistance_K_per_W * th.capacitance_J_per_K
    return consts


class BoardPlant:
    """The servos and joints of one board. Servo arguments are bus IDs, joints are names."""

    def __init__(
        self,
        spec: BoardSpec,
        params: Sts3215Params | None = None,
        *,
        substep_s: float | None = None,
    ) -> None:
        self.spec = spec
        self.params = params = params if params is not None else default_params()
        self.substep_s = substep_s if substep_s is not None else params.simulation.substep_s
        if params.encoder.reads not in ("output_shaft", "gear_train"):
            raise ValueError(
                f"encoder.reads must be 'output_shaft' or 'gear_train': {params.encoder.reads!r}"
            )

        servos = [(j, s) for j, joint in enumerate(spec.joints) for s in joint.servos]
        self.servo_ids: tuple[int, ...] = tuple(s.servo_id for _, s in servos)
        self.joint_names: tuple[str, ...] = tuple(j.name for j in spec.joints)
        self._servo_index = {sid: i for i, sid in enumerate(self.servo_ids)}
        self._joint_index = {name: j for j, name in enumerate(self.joint_names)}
        n = len(servos)
        self._configure_servos(servos)
        self._configure_joints()
        self.time_s = 0.0
        self.step_count = 0
        # Changes whenever what the sensors would read may have changed; an array so that a
        # compiled harness can see it (`sensor_version` is its value).
        self.sensor_version_array = np.zeros(1, dtype=np.int64)
        self._sensor_version = 0  # the same, as a Python int (cheaper to read)
        self.servo_state = np.zeros((n, dyn.N_SERVO_STATE))
        self.consts = _constants(params)
        self.servo_state[:, dyn.S_TEMPERATURE] = params.thermal.ambient_C
        for joint in spec.joints:
            self.set_joint_angle(joint.name, joint.initial_angle_rad)
        self._check_substep_stable()

        self._noise = np.random.default_rng(spec.seed + 1)
        self._no_noise = np.zeros(n)
        self._readout: Readout | None = None

    def _configure_servos(self, servos: list[tuple[int, ServoSpec]]) -> None:
        """Per-servo configuration rows; each servo draws its gap and friction spread
        from the board's seed, in bus order."""
        params, n = self.params, len(servos)
        spread = np.random.default_rng(self.spec.seed)
        fr, bl = params.friction, params.backlash
        self.gap_rad = np.empty(n)
        self.friction_scale = np.empty(n)
        self.servo_cfg = np.zeros((n, dyn.N_SERVO_CFG))
        self.joint_of = np.array([j for j, _ in servos], dtype=np.int64)
        for i, (_, s) in enumerate(servos):
            gap_draw, friction_draw = spread.uniform(-1.0, 1.0, 2)
            gap_deg = (
                s.gap_deg if s.gap_deg is not None else bl.gap_deg + bl.gap_spread_deg * gap_draw
            )
            scale = (
                s.friction_scale
                if s.friction_scale is not None
                else 1.0 + fr.spread * friction_draw
            )
            self.gap_rad[i] = math.radians(max(gap_deg, 0.0))
            self.friction_scale[i] = scale
            row = self.servo_cfg[i]
            row[dyn.C_MOUNT] = s.mount
            row[dyn.C_GAP_HALF] = 0.5 * self.gap_rad[i]
            row[dyn.C_TAU_STATIC] = fr.static_Nm * scale
            row[dyn.C_TAU_COULOMB] = fr.coulomb_Nm * scale
            row[dyn.C_VISCOUS] = fr.viscous_Nm_s_per_rad * scale
            row[dyn.C_MODE] = dyn.DRIVE_COAST
            row[dyn.C_DUTY_LIMIT] = 1.0
            row[dyn.C_ZERO] = s.encoder_zero_counts
            row[dyn.C_GOAL] = s.encoder_zero_counts
        self._duty_command = self.servo_cfg[:, dyn.C_DUTY_CMD]  # a view into the configuration
        self.encoder_zero = self.servo_cfg[:, dyn.C_ZERO].copy()
        self.mount = self.servo_cfg[:, dyn.C_MOUNT].copy()

    def _configure_joints(self) -> None:
        """Per-joint inertia (link + payload) and damping; joint state at rest."""
        spec, params = self.spec, self.params
        m = len(spec.joints)
        self.joint_cfg = np.zeros((m, dyn.N_JOINT_CFG))
        self.joint_state = np.zeros((m, dyn.N_JOINT_STATE))
        for j, joint in enumerate(spec.joints):
            link = (
                joint.link_inertia_kg_m2
                if joint.link_inertia_kg_m2 is not None
                else params.link.inertia_kg_m2
            )
            self.joint_cfg[j, dyn.JC_INERTIA] = link + joint.payload_inertia_kg_m2
            self.joint_cfg[j, dyn.JC_DAMPING] = (
                joint.link_damping_Nm_s_per_rad
                if joint.link_damping_Nm_s_per_rad is not None
                else params.link.damping_Nm_s_per_rad
            )

    @property
    def sensor_version(self) -> int:
        return self._sensor_version

    # Stepping ----------------------------------------------------------------------------

    def step(self, dt_s: float) -> None:
        """Advance by `dt_s` seconds in whole sub-steps (dt_s / round(dt_s / substep) each)."""
        if dt_s <= 0.0:
            return
        n_sub = max(1, round(dt_s / self.substep_s))
        dyn.advance(
            self.servo_state,
            self.servo_cfg,
            self.joint_of,
            self.joint_state,
            self.joint_cfg,
            self.consts,
            n_sub,
            dt_s / n_sub,
        )
        self.time_s += dt_s
        self.step_count += 1
        self._state_changed()

    @property
    def temperature_C(self) -> np.ndarray:
        """Winding temperature of each servo (a copy)."""
        return self.servo_state[:, dyn.S_TEMPERATURE].copy()

    @property
    def mean_current_A(self) -> np.ndarray:
        """Each servo's current averaged over the last step, servo frame (a copy)."""
        return self.servo_state[:, dyn.S_MEAN_CURRENT].copy()

    def _check_substep_stable(self) -> None:
        """Refuse a sub-step that the stiffest closed-contact mode would make unstable."""
        for joint in self.spec.joints:
            j = self._joint_index[joint.name]
            mass, damping, stiffness = joint_matrices(
                self.params, len(joint.servos), self.joint_cfg[j, dyn.JC_INERTIA]
            )
            radius = dyn.semi_implicit_euler_spectral_radius(
                mass, damping, stiffness, self.substep_s
            )
            if radius > 1.0 + 1e-9:  # the free rigid-body rotation sits exactly at 1
                raise ValueError(
                    f"sub-step {self.substep_s * 1e3:.3f} ms is unstable for joint {joint.name} "
                    f"(spectral radius {radius:.3f}); choose a smaller [simulation] substep_s"
                )

    # Drive commands (servo frame) -----------------------------------------------------------

    def index(self, servo_id: int) -> int:
        return self._servo_index[servo_id]

    def joint_index(self, name: str) -> int:
        return self._joint_index[name]

    def drive_pwm(self, servo_id: int, pwm: float) -> None:
        """Open-loop duty, servo units (+-1000 = +-100 %), as in mode 2 with torque on."""
        row = self.servo_cfg[self._servo_index[servo_id]]
        row[dyn.C_MODE] = dyn.DRIVE_DUTY
        row[dyn.C_DUTY_CMD] = max(-1.0, min(1.0, pwm / PWM_FULL_SCALE))

    def drive_position(
        self,
        servo_id: int,
        goal_counts: float,
        *,
        kp_pwm_per_count: float,
        kd_pwm_per_count_per_s: float = 0.0,
        dead_zone_counts: tuple[float, float] = (1.0, 1.0),
        min_pwm: float = 0.0,
    ) -> None:
        """The servo's own position loop (mode 0) towards `goal_counts` (servo frame)."""
        i = self._servo_index[servo_id]
        row = self.servo_cfg[i]
        if row[dyn.C_MODE] != dyn.DRIVE_POSITION:  # start the loop fresh: no derivative kick
            state = self.servo_state[i]
            state[dyn.S_LOOP_COUNT] = math.floor(self._unwrapped_counts()[i])
            state[dyn.S_LOOP_TIMER] = self.params.position_loop.period_s
            state[dyn.S_LOOP_DUTY] = 0.0
        row[dyn.C_MODE] = dyn.DRIVE_POSITION
        row[dyn.C_GOAL] = goal_counts
        row[dyn.C_KP] = kp_pwm_per_count / PWM_FULL_SCALE
        row[dyn.C_KD] = kd_pwm_per_count_per_s / PWM_FULL_SCALE
        row[dyn.C_DEAD_POS], row[dyn.C_DEAD_NEG] = dead_zone_counts
        row[dyn.C_PUNCH] = min_pwm / PWM_FULL_SCALE

    @property
    def duty_command(self) -> np.ndarray:
        """Each servo's open-loop duty command (-1..1): a view into the configuration."""
        return self._duty_command

    def set_duty_at(self, index: int, duty: float) -> None:
        """Fast path for the bus: new duty (-1..1, servo frame) for a servo already in PWM drive."""
        self._duty_command[index] = duty

    def release(self, servo_id: int) -> None:
        """Torque off: the H-bridge opens and the gear train coasts."""
        self.servo_cfg[self._servo_index[servo_id], dyn.C_MODE] = dyn.DRIVE_COAST

    def set_pwm_limit(self, servo_id: int, limit_pwm: float) -> None:
        """Torque limit as a duty magnitude, servo units 0..1000."""
        self.servo_cfg[self._servo_index[servo_id], dyn.C_DUTY_LIMIT] = max(
            0.0, min(1.0, limit_pwm / PWM_FULL_SCALE)
        )

    @property
    def supply_voltage_V(self) -> float:
        return float(self.consts[dyn.K_SUPPLY])

    @supply_voltage_V.setter
    def supply_voltage_V(self, volts: float) -> None:
        self.consts[dyn.K_SUPPLY] = volts

    # Mechanics -------------------------------------------------------------------------------

    def set_joint_angle(self, name: str, angle_rad: float) -> None:
        """Place a joint at rest at `angle_rad`, each gear train centred in its gap."""
        j = self._joint_index[name]
        self.joint_state[j] = (angle_rad, 0.0)
        on_joint = self.joint_of == j
        self.servo_state[on_joint, dyn.S_THETA] = angle_rad
        self.servo_state[on_joint, dyn.S_OMEGA] = 0.0
        self.servo_state[on_joint, dyn.S_CURRENT] = 0.0
        self._state_changed()

    def _state_changed(self) -> None:
        self._readout = None
        self._sensor_version += 1
        self.sensor_version_array[0] = self._sensor_version

    def set_external_torque(self, name: str, torque_Nm: float) -> None:
        self.joint_cfg[self._joint_index[name], dyn.JC_TAU_EXT] = torque_Nm

    def set_payload_inertia(self, name: str, payload_kg_m2: float) -> None:
        j = self._joint_index[name]
        joint = self.spec.joints[j]
        link = (
            joint.link_inertia_kg_m2
            if joint.link_inertia_kg_m2 is not None
            else self.params.link.inertia_kg_m2
        )
        self.joint_cfg[j, dyn.JC_INERTIA] = link + payload_kg_m2
        self._check_substep_stable()

    def joint_angle_rad(self, name: str) -> float:
        return float(self.joint_state[self._joint_index[name], dyn.J_Q])

    def joint_velocity_rad_s(self, name: str) -> float:
        return float(self.joint_state[self._joint_index[name], dyn.J_W])

    def gear_angle_rad(self, servo_id: int) -> float:
        """The servo's gear-train output angle, joint frame."""
        return float(self.servo_state[self._servo_index[servo_id], dyn.S_THETA])

    def gear_velocity_rad_s(self, servo_id: int) -> float:
        return float(self.servo_state[self._servo_index[servo_id], dyn.S_OMEGA])

    def contact_twist_rad(self, servo_id: int) -> float:
        """Gear angle minus shaft angle: inside +-gap/2 the servo transmits no torque."""
        i = self._servo_index[servo_id]
        return float(self.servo_state[i, dyn.S_THETA] - self.joint_state[self.joint_of[i], dyn.J_Q])

    def linear_model(self, name: str):
        """The joint's python-control state-space model (contacts closed, no friction)."""
        j = self._joint_index[name]
        return joint_state_space(
            self.params, len(self.spec.joints[j].servos), self.joint_cfg[j, dyn.JC_INERTIA]
        )

    # Sensors ----------------------------------------------------------------------------------

    def readout(self) -> Readout:
        """Sensor values for the present state; noise is drawn once per state (step)."""
        if self._readout is None:
            self._readout = self._read_sensors()
        return self._readout

    def _unwrapped_counts(self) -> np.ndarray:
        """Each encoder's continuous count (no wrap, no noise), servo frame."""
        if self.params.encoder.reads == "gear_train":
            angle = self.servo_state[:, dyn.S_THETA]
        else:
            angle = self.joint_state[self.joint_of, dyn.J_Q]
        return self.mount * angle * self.params.encoder.counts_per_rad + self.encoder_zero

    def _read_sensors(self) -> Readout:
        enc = self.params.encoder
        n = len(self.servo_ids)
        noise = (
            self._noise.normal(0.0, enc.noise_counts, n)
            if enc.noise_counts > 0.0
            else self._no_noise
        )
        position = np.empty(n, dtype=np.int64)
        speed = np.empty(n, dtype=np.int64)
        dyn.sense(
            self.servo_state,
            self.servo_cfg,
            self.joint_of,
            self.joint_state,
            self.consts,
            noise,
            position,
            speed,
        )
        return Readout(
            position_counts=position,
            speed_counts_per_s=speed,
            current_A=self.mean_current_A,
            duty=self.servo_state[:, dyn.S_DUTY].copy(),
            temperature_C=self.temperature_C,
            moving=np.abs(speed) >= enc.moving_threshold_counts_per_s,
        )

    def encoder_counts(self, servo_id: int) -> int:
        return int(self.readout().position_counts[self._servo_index[servo_id]])
