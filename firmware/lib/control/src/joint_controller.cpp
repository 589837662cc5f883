#include "joint_controller.hpp"

#include <string.h>

#include "fmath.hpp"

namespace aha::control {

namespace {
// 10 PWM per count, the upstream deployed slope outside its fine band.
constexpr float kDefaultKp = 10.0f * static_cast<float>(kCountsPerTurn) / kTwoPi;
// Holding within 0.6 counts: above the half count a noise-free reading of the stock
// alternating mounts can be off at rest, below 0.75, its next reading with four encoders, so
// a noise-free joint holds only where it reads within half a count. Chosen on simulated
// plant families (seeds 2026 and 123, 96 plants; default gains): the square held on 92 of
// 96 without holding, 95 with 0.6, 96 with 0.8, but 0.8 let a stair step end 1.1 counts
// off the shaft's target (0.6: 0.9 at most, as without holding; stairs 8/8 on all 96).
constexpr float kDefaultHoldCounts = 0.6f;
}  // namespace

JointConfig JointController::default_config() {
  JointConfig c;
  memset(&c, 0, sizeof c);
  c.period_s = Pid::kDefaultPeriod;
  c.q_min = -3.0f;
  c.q_max = 3.0f;
  c.v_max = Trapezoid::kDefaultVelocity;
  c.a_max = Trapezoid::kDefaultAccel;
  // Field by field: assigning a PidGains temporary could bring in its padding bytes, and
  // configurations compare byte for byte.
  c.gains.kp = kDefaultKp;
  c.gains.d_filter_s = 2.0f * Pid::kDefaultPeriod;
  c.i_max = Pid::kMaxIntegralLimit;
  c.u_max = Mixer::kDefaultUMax;
  c.u_bias = Mixer::kDefaultBias;
  c.u_dither = Dither::kDefaultAmplitude;
  c.dither_period = static_cast<uint8_t>(Dither::kDefaultPeriod);
  c.n_motors = 2;
  c.mount[0] = 1;
  c.mount[1] = 1;
  c.bias[0] = 1;
  c.bias[1] = -1;
  c.offset_counts[0] = 2048;
  c.offset_counts[1] = 2048;
  c.spread_limit_counts = JointSensor::kDefaultSpreadLimit;
  c.dither_on = true;
  c.counter_drive_on = true;
  c.stiction_adapt = false;
  c.stiction = StictionLevel::default_config();
  c.stall = StallWatch::default_config();
  c.q_filter_s = 0.0f;
  c.hold_counts = kDefaultHoldCounts;
  return c;
}

Status JointController::validate(const JointConfig& c) {
  Status st = check_positive(c.period_s, Pid::kMinPeriod, Pid::kMaxPeriod);
  if (st != Status::Ok) return st;
  if (!is_finite(c.q_min) || !is_finite(c.q_max)) return Status::NotFinite;
  if (fabsf(c.q_min) > kPi || fabsf(c.q_max) > kPi) return Status::OutOfRange;
  if (!(c.q_min < c.q_max)) return Status::BadRange;
  st = check_positive(c.v_max, Trapezoid::kMinVelocity, Trapezoid::kMaxVelocity);
  if (st != Status::Ok) return st;
  st = check_positive(c.a_max, Trapezoid::kMinAccel, Trapezoid::kMaxAccel);
  if (st != Status::Ok) return st;
  st = Pid::validate(c.gains);
  if (st != Status::Ok) return st;
  st = check_nonneg(c.i_max, Pid::kMaxIntegralLimit);
  if (st != Status::Ok) return st;
  st = check_positive(c.u_max, 0.0f, static_cast<float>(kPwmMax));
  if (st != Status::Ok) return st;
  st = check_nonneg(c.u_bias, static_cast<float>(kPwmMax));
  if (st != Status::Ok) return st;
  st = check_nonneg(c.u_dither, Dither::kMaxAmplitude);
  if (st != Status::Ok) return st;
  if (c.dither_period < Dither::kMinPeriod || c.dither_period > Dither::kMaxPeriod) {
    return Status::OutOfRange;
  }
  // At rest (u_o = 0) no motor may saturate, or the preload and dither are lost; an
  // adapting dither may reach its ceiling.
  const float preload = c.counter_drive_on ? c.u_bias : 0.0f;
  const float dither_peak = c.stiction_adapt ? max_f(c.u_dither, c.stiction.ceiling) : c.u_dither;
  if (preload + (c.dither_on ? dither_peak : 0.0f) > c.u_max) return Status::OutOfRange;
  st = StictionLevel::validate(c.stiction);
  if (st != Status::Ok) return st;
  st = StallWatch::validate(c.stall);
  if (st != Status::Ok) return st;
  st = check_nonneg(c.q_filter_s, Pid::kMaxFilter);
  if (st != Status::Ok) return st;
  st = check_nonneg(c.hold_counts, StictionLevel::kMaxCounts);
  if (st != Status::Ok) return st;

  // The mixer and the sensor check the layout; scratch copies keep this side-effect free.
  Mixer mixer;
  st = mixer.configure(c.n_motors, c.mount, c.bias);
  if (st != Status::Ok) return st;
  JointSensor sensor;
  return sensor.configure(c.n_motors, c.offset_counts, c.mount, c.spread_limit_counts);
}

JointController::JointController()
    : cfg_(default_config()),
      state_(JointState::Disabled),
      tick_(0),
      invalid_run_(0),
      pending_target_(0.0f),
      has_pending_(false),
      resync_(false),
      q_filtered_(0.0f),
      holding_(false),
      hold_q_(0.0f) {
  memset(&tele_, 0, sizeof tele_);
  // The defaults are valid by construction; configure() hands them to the parts.
  (void)configure(cfg_);
}

bool JointController::same_layout(const JointConfig& a, const JointConfig& b) {
  if (a.n_motors != b.n_motors) return false;
  for (uint8_t i = 0; i < a.n_motors && i < kMaxMotors; ++i) {
    if (a.mount[i] != b.mount[i] || a.bias[i] != b.bias[i] ||
        a.offset_counts[i] != b.offset_counts[i]) {
      return false;
    }
  }
  return true;
}

Status JointController::configure(const JointConfig& c) {
  const Status st = validate(c);
  if (st != Status::Ok) return st;
  if (state_ != JointState::Disabled) {
    if (!same_layout(cfg_, c)) return Status::Busy;
    // Only a change of the limits is checked, so a joint enabled (and holding)
    // outside its limits can still be retuned.
    const bool limits_changed = c.q_min != cfg_.q_min || c.q_max != cfg_.q_max;
    const float t = state_ == JointState::Enabled ? traj_.target() : pending_target_;
    const bool has_target = state_ == JointState::Enabled || has_pending_;
    if (limits_changed && has_target && (t < c.q_min || t > c.q_max)) return Status::OutOfRange;
  }
  // Validated: none of the calls below can fail.
  (void)sensor_.configure(c.n_motors, c.offset_counts, c.mount, c.spread_limit_counts);
  (void)mixer_.configure(c.n_motors, c.mount, c.bias);
  (void)mixer_.set_u_max(c.u_max);
  (void)mixer_.set_bias(c.u_bias);
  mixer_.set_counter_drive(c.counter_drive_on);
  (void)dither_.set_amplitude(c.u_dither);
  (void)dither_.set_period(c.dither_period);
  dither_.set_enabled(c.dither_on);
  (void)level_.configure(c.stiction);
  (void)stall_.configure(c.stall);
  (void)pid_.set_period(c.period_s);
  (void)pid_.set_integral_limit(c.i_max);
  (void)pid_.set_gains(c.gains);
  if (c.v_max != traj_.v_max() || c.a_max != traj_.a_max()) {
    (void)traj_.set_limits(c.v_max, c.a_max);
  }
  cfg_ = c;
  // Inactive motor slots stay zero so configs compare and mirror cleanly.
  for (uint8_t i = c.n_motors; i < kMaxMotors; ++i) {
    cfg_.mount[i] = 0;
    cfg_.bias[i] = 0;
    cfg_.offset_counts[i] = 0;
  }
  return Status::Ok;
}

Status JointController::set_target(float q_rad) {
  if (!is_finite(q_rad)) return Status::NotFinite;
  if (state_ == JointState::Disabled) return Status::Disabled;
  if (q_rad < cfg_.q_min || q_rad > cfg_.q_max) return Status::OutOfRange;
  if (state_ == JointState::Enabling) {
    pending_target_ = q_rad;
    has_pending_ = true;
    return Status::Ok;
  }
  return traj_.set_target(q_rad);
}

Status JointController::set_gains(const PidGains& g) {
  JointConfig c = cfg_;
  c.gains = g;
  return configure(c);
}

Status JointController::set_motion_limits(float v_max, float a_max) {
  JointConfig c = cfg_;
  c.v_max = v_max;
  c.a_max = a_max;
  return configure(c);
}

Status JointController::set_position_limits(float q_min, float q_max) {
  JointConfig c = cfg_;
  c.q_min = q_min;
  c.q_max = q_max;
  return configure(c);
}

Status JointController::set_dither(float u_s, bool on) {
  JointConfig c = cfg_;
  c.u_dither = u_s;
  c.dither_on = on;
  return configure(c);
}

Status JointController::set_counter_drive(float u_b, bool on) {
  JointConfig c = cfg_;
  c.u_bias = u_b;
  c.counter_drive_on = on;
  return configure(c);
}

Status JointController::set_u_max(float u_max) {
  JointConfig c = cfg_;
  c.u_max = u_max;
  return configure(c);
}

Status JointController::set_period(float period_s) {
  JointConfig c = cfg_;
  c.period_s = period_s;
  return configure(c);
}

void JointController::enable() {
  if (state_ == JointState::Disabled) state_ = JointState::Enabling;
}

void JointController::disable() {
  state_ = JointState::Disabled;
  has_pending_ = false;
}

void JointController::zero_outputs() {
  for (uint8_t i = 0; i < kMaxMotors; ++i) {
    tele_.u[i] = 0.0f;
    tele_.pwm[i] = 0;
  }
  tele_.u_o = 0.0f;
  tele_.u_p = 0.0f;
  tele_.u_i = 0.0f;
  tele_.u_dterm = 0.0f;
  tele_.u_lo = 0.0f;
  tele_.u_hi = 0.0f;
  tele_.saturated = false;
}

float JointController::dither_amplitude(float error_counts, float q_counts) {
  if (!cfg_.stiction_adapt) return cfg_.u_dither;
  // A holding joint is at its target for the level too: it does not climb on noise.
  return level_.update(holding_ ? 0.0f : error_counts, q_counts, cfg_.period_s);
}

bool JointController::update_hold(const MotionState& cmd) {
  const bool at_rest = cfg_.stiction_adapt && cfg_.hold_counts > 0.0f && cmd.v == 0.0f &&
                       level_.stuck();
  if (!at_rest || (holding_ && cmd.q != hold_q_)) {
    holding_ = false;
  } else if (!holding_ && fabsf(cmd.q / kRadPerCount - level_.mean_q()) < cfg_.hold_counts) {
    holding_ = true;
    hold_q_ = cmd.q;
  }
  return holding_;
}

const JointTelemetry& JointController::step(const int32_t* raw_counts, uint8_t n) {
  const JointMeasurement m = sensor_.measure(raw_counts, n);
  JointTelemetry& t = tele_;
  t.tick = tick_;
  t.q = m.q_rad;
  t.q_counts = m.q_counts;
  t.n_used = m.n_used;
  t.meas_flags = m.flags;
  t.valid = m.valid;
  t.fault = !m.valid;
  t.n_motors = cfg_.n_motors;
  const uint32_t k = tick_++;

  if (!m.valid) {
    if (invalid_run_ < 0xFFFFu) ++invalid_run_;
    // The next valid tick restarts the derivative: its last sample is stale.
    resync_ = true;
  } else {
    invalid_run_ = 0;
  }
  t.invalid_run = invalid_run_;

  if (state_ == JointState::Disabled || !m.valid) {
    zero_outputs();
    t.u_d = 0.0f;
    t.u_s = 0.0f;
    t.stuck = false;
    t.holding = false;
    t.state = static_cast<uint8_t>(state_);
    t.q_target = traj_.target();
    t.q_s = traj_.position();
    t.v_s = traj_.velocity();
    return t;
  }

  if (state_ == JointState::Enabling) {
    (void)traj_.reset(m.q_rad, 0.0f);
    pid_.reset(m.q_rad);
    state_ = JointState::Enabled;
    q_filtered_ = m.q_rad;
    holding_ = false;
    level_.start(cfg_.u_dither, m.q_counts);
    stall_.reset(m.q_counts);
    t.stalled = false;
    if (has_pending_) (void)traj_.set_target(pending_target_);
    has_pending_ = false;
    resync_ = false;
  } else if (resync_) {
    pid_.resync(m.q_rad);
    q_filtered_ = m.q_rad;
    resync_ = false;
  }
  if (cfg_.q_filter_s > 0.0f) {
    q_filtered_ += cfg_.period_s / (cfg_.q_filter_s + cfg_.period_s) * (m.q_rad - q_filtered_);
  } else {
    q_filtered_ = m.q_rad;
  }
  const float q = q_filtered_;

  const MotionState cmd = traj_.advance(cfg_.period_s);
  // The level sees the error to the command this tick, in counts (the encoder's grid).
  const float u_s = dither_amplitude((cmd.q - q) / kRadPerCount, q / kRadPerCount);
  (void)dither_.set_amplitude(u_s);
  const float u_d = dither_.value(k);
  float lo;
  float hi;
  mixer_.authority(u_d, &lo, &hi);
  pid_.set_hold(update_hold(cmd));
  const float u_o = pid_.update(cmd.q, q, lo, hi);
  mixer_.mix(u_o, u_d, t.u);
  for (uint8_t i = 0; i < kMaxMotors; ++i) t.pwm[i] = pwm_duty(t.u[i]);

  const PidTerms& pt = pid_.terms();
  t.state = static_cast<uint8_t>(state_);
  t.q_target = traj_.target();
  t.q_s = cmd.q;
  t.v_s = cmd.v;
  t.u_o = u_o;
  t.u_d = u_d;
  t.u_p = pt.p;
  t.u_i = pt.i;
  t.u_dterm = pt.d;
  t.u_lo = lo;
  t.u_hi = hi;
  t.saturated = pt.saturated;
  t.u_s = dither_.enabled() ? u_s : 0.0f;
  t.stuck = level_.stuck();
  t.holding = holding_;
  t.stalled = stall_.update(u_o, q / kRadPerCount, cfg_.period_s);
  return t;
}

}  // namespace aha::control
