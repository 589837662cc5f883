#include "pid.hpp"

#include "fmath.hpp"

namespace aha::control {

Pid::Pid()
    : gains_{0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, false},
      period_(kDefaultPeriod),
      i_max_(kMaxIntegralLimit),
      integ_(0.0f),
      y_prev_(0.0f),
      rate_(0.0f),
      e_last_(0.0f),
      lo_last_(0.0f),
      hi_last_(0.0f),
      primed_(false),
      hold_(false),
      terms_{0.0f, 0.0f, 0.0f, 0.0f, false} {}

float Pid::shaped_p(const PidGains& g, float e) {
  const float w = g.band_rad;
  if (w <= 0.0f || fabsf(e) <= w) return (w > 0.0f ? g.kp_band : g.kp) * e;
  // The upstream two-slope law (30 then 10 PWM/count) steps down at the edge. The
  // continuous form continues from the edge instead: a falling characteristic there can
  // hold a limit cycle.
  if (g.band_stepped) return g.kp * e;
  const float edge = g.kp_band * w;
  return e > 0.0f ? edge + g.kp * (e - w) : -edge + g.kp * (e + w);
}

Status Pid::validate(const PidGains& g) {
  const float v[] = {g.kp, g.ki, g.kd, g.kp_band};
  for (float x : v) {
    const Status st = check_nonneg(x, kMaxGain);
    if (st != Status::Ok) return st;
  }
  const Status st = check_nonneg(g.d_filter_s, kMaxFilter);
  if (st != Status::Ok) return st;
  return check_nonneg(g.band_rad, kMaxBand);
}

Status Pid::set_gains(const PidGains& g) {
  const Status st = validate(g);
  if (st != Status::Ok) return st;

  if (primed_) {
    const float p_old = shaped_p(gains_, e_last_);
    const float p_new = shaped_p(g, e_last_);
    const float d_old = -gains_.kd * rate_;
    const float d_new = -g.kd * rate_;
    integ_ = clamp_integral(integ_ + (p_old - p_new) + (d_old - d_new), lo_last_, hi_last_);
  }
  gains_ = g;
  return Status::Ok;
}

Status Pid::set_period(float period_s) {
  const Status st = check_positive(period_s, kMinPeriod, kMaxPeriod);
  if (st != Status::Ok) return st;
  period_ = period_s;
  return Status::Ok;
}

Status Pid::set_integral_limit(float i_max) {
  const Status st = check_nonneg(i_max, kMaxIntegralLimit);
  if (st != Status::Ok) return st;
  i_max_ = i_max;
  return Status::Ok;
}

float Pid::clamp_integral(float x, float lo, float hi) const {
  return clamp_f(clamp_f(x, lo, hi), -i_max_, i_max_);
}

void Pid::reset(float measurement) {
  integ_ = 0.0f;
  e_last_ = 0.0f;
  lo_last_ = 0.0f;
  hi_last_ = 0.0f;
  terms_ = PidTerms{0.0f, 0.0f, 0.0f, 0.0f, false};
  hold_ = false;
  resync(measurement);
}

void Pid::resync(float measurement) {
  if (!is_finite(measurement)) return;
  y_prev_ = measurement;
  rate_ = 0.0f;
  primed_ = true;
}

float Pid::update(float setpoint, float measurement, float lo, float hi) {
  if (!is_finite(setpoint) || !is_finite(measurement) || !is_finite(lo) || !is_finite(hi) ||
      lo > hi) {
    return 0.0f;
  }
  if (!primed_) resync(measurement);
  const float T = period_;
  const float e = setpoint - measurement;

  // Backward-Euler low-pass of the measured rate; alpha = 0 means unfiltered.
  const float raw_rate = (measurement - y_prev_) / T;
  const float tf = gains_.d_filter_s;
  const float alpha = tf / (tf + T);
  rate_ = alpha * rate_ + (1.0f - alpha) * raw_rate;
  y_prev_ = measurement;

  const float p = proportional(e);
  const float d = -gains_.kd * rate_;

  if (gains_.ki > 0.0f) {
    // Conditional integration: skip the step that would push an output already at
    // its limit further out. The range is the caller's real headroom, so the
    // integrator stops exactly where more command has no effect on any motor.
    const float di = gains_.ki * e * T;
    const float u_pre = p + integ_ + d;
    const bool deeper = (u_pre >= hi && di > 0.0f) || (u_pre <= lo && di < 0.0f);
    if (!deeper) integ_ += di;
  } else {
    integ_ *= kTransferBleed / (kTransferBleed + T);
  }
  // The integrator alone never holds more than the full authority, nor more than i_max.
  integ_ = clamp_integral(integ_, lo, hi);

  const float u_raw = p + integ_ + d;
  const float u = clamp_f(u_raw, lo, hi);
  terms_ = PidTerms{p, integ_, d, u, u_raw != u};
  e_last_ = e;
  lo_last_ = lo;
  hi_last_ = hi;
  return u;
}

}  // namespace aha::control
