// PID position controller producing a PWM command (servo units, +-1000 = +-100 %).
//
// Proportional on the error, derivative on the measurement through a first-order
// low-pass, integral with conditional-integration anti-windup against the output
// range [lo, hi] that the caller computes for this tick (the real motor headroom); the
// integral term is also held within +-i_max.
#pragma once
#include <stdint.h>

#include "status.hpp"

namespace aha::control {

struct PidGains {
  float kp;          // PWM/rad outside the band
  float ki;          // PWM/(rad*s)
  float kd;          // PWM*s/rad, applied to the measured rate (not the error)
  float d_filter_s;  // time constant of the derivative low-pass, s (0: unfiltered)
  float band_rad;    // half-width of the high-gain error band, rad (0: off)
  float kp_band;     // PWM/rad inside the band
  // false: outside the band the slope kp continues from the band edge (continuous);
  // true: u = kp * e outside the band (the upstream two-slope law, a step at the edge).
  bool band_stepped;
};

// Terms of the last update, PWM.
struct PidTerms {
  float p;
  float i;
  float d;
  float u;           // clamped output
  bool saturated;    // the unclamped sum was outside [lo, hi]
};

class Pid {
 public:
  static constexpr float kMaxGain = 1.0e7f;        // any gain, in its own units
  static constexpr float kMaxFilter = 10.0f;       // s
  static constexpr float kMaxBand = 1.0f;          // rad
  static constexpr float kMinPeriod = 1.0e-4f;     // s
  static constexpr float kMaxPeriod = 1.0f;        // s
  static constexpr float kDefaultPeriod = 0.015f;  // s
  // With ki = 0 a gain change is absorbed by the integrator and then bled away
  // with this time constant, so a P-only loop gets a ramp instead of a step.
  static constexpr float kTransferBleed = 0.25f;   // s
  // Largest integral clamp, PWM; the default, so only the output range bounds it.
  static constexpr float kMaxIntegralLimit = 1.0e7f;

  // All gains 0, default period; reset() before the first update is optional.
  Pid();

  // All fields finite and >= 0 (Negative / NotFinite / OutOfRange otherwise).
  // Bumpless: the integrator absorbs the change of the P and D terms at the last
  // error and rate, so the output does not jump.
  Status set_gains(const PidGains& gains);
  // The checks set_gains applies, without applying anything.
  static Status validate(const PidGains& gains);
  // In [kMinPeriod, kMaxPeriod].
  Status set_period(float period_s);
  // Clamp of the integral term, PWM, in [0, kMaxIntegralLimit]: |i| <= i_max (0: no
  // integral action). Applied from the next update on.
  Status set_integral_limit(float i_max);

  // Clears the integrator and primes the derivative on this measurement, so the
  // next update has no derivative kick.
  void reset(float measurement);
  // Primes the derivative only (after a gap in the measurements); keeps the integrator.
  void resync(float measurement);

  // One tick. Returns u in [lo, hi]. Non-finite inputs or lo > hi return 0 and leave
  // the state untouched.
  float update(float setpoint, float measurement, float lo, float hi);
  // Holding (a joint at rest at its command, JointController): the band's slope is off,
  // kp everywhere, from the next update on, until it is switched back.
  void set_hold(bool on) { hold_ = on; }
  bool holding() const { return hold_; }

  // P term as a function of the error (piecewise linear with the band; kp while holding).
  float proportional(float error) const {
    return hold_ ? gains_.kp * error : shaped_p(gains_, error);
  }

  const PidGains& gains() const { return gains_; }
  float period() const { return period_; }
  float integral_limit() const { return i_max_; }
  float integrator() const { return integ_; }
  const PidTerms& terms() const { return terms_; }

 private:
  static float shaped_p(const PidGains& g, float e);
  // The integrator held within the output range and within +-i_max.
  float clamp_integral(float x, float lo, float hi) const;

  PidGains gains_;
  float period_;
  float i_max_;      // PWM
  float integ_;      // PWM
  float y_prev_;     // last measurement
  float rate_;       // filtered measured rate, unit/s
  float e_last_;     // last error
  float lo_last_;
  float hi_last_;
  bool primed_;
  bool hold_;
  PidTerms terms_;
};

}  // namespace aha::control
