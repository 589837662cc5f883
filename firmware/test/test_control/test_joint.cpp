#include <doctest.h>
#include <math.h>
#include <string.h>

#include "joint_controller.hpp"

using namespace aha::control;

namespace {

constexpr float kCountsPerRad = 4096.0f / 6.28318530717958647692f;

// Raw reading of a motor for a joint angle, given its offset and mount sign.
int32_t raw_for(float q_rad, int16_t offset, int8_t sign) {
  const int32_t c = static_cast<int32_t>(lroundf(q_rad * kCountsPerRad));
  int32_t r = (offset + sign * c) % 4096;
  if (r < 0) r += 4096;
  return r;
}

// Minimal coupled-joint plant: inertia with viscous damping driven by the net PWM.
struct Plant {
  float q = 0.0f;
  float v = 0.0f;
  void step(const JointTelemetry& t, const JointConfig& c, float dt) {
    float net = 0.0f;
    for (uint8_t i = 0; i < c.n_motors; ++i) net += static_cast<float>(c.mount[i]) * t.u[i];
    const float acc = 0.02f * net - 8.0f * v;
    v += acc * dt;
    q += v * dt;
  }
  void read(const JointConfig& c, int32_t* raw) const {
    for (uint8_t i = 0; i < c.n_motors; ++i) raw[i] = raw_for(q, c.offset_counts[i], c.mount[i]);
  }
};

bool same(const JointConfig& a, const JointConfig& b) { return memcmp(&a, &b, sizeof a) == 0; }

// j configured with c, enabled and started at the reading raw (two motors).
void start(JointController& j, const JointConfig& c, const int32_t* raw) {
  REQUIRE(JointController::validate(c) == Status::Ok);
  REQUIRE(j.configure(c) == Status::Ok);
  j.enable();
  j.step(raw, 2);
}

}  // namespace

TEST_CASE("joint: defaults are valid and follow the design notes") {
  const JointConfig c = JointController::default_config();
  CHECK(JointController::validate(c) == Status::Ok);
  CHECK(c.period_s == 0.015f);
  CHECK(c.u_max == 800.0f);
  CHECK(c.u_bias == 150.0f);
  CHECK(c.u_dither == 60.0f);
  CHECK(c.gains.kp == doctest::Approx(10.0f * kCountsPerRad));
  CHECK(c.gains.band_rad == 0.0f);
  JointController j;
  CHECK(same(j.config(), c));
  CHECK(j.state() == JointState::Disabled);
}

TEST_CASE("joint: disabled gives PWM 0 and rejects targets") {
  JointController j;
  const int32_t raw[] = {2048, 2048};
  const JointTelemetry& t = j.step(raw, 2);
  CHECK(t.valid);
  CHECK_FALSE(t.fault);
  for (int i = 0; i < 4; ++i) {
    CHECK(t.u[i] == 0.0f);
    CHECK(t.pwm[i] == 0);
  }
  CHECK(j.set_target(0.5f) == Status::Disabled);
}

TEST_CASE("joint: enable is bumpless: command starts at the measured position at rest") {
  JointController j;
  const JointConfig& c = j.config();
  int32_t raw[2];
  const float q0 = 0.7f;
  raw[0] = raw_for(q0, c.offset_counts[0], c.mount[0]);
  raw[1] = raw_for(q0, c.offset_counts[1], c.mount[1]);
  j.step(raw, 2);
  j.enable();
  CHECK(j.state() == JointState::Enabling);
  const JointTelemetry t = j.step(raw, 2);  // a copy: step() reuses its buffer
  CHECK(j.state() == JointState::Enabled);
  CHECK(t.q_s == t.q);
  CHECK(t.v_s == 0.0f);
  CHECK(t.u_o == 0.0f);
  // Only dither and bias reach the motors; the bias cancels in the joint.
  CHECK(fabsf(t.u[0]) == doctest::Approx(fabsf(t.u_d + 150.0f)));
  CHECK(fabsf(t.u[1]) == doctest::Approx(fabsf(t.u_d - 150.0f)));
  const JointTelemetry t2 = j.step(raw, 2);
  CHECK(t2.u_o == 0.0f);
  CHECK(t2.u_d == -t.u_d);
}

TEST_CASE("joint: a target set while enabling is applied when the joint starts") {
  JointController j;
  const int32_t raw[] = {2048, 2048};
  j.enable();
  CHECK(j.set_target(0.4f) == Status::Ok);
  const JointTelemetry& t = j.step(raw, 2);
  CHECK(t.q_target == 0.4f);
  CHECK(t.q_s > 0.0f);
  CHECK(t.q_s < 0.01f);
}

TEST_CASE("joint: closed loop on a simple plant reaches the target") {
  JointController j;
  JointConfig c = j.config();
  c.mount[1] = -1;
  c.offset_counts[0] = 1000;
  c.offset_counts[1] = 3000;
  c.gains.kd = 20.0f;
  REQUIRE(j.configure(c) == Status::Ok);
  Plant p;
  int32_t raw[2];
  p.read(c, raw);
  j.enable();
  j.step(raw, 2);
  REQUIRE(j.set_target(1.0f) == Status::Ok);
  float max_q = -10.0f;
  for (int k = 0; k < 400; ++k) {
    p.read(c, raw);
    const JointTelemetry& t = j.step(raw, 2);
    CHECK(t.valid);
    for (int i = 0; i < 2; ++i) CHECK(fabsf(t.u[i]) <= 800.0f);
    p.step(t, c, c.period_s);
    max_q = fmaxf(max_q, p.q);
  }
  CHECK(j.telemetry().q_s == 1.0f);
  CHECK(p.q == doctest::Approx(1.0f).epsilon(0.01));
  CHECK(max_q < 1.05f);
}

TEST_CASE("joint: an invalid measurement gives PWM 0 and a fault, then recovers") {
  JointController j;
  const int32_t good[] = {2100, 2100};
  const int32_t bad[] = {-1, 5000};
  j.enable();
  j.step(good, 2);
  REQUIRE(j.set_target(0.5f) == Status::Ok);
  for (int k = 0; k < 5; ++k) j.step(good, 2);
  const JointTelemetry& f = j.step(bad, 2);
  CHECK(f.fault);
  CHECK_FALSE(f.valid);
  CHECK(f.invalid_run == 1);
  for (int i = 0; i < 4; ++i) CHECK(f.u[i] == 0.0f);
  j.step(bad, 2);
  CHECK(j.telemetry().invalid_run == 2);
  const JointTelemetry& g = j.step(good, 2);
  CHECK_FALSE(g.fault);
  CHECK(g.invalid_run == 0);
  CHECK(g.u_o > 0.0f);
  // One motor failing is not a fault: the other carries the measurement.
  const int32_t half[] = {-1, 2100};
  const JointTelemetry& h = j.step(half, 2);
  CHECK_FALSE(h.fault);
  CHECK(h.n_used == 1);
}

TEST_CASE("joint: targets outside the position limits are rejected") {
  JointController j;
  const int32_t raw[] = {2048, 2048};
  j.enable();
  j.step(raw, 2);
  REQUIRE(j.set_position_limits(-1.0f, 1.0f) == Status::Ok);
  CHECK(j.set_target(1.01f) == Status::OutOfRange);
  CHECK(j.set_target(-1.5f) == Status::OutOfRange);
  CHECK(j.set_target(NAN) == Status::NotFinite);
  CHECK(j.trajectory().target() == 0.0f);
  REQUIRE(j.set_target(0.9f) == Status::Ok);
  // New limits that exclude the current target are refused.
  CHECK(j.set_position_limits(-1.0f, 0.5f) == Status::OutOfRange);
  CHECK(j.config().q_max == 1.0f);
}

TEST_CASE("joint: the motor layout cannot change while enabled") {
  JointController j;
  const int32_t raw[] = {2048, 2048};
  j.enable();
  j.step(raw, 2);
  JointConfig c = j.config();
  c.mount[1] = -1;
  CHECK(j.configure(c) == Status::Busy);
  c = j.config();
  c.offset_counts[0] = 10;
  CHECK(j.configure(c) == Status::Busy);
  c = j.config();
  c.gains.kp = 1000.0f;
  CHECK(j.configure(c) == Status::Ok);
  j.disable();
  c.mount[1] = -1;
  CHECK(j.configure(c) == Status::Ok);
}

TEST_CASE("joint: every setter rejects bad input and leaves the config untouched") {
  JointController j;
  const JointConfig before = j.config();
  PidGains g = before.gains;
  g.kp = -1.0f;
  CHECK(j.set_gains(g) == Status::Negative);
  CHECK(j.set_motion_limits(NAN, 1.0f) == Status::NotFinite);
  CHECK(j.set_motion_limits(1.0f, 0.0f) == Status::NotPositive);
  CHECK(j.set_position_limits(1.0f, -1.0f) == Status::BadRange);
  CHECK(j.set_position_limits(-4.0f, 1.0f) == Status::OutOfRange);
  CHECK(j.set_position_limits(-1.0f, INFINITY) == Status::NotFinite);
  CHECK(j.set_dither(-1.0f, true) == Status::Negative);
  CHECK(j.set_dither(700.0f, true) == Status::OutOfRange);  // 700 + 150 > 800
  CHECK(j.set_counter_drive(NAN, true) == Status::NotFinite);
  CHECK(j.set_counter_drive(1200.0f, true) == Status::OutOfRange);
  CHECK(j.set_u_max(0.0f) == Status::NotPositive);
  CHECK(j.set_u_max(100.0f) == Status::OutOfRange);  // below bias + dither
  CHECK(j.set_u_max(2000.0f) == Status::OutOfRange);
  CHECK(j.set_period(0.0f) == Status::NotPositive);
  CHECK(j.set_period(NAN) == Status::NotFinite);
  JointConfig c = before;
  c.n_motors = 5;
  CHECK(j.configure(c) == Status::BadCount);
  c = before;
  c.bias[0] = 1;
  c.bias[1] = 1;
  CHECK(j.configure(c) == Status::Unbalanced);
  c = before;
  c.mount[0] = 0;
  CHECK(j.configure(c) == Status::BadSign);
  c = before;
  c.offset_counts[1] = 4096;
  CHECK(j.configure(c) == Status::OutOfRange);
  CHECK(same(j.config(), before));
  // Valid changes take effect.
  CHECK(j.set_dither(700.0f, false) == Status::Ok);
  CHECK(j.config().u_dither == 700.0f);
  CHECK_FALSE(j.config().dither_on);
}

TEST_CASE("joint: the dither period and the integral clamp reach their parts") {
  JointController j;
  JointConfig c = j.config();
  c.dither_period = 4;
  c.i_max = 120.0f;
  REQUIRE(j.configure(c) == Status::Ok);
  CHECK(j.pid().integral_limit() == 120.0f);
  const auto configure_with = [&](void (*change)(JointConfig&)) {
    JointConfig bad = c;
    change(bad);
    return j.configure(bad);
  };
  CHECK(configure_with([](JointConfig& b) { b.i_max = -1.0f; }) == Status::Negative);
  CHECK(configure_with([](JointConfig& b) { b.i_max = NAN; }) == Status::NotFinite);
  CHECK(configure_with([](JointConfig& b) { b.dither_period = 1; }) == Status::OutOfRange);
  CHECK(configure_with([](JointConfig& b) { b.dither_period = 255; }) == Status::OutOfRange);
  CHECK(j.config().i_max == 120.0f);
  const int32_t raw[] = {2048, 2048};
  j.enable();
  const float expect[] = {60.0f, 60.0f, -60.0f, -60.0f};
  for (uint32_t k = 0; k < 12; ++k) CHECK(j.step(raw, 2).u_d == expect[k % 4]);
}

TEST_CASE("joint: telemetry exposes the mixer output and its register encoding") {
  JointController j;
  JointConfig c = j.config();
  c.n_motors = 4;
  const int8_t mount[] = {1, -1, 1, -1};
  const int8_t bias[] = {1, 1, -1, -1};
  for (int i = 0; i < 4; ++i) {
    c.mount[i] = mount[i];
    c.bias[i] = bias[i];
    c.offset_counts[i] = 2048;
  }
  REQUIRE(j.configure(c) == Status::Ok);
  int32_t raw[4];
  for (int i = 0; i < 4; ++i) raw[i] = raw_for(0.0f, 2048, mount[i]);
  j.enable();
  j.step(raw, 4);
  REQUIRE(j.set_target(0.3f) == Status::Ok);
  for (int k = 0; k < 10; ++k) {
    const JointTelemetry& t = j.step(raw, 4);
    CHECK(t.n_motors == 4);
    for (int i = 0; i < 4; ++i) {
      const float expect = static_cast<float>(mount[i]) *
                           fminf(800.0f, fmaxf(-800.0f, t.u_o + t.u_d + bias[i] * 150.0f));
      CHECK(t.u[i] == doctest::Approx(expect));
      CHECK(t.pwm[i] == pwm_duty(t.u[i]));
    }
    CHECK(t.u_o <= t.u_hi);
    CHECK(t.u_o >= t.u_lo);
  }
}

TEST_CASE("joint: the adapting dither climbs while the joint is held off target, then falls") {
  JointConfig c = JointController::default_config();
  c.stiction_adapt = true;
  JointController j;
  const int32_t raw[] = {2048, 2048};
  start(j, c, raw);
  REQUIRE(j.set_target(3.0f / kCountsPerRad) == Status::Ok);  // 3 counts away, never reached
  float u_s = 0.0f;
  for (int k = 0; k < 100; ++k) u_s = j.step(raw, 2).u_s;
  CHECK(u_s > c.u_dither + 100.0f);
  CHECK(u_s <= c.stiction.ceiling);
  CHECK(j.telemetry().stuck);
  // The dither sign alternates at the adapted amplitude.
  const float d0 = j.step(raw, 2).u_d;
  const float d1 = j.step(raw, 2).u_d;
  CHECK(d0 == doctest::Approx(-d1));
  CHECK(fabsf(d0) > c.u_dither);
  // Arrived and hunting around the target (2 counts either side, 12 ticks a cycle): the
  // level falls back. (A rocking that turns every tick is not motion to the level: on
  // one sample it cannot be told from encoder noise.)
  const int32_t below[] = {2049, 2049};
  const int32_t above[] = {2053, 2053};
  for (int k = 0; k < 1000; ++k) u_s = j.step((k / 6) % 2 != 0 ? below : above, 2).u_s;
  CHECK(u_s < c.u_dither);
  // A fresh enable starts again from the configured amplitude.
  j.disable();
  j.enable();
  j.step(raw, 2);
  CHECK(j.telemetry().u_s == doctest::Approx(c.u_dither));
}

namespace {

// The adapting law with the near-target slope of the arm's counter-driven joints.
JointConfig holding_config() {
  JointConfig c = JointController::default_config();
  c.stiction_adapt = true;
  c.gains.band_rad = 2.0f / kCountsPerRad;
  c.gains.kp_band = 30.0f * kCountsPerRad;
  return c;
}

}  // namespace

TEST_CASE("joint: at rest at its command the joint holds with the slope kp until it moves") {
  const JointConfig c = holding_config();
  CHECK(c.hold_counts > 0.5f);  // the half count a reading at rest can be off
  CHECK(c.hold_counts < 0.75f);  // below the next reading of a noise-free joint of four
  JointController j;
  const int32_t raw[] = {2048, 2048};
  start(j, c, raw);
  const float half = 0.5f / kCountsPerRad;
  REQUIRE(j.set_target(half) == Status::Ok);  // half a count: a reading at rest can be off so far
  // While the command still moves, the near slope.
  const JointTelemetry& first = j.step(raw, 2);
  CHECK_FALSE(first.holding);
  for (int k = 0; k < 20; ++k) j.step(raw, 2);
  const JointTelemetry& t = j.step(raw, 2);
  REQUIRE(t.v_s == 0.0f);
  CHECK(t.holding);
  CHECK(t.u_p == doctest::Approx(c.gains.kp * half));  // 5 PWM, not the band's 15
  // A reading that flickers a count off (encoder noise) is neither motion nor a reason to
  // climb: the joint keeps holding and the level stays.
  const int32_t flicker[] = {2047, 2047};
  const float level = t.u_s;
  for (int k = 0; k < 60; ++k) {
    const JointTelemetry& f = j.step(k % 2 != 0 ? flicker : raw, 2);
    CHECK(f.holding);
    CHECK(f.u_s == level);
  }
  // A new command ends the hold at once.
  REQUIRE(j.set_target(3.0f / kCountsPerRad) == Status::Ok);
  CHECK_FALSE(j.step(raw, 2).holding);
  for (int k = 0; k < 20; ++k) j.step(raw, 2);
  const JointTelemetry& off = j.step(raw, 2);  // still, 3 counts short: not at its command
  CHECK(off.v_s == 0.0f);
  CHECK_FALSE(off.holding);
  CHECK(off.u_p == doctest::Approx(60.0f + 10.0f).epsilon(1e-3));  // the band's 60, then kp
  // So does motion: the joint arrives and holds again once it has been still.
  const int32_t there[] = {2051, 2051};
  CHECK_FALSE(j.step(there, 2).holding);
  bool held = false;
  for (int k = 0; k < 20; ++k) held = j.step(there, 2).holding;
  CHECK(held);
  const int32_t pushed[] = {2054, 2054};  // 3 counts away: the level's motion
  CHECK_FALSE(j.step(pushed, 2).holding);
}

TEST_CASE("joint: holding needs the adapting level and a positive band, and is validated") {
  JointConfig c = holding_config();
  c.hold_counts = -0.1f;
  CHECK(JointController::validate(c) == Status::Negative);
  c.hold_counts = StictionLevel::kMaxCounts * 2.0f;
  CHECK(JointController::validate(c) == Status::OutOfRange);
  const int32_t raw[] = {2048, 2048};
  for (int pass = 0; pass < 2; ++pass) {
    const bool adapt = pass != 0;
    c = holding_config();
    c.stiction_adapt = adapt;
    if (adapt) c.hold_counts = 0.0f;
    JointController j;
    REQUIRE(j.configure(c) == Status::Ok);
    j.enable();
    bool held = false;
    for (int k = 0; k < 40; ++k) held = held || j.step(raw, 2).holding;
    CHECK_FALSE(held);
  }
}

TEST_CASE("joint: the fixed law keeps u_s; the stall watch flags effort without motion") {
  JointController j;
  const JointConfig& c = j.config();
  CHECK_FALSE(c.stiction_adapt);
  const int32_t raw[] = {2048, 2048};
  j.enable();
  j.step(raw, 2);
  REQUIRE(j.set_target(0.5f) == Status::Ok);  // far: the command ramps away from a stuck shaft
  int stalled_at = -1;
  for (int k = 0; k < 400 && stalled_at < 0; ++k) {
    const JointTelemetry& t = j.step(raw, 2);
    CHECK(fabsf(t.u_d) == doctest::Approx(c.u_dither));
    if (t.stalled) stalled_at = k;
  }
  // Effort reaches 300 PWM once the command is 30 counts ahead, then 0.3 s more.
  REQUIRE(stalled_at > 0);
  CHECK(static_cast<float>(stalled_at) * c.period_s < 1.0f);
  // A joint that follows never stalls.
  JointController free_joint;
  Plant plant;
  free_joint.enable();
  int32_t r[2];
  plant.read(free_joint.config(), r);
  free_joint.step(r, 2);
  REQUIRE(free_joint.set_target(0.5f) == Status::Ok);
  for (int k = 0; k < 400; ++k) {
    plant.read(free_joint.config(), r);
    const JointTelemetry& t = free_joint.step(r, 2);
    CHECK_FALSE(t.stalled);
    plant.step(t, free_joint.config(), free_joint.config().period_s);
  }
}

TEST_CASE("joint: the measurement filter is validated and off by default") {
  JointConfig c = JointController::default_config();
  CHECK(c.q_filter_s == 0.0f);
  c.q_filter_s = -1.0f;
  CHECK(JointController::validate(c) == Status::Negative);
  c.q_filter_s = 0.03f;
  CHECK(JointController::validate(c) == Status::Ok);
  c.stiction_adapt = true;
  c.stiction.ceiling = 700.0f;  // with the 150 preload it would saturate the motors at rest
  CHECK(JointController::validate(c) == Status::OutOfRange);
}
