// One joint, per tick:
//   q_r -> Trapezoid -> (q_s, v_s) -> Pid(q_s - q) -> + dither -> Mixer -> PWM per motor
// with q from JointSensor. Everything is configured through one JointConfig that is
// validated as a whole and applied atomically; the single-field setters go through
// the same path.
#pragma once
#include <stdint.h>

#include "dither.hpp"
#include "joint_sensor.hpp"
#include "mixer.hpp"
#include "pid.hpp"
#include "stall_watch.hpp"
#include "status.hpp"
#include "stiction_level.hpp"
#include "trapezoid.hpp"

namespace aha::control {

struct JointConfig {
  float period_s;  // control period T, s
  float q_min;     // joint limits, rad, within [-pi, pi] (single-turn encoders)
  float q_max;
  float v_max;     // trapezoid limits, rad/s and rad/s^2
  float a_max;
  PidGains gains;
  float i_max;     // clamp of the PID's integral term, PWM
  float u_max;     // per-motor PWM clamp
  float u_bias;    // counter-drive preload u_b, PWM
  float u_dither;  // dither amplitude u_s, PWM
  uint8_t dither_period;  // dither period T, ticks (the sign flips every T/2)
  uint8_t n_motors;
  int8_t mount[kMaxMotors];  // -1/+1: +PWM on that motor moves the joint + ; also the encoder sign
  int8_t bias[kMaxMotors];   // -1/0/+1, summing to 0
  int16_t offset_counts[kMaxMotors];  // raw count at joint zero
  uint16_t spread_limit_counts;       // 0: no agreement check between motors
  bool dither_on;
  bool counter_drive_on;
  // Dither amplitude that finds its own level (StictionLevel), starting from u_dither at
  // each enable; off: u_dither is used as it is (the paper's fixed law).
  bool stiction_adapt;
  uint8_t reserved;  // 0: no padding byte here, so that configurations compare byte for byte
  StictionLevelConfig stiction;
  StallConfig stall;  // effort = u_o (PID output); effort_pwm 0 turns the watch off
  // Time constant of a first-order low-pass on the measured position that the PID, the
  // stiction level and the stall watch see, s (0: off). It trades a little phase for less
  // encoder noise in u_o.
  float q_filter_s;
  // Holding, counts (0: off; needs stiction_adapt, whose mean it reads): once the command
  // stands still and the joint has been still for the level's still time with the mean
  // of its positions within hold_counts of the command, the P slope is kp (the near band
  // off) until the command moves or the joint moves (the level's motion). A joint at rest
  // at its target then takes kp, not kp_band, times the encoder noise into u_o.
  float hold_counts;
};

enum class JointState : uint8_t {
  Disabled = 0,  // PWM 0
  Enabling = 1,  // waits for a valid measurement to start bumplessly
  Enabled = 2,
};

// Everything a tick computed, for telemetry.
struct JointTelemetry {
  uint32_t tick;      // index k of this tick (the dither sign)
  float q_target;     // rad
  float q_s;          // command, rad
  float v_s;          // rad/s
  float q;            // measured, rad
  float q_counts;     // measured, counts
  float u_o;          // PID output, PWM
  float u_d;          // dither, PWM
  float u_p;          // PID terms, PWM
  float u_i;
  float u_dterm;
  float u_lo;         // anti-windup range of u_o this tick
  float u_hi;
  float u[kMaxMotors];           // per-motor PWM after saturation and mount sign
  int16_t pwm[kMaxMotors];       // the same as the signed duty the servo gets
  uint16_t invalid_run;          // consecutive ticks with an invalid measurement
  uint8_t n_motors;
  uint8_t n_used;     // motors in the measurement
  uint8_t meas_flags; // MeasurementFlag bits
  uint8_t state;      // JointState
  bool valid;         // measurement valid
  bool fault;         // measurement invalid this tick: all PWM forced to 0
  bool saturated;     // PID output at its range limit
  bool stalled;       // StallWatch: high effort without motion (latched until enable)
  bool stuck;         // adapting dither only: no motion for the level's still time
  float u_s;          // dither amplitude of this tick, PWM
  bool holding;       // at rest at the command: P slope kp (JointConfig::hold_counts)
};

class JointController {
 public:
  // Defaults: T = 15 ms, limits +-3 rad, 1 rad/s, 4 rad/s^2, P-only 10 PWM/count, no
  // integral clamp beyond the output range, u_max 800, u_b 150 and u_s 60 (both on,
  // dither period 2 ticks), two motors mount +1/+1, bias +1/-1.
  static JointConfig default_config();
  static Status validate(const JointConfig& c);

  JointController();

  // Validates everything, then applies all of it or nothing. While enabled, the
  // motor layout (count, mounts, bias signs, offsets) cannot change (Busy), and the
  // current target must lie inside new position limits (OutOfRange).
  Status configure(const JointConfig& c);
  const JointConfig& config() const { return cfg_; }

  // Targets outside [q_min, q_max] are rejected (OutOfRange), not clamped: a clamped
  // target would silently move somewhere the sender did not ask for. Rejected while
  // disabled; while enabling it is kept and applied when the joint starts.
  Status set_target(float q_rad);
  Status set_gains(const PidGains& g);
  Status set_motion_limits(float v_max, float a_max);
  Status set_position_limits(float q_min, float q_max);
  Status set_dither(float u_s, bool on);
  Status set_counter_drive(float u_b, bool on);
  Status set_u_max(float u_max);
  Status set_period(float period_s);

  // Torque on at the next tick with a valid measurement: the command is reset to the
  // measured position at rest and the PID is reset, so nothing jumps.
  void enable();
  void disable();
  JointState state() const { return state_; }

  // One control tick with the raw encoder readings (-1 or > 4095: failed read).
  // A stall (telemetry().stalled) is reported, not acted on: the caller decides (a board
  // latches a fault and removes torque).
  const JointTelemetry& step(const int32_t* raw_counts, uint8_t n);

  const JointTelemetry& telemetry() const { return tele_; }
  const Trapezoid& trajectory() const { return traj_; }
  const Pid& pid() const { return pid_; }
  const Mixer& mixer() const { return mixer_; }
  const JointSensor& sensor() const { return sensor_; }

 private:
  static bool same_layout(const JointConfig& a, const JointConfig& b);
  void zero_outputs();
  float dither_amplitude(float error_counts, float q_counts);
  bool update_hold(const MotionState& cmd);

  JointConfig cfg_;
  Trapezoid traj_;
  Pid pid_;
  Dither dither_;
  StictionLevel level_;
  StallWatch stall_;
  Mixer mixer_;
  JointSensor sensor_;
  JointTelemetry tele_;
  JointState state_;
  uint32_t tick_;
  uint16_t invalid_run_;
  float pending_target_;
  bool has_pending_;
  bool resync_;
  float q_filtered_;  // rad
  bool holding_;
  float hold_q_;      // the command the joint holds at, rad
};

}  // namespace aha::control
