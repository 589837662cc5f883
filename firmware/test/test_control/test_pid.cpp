#include <doctest.h>
#include <math.h>
#include <string.h>

#include "fmath.hpp"
#include "pid.hpp"

using namespace aha::control;

namespace {
constexpr float kT = 0.015f;
constexpr float kBig = 1e6f;

PidGains gains(float kp, float ki = 0.0f, float kd = 0.0f, float tf = 0.0f) {
  return PidGains{kp, ki, kd, tf, 0.0f, 0.0f, false};
}
}  // namespace

TEST_CASE("pid: proportional on the error, clamped to the given range") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(100.0f)) == Status::Ok);
  pid.reset(0.0f);
  CHECK(pid.update(0.5f, 0.0f, -kBig, kBig) == doctest::Approx(50.0f));
  CHECK(pid.update(-0.5f, 0.0f, -kBig, kBig) == doctest::Approx(-50.0f));
  CHECK(pid.update(20.0f, 0.0f, -300.0f, 700.0f) == 700.0f);
  CHECK(pid.terms().saturated);
  CHECK(pid.update(-20.0f, 0.0f, -300.0f, 700.0f) == -300.0f);
}

TEST_CASE("pid: the stepped band is the upstream two-slope law") {
  Pid pid;
  const float band = 2.0f * kTwoPi / 4096.0f;  // 2 counts
  const float count = kTwoPi / 4096.0f;
  const float kp_fine = 30.0f / count;
  const float kp = 10.0f / count;
  REQUIRE(pid.set_gains(PidGains{kp, 0.0f, 0.0f, 0.0f, band, kp_fine, true}) == Status::Ok);
  CHECK(pid.proportional(count) == doctest::Approx(30.0f));
  CHECK(pid.proportional(-band) == doctest::Approx(-60.0f).epsilon(1e-4));
  // Just past the edge the slope is kp from zero: 10 PWM/count, a step down from 60 to 20.
  CHECK(pid.proportional(band * 1.0001f) == doctest::Approx(20.0f).epsilon(1e-3));
  CHECK(pid.proportional(-5.0f * count) == doctest::Approx(-50.0f).epsilon(1e-4));
}

TEST_CASE("pid: high-gain band is continuous and has the configured slopes") {
  Pid pid;
  const float band = 2.0f * kTwoPi / 4096.0f;  // 2 counts
  const float kp_fine = 30.0f * 4096.0f / kTwoPi;
  const float kp = 10.0f * 4096.0f / kTwoPi;
  REQUIRE(pid.set_gains(PidGains{kp, 0.0f, 0.0f, 0.0f, band, kp_fine, false}) == Status::Ok);
  CHECK(pid.proportional(band * 0.5f) == doctest::Approx(kp_fine * band * 0.5f));
  CHECK(pid.proportional(-band) == doctest::Approx(-60.0f).epsilon(1e-4));
  CHECK(pid.proportional(band * 1.0001f) == doctest::Approx(60.0f).epsilon(1e-3));
  CHECK(pid.proportional(-band * 3.0f) == doctest::Approx(-60.0f - kp * 2.0f * band));
  // Off by default: plain kp.
  Pid plain;
  REQUIRE(plain.set_gains(gains(kp)) == Status::Ok);
  CHECK(plain.proportional(band * 0.5f) == doctest::Approx(kp * band * 0.5f));
}

TEST_CASE("pid: holding switches the band off until it is switched back, and reset ends it") {
  Pid pid;
  const float count = kTwoPi / 4096.0f;
  const float kp = 10.0f / count;
  REQUIRE(pid.set_gains(PidGains{kp, 0.0f, 0.0f, 0.0f, 2.0f * count, 30.0f / count, false}) ==
          Status::Ok);
  pid.reset(0.0f);
  CHECK(pid.update(count, 0.0f, -kBig, kBig) == doctest::Approx(30.0f));
  pid.set_hold(true);
  CHECK(pid.holding());
  CHECK(pid.proportional(count) == doctest::Approx(10.0f));
  CHECK(pid.update(count, 0.0f, -kBig, kBig) == doctest::Approx(10.0f));
  CHECK(pid.update(-0.5f * count, 0.0f, -kBig, kBig) == doctest::Approx(-5.0f));
  pid.set_hold(false);
  CHECK(pid.update(count, 0.0f, -kBig, kBig) == doctest::Approx(30.0f));
  pid.set_hold(true);
  pid.reset(0.0f);
  CHECK_FALSE(pid.holding());
}

TEST_CASE("pid: derivative acts on the measurement, so a setpoint step gives no kick") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(0.0f, 0.0f, 10.0f)) == Status::Ok);
  pid.reset(0.0f);
  CHECK(pid.update(0.0f, 0.0f, -kBig, kBig) == 0.0f);
  CHECK(pid.update(5.0f, 0.0f, -kBig, kBig) == 0.0f);
  // Measurement ramp at 2 unit/s: D = -kd * 2.
  float y = 0.0f;
  float u = 0.0f;
  for (int k = 0; k < 5; ++k) {
    y += 2.0f * kT;
    u = pid.update(5.0f, y, -kBig, kBig);
  }
  CHECK(u == doctest::Approx(-20.0f).epsilon(1e-4));
}

TEST_CASE("pid: derivative low-pass is first order with alpha = tf / (tf + T)") {
  Pid pid;
  const float tf = 0.045f;
  REQUIRE(pid.set_gains(gains(0.0f, 0.0f, 1.0f, tf)) == Status::Ok);
  pid.reset(0.0f);
  const float alpha = tf / (tf + kT);
  float y = 0.0f;
  float expect = 0.0f;
  for (int k = 0; k < 40; ++k) {
    y += 1.0f * kT;
    expect = alpha * expect + (1.0f - alpha) * 1.0f;
    CHECK(pid.update(0.0f, y, -kBig, kBig) == doctest::Approx(-expect).epsilon(1e-4));
  }
  CHECK(expect > 0.99f);
}

TEST_CASE("pid: reset primes the derivative on the measurement (no kick)") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(0.0f, 0.0f, 100.0f)) == Status::Ok);
  pid.reset(0.0f);
  pid.update(0.0f, 0.0f, -kBig, kBig);
  pid.reset(1.0f);  // e.g. torque switched on at another position
  CHECK(pid.update(1.0f, 1.0f, -kBig, kBig) == 0.0f);
  pid.resync(3.0f);  // after missing measurements
  CHECK(pid.update(3.0f, 3.0f, -kBig, kBig) == 0.0f);
}

TEST_CASE("pid: integral accumulates ki * e * T") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(0.0f, 100.0f)) == Status::Ok);
  pid.reset(0.0f);
  for (int k = 0; k < 10; ++k) pid.update(1.0f, 0.0f, -kBig, kBig);
  CHECK(pid.integrator() == doctest::Approx(100.0f * 1.0f * kT * 10.0f));
}

TEST_CASE("pid: anti-windup: the integrator does not grow while the output is saturated") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(100.0f, 500.0f)) == Status::Ok);
  pid.reset(0.0f);
  const float lo = -650.0f;
  const float hi = 650.0f;
  for (int k = 0; k < 5; ++k) pid.update(1.0f, 0.0f, lo, hi);  // unsaturated: integrates
  const float i_before = pid.integrator();
  REQUIRE(i_before > 0.0f);
  for (int k = 0; k < 500; ++k) {
    CHECK(pid.update(20.0f, 0.0f, lo, hi) == hi);
  }
  CHECK(pid.integrator() == i_before);
  // Recovery: back to zero error, the output leaves saturation at once.
  const float u = pid.update(0.0f, 0.0f, lo, hi);
  CHECK(u < hi);
  CHECK(pid.integrator() <= hi);
}

TEST_CASE("pid: the integral term is held within +-i_max") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(0.0f, 1000.0f)) == Status::Ok);
  CHECK(pid.integral_limit() == Pid::kMaxIntegralLimit);
  REQUIRE(pid.set_integral_limit(50.0f) == Status::Ok);
  pid.reset(0.0f);
  for (int k = 0; k < 100; ++k) pid.update(1.0f, 0.0f, -kBig, kBig);
  CHECK(pid.integrator() == 50.0f);
  CHECK(pid.terms().i == 50.0f);
  for (int k = 0; k < 200; ++k) pid.update(-1.0f, 0.0f, -kBig, kBig);
  CHECK(pid.integrator() == -50.0f);
  // The output range still bounds it when it is the tighter one.
  for (int k = 0; k < 200; ++k) pid.update(1.0f, 0.0f, -20.0f, 20.0f);
  CHECK(pid.integrator() == 20.0f);
  // Zero: no integral action at all.
  REQUIRE(pid.set_integral_limit(0.0f) == Status::Ok);
  pid.update(1.0f, 0.0f, -kBig, kBig);
  CHECK(pid.integrator() == 0.0f);
  CHECK(pid.set_integral_limit(-1.0f) == Status::Negative);
  CHECK(pid.set_integral_limit(NAN) == Status::NotFinite);
  CHECK(pid.integral_limit() == 0.0f);
}

TEST_CASE("pid: integration toward the inside of the range is allowed while saturated") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(10.0f, 100.0f, 100.0f)) == Status::Ok);
  pid.reset(0.0f);
  for (int k = 0; k < 20; ++k) pid.update(0.5f, 0.0f, -100.0f, 100.0f);
  const float i0 = pid.integrator();
  REQUIRE(i0 > 0.0f);
  // Falling fast: the derivative term saturates the output high while the error is
  // negative; integrating that error pulls the output back in, so it is allowed.
  float y = 0.0f;
  for (int k = 0; k < 3; ++k) {
    y -= 0.1f;
    CHECK(pid.update(y - 0.1f, y, -100.0f, 100.0f) == 100.0f);
  }
  CHECK(pid.integrator() < i0);
}

TEST_CASE("pid: gain changes are bumpless") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(100.0f, 50.0f, 2.0f)) == Status::Ok);
  pid.reset(0.0f);
  float y = 0.0f;
  float u = 0.0f;
  for (int k = 0; k < 20; ++k) {
    y += 0.01f;
    u = pid.update(1.0f, y, -kBig, kBig);
  }
  REQUIRE(pid.set_gains(gains(400.0f, 50.0f, 8.0f)) == Status::Ok);
  // The same inputs again: only the integral step and the derivative filter move u.
  const float u_after = pid.update(1.0f, y + 0.01f, -kBig, kBig);
  CHECK(fabsf(u_after - u) < 50.0f * 1.0f * kT + 8.0f * 0.01f / kT + 1.0f);
  CHECK(fabsf(u_after - u) < 0.1f * 300.0f * (1.0f - y));  // far below the P jump
}

TEST_CASE("pid: with ki = 0 a gain change ramps in instead of stepping") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(100.0f)) == Status::Ok);
  pid.reset(0.0f);
  const float u0 = pid.update(1.0f, 0.0f, -kBig, kBig);
  REQUIRE(u0 == doctest::Approx(100.0f));
  REQUIRE(pid.set_gains(gains(200.0f)) == Status::Ok);
  const float u1 = pid.update(1.0f, 0.0f, -kBig, kBig);
  CHECK(u1 > u0);
  CHECK(u1 - u0 < 10.0f);  // not the 100 PWM step
  float u = u1;
  for (int k = 0; k < 200; ++k) u = pid.update(1.0f, 0.0f, -kBig, kBig);
  CHECK(u == doctest::Approx(200.0f).epsilon(1e-3));
}

TEST_CASE("pid: setters reject bad input and keep the state") {
  Pid pid;
  const PidGains good = PidGains{10.0f, 1.0f, 0.5f, 0.03f, 0.001f, 30.0f, false};
  REQUIRE(pid.set_gains(good) == Status::Ok);
  pid.reset(0.0f);
  pid.update(1.0f, 0.0f, -kBig, kBig);
  const float integ = pid.integrator();
  PidGains bad = good;
  bad.kp = -1.0f;
  CHECK(pid.set_gains(bad) == Status::Negative);
  bad = good;
  bad.ki = NAN;
  CHECK(pid.set_gains(bad) == Status::NotFinite);
  bad = good;
  bad.kd = INFINITY;
  CHECK(pid.set_gains(bad) == Status::NotFinite);
  bad = good;
  bad.d_filter_s = -0.1f;
  CHECK(pid.set_gains(bad) == Status::Negative);
  bad = good;
  bad.d_filter_s = 100.0f;
  CHECK(pid.set_gains(bad) == Status::OutOfRange);
  bad = good;
  bad.band_rad = 2.0f;
  CHECK(pid.set_gains(bad) == Status::OutOfRange);
  bad = good;
  bad.kp_band = 1e8f;
  CHECK(pid.set_gains(bad) == Status::OutOfRange);
  CHECK(memcmp(&pid.gains(), &good, sizeof good) == 0);
  CHECK(pid.integrator() == integ);

  CHECK(pid.set_period(0.0f) == Status::NotPositive);
  CHECK(pid.set_period(-0.01f) == Status::NotPositive);
  CHECK(pid.set_period(NAN) == Status::NotFinite);
  CHECK(pid.set_period(2.0f) == Status::OutOfRange);
  CHECK(pid.period() == Pid::kDefaultPeriod);
}

TEST_CASE("pid: non-finite inputs or an inverted range leave the state untouched") {
  Pid pid;
  REQUIRE(pid.set_gains(gains(10.0f, 10.0f, 1.0f)) == Status::Ok);
  pid.reset(0.0f);
  pid.update(1.0f, 0.0f, -kBig, kBig);
  const float integ = pid.integrator();
  CHECK(pid.update(NAN, 0.0f, -kBig, kBig) == 0.0f);
  CHECK(pid.update(1.0f, INFINITY, -kBig, kBig) == 0.0f);
  CHECK(pid.update(1.0f, 0.0f, 5.0f, -5.0f) == 0.0f);
  CHECK(pid.integrator() == integ);
  CHECK(is_finite(pid.update(1.0f, 0.0f, -kBig, kBig)));
}
