#include <doctest.h>
#include <math.h>

#include "stall_watch.hpp"
#include "stiction_level.hpp"

using namespace aha::control;

namespace {
constexpr float kT = 0.015f;

// Ticks of a joint held still at q with a constant error; returns the last level.
float hold(StictionLevel& s, float error, float q, int ticks) {
  float u = s.level();
  for (int k = 0; k < ticks; ++k) u = s.update(error, q, kT);
  return u;
}
}  // namespace

TEST_CASE("stiction level: rises only while stuck off target, after the still time") {
  StictionLevel s;
  s.start(60.0f, 0.0f);
  // Two ticks of rest are less than still_s (45 ms): nothing changes yet.
  CHECK(hold(s, 2.0f, 0.0f, 2) == doctest::Approx(60.0f));
  const float after = hold(s, 2.0f, 0.0f, 50);
  CHECK(after == doctest::Approx(60.0f + 300.0f * kT * 49.5f).epsilon(0.02));
  CHECK(s.stuck());
  // On target and still: kept.
  CHECK(hold(s, 0.5f, 0.0f, 50) == doctest::Approx(after));
}

TEST_CASE("stiction level: falls while moving near the target and on reversals") {
  StictionLevel s;
  s.start(100.0f, 0.0f);
  // Moving toward the target from far away: kept (the joint is doing what it should).
  // The first tick of a move is not motion yet: the mean has not followed the sample.
  CHECK(s.update(10.0f, 4.0f, kT) == doctest::Approx(100.0f));
  CHECK(s.update(8.0f, 8.0f, kT) == doctest::Approx(100.0f));
  const float stood = s.mean_q();  // motion: where the joint stood is now the mean
  CHECK(stood == doctest::Approx(2.0f));
  // Less than the motion threshold is no motion (a quarter-count step).
  CHECK(s.update(7.0f, stood + 1.0f, kT) == doctest::Approx(100.0f));
  // Moving within the error band: falls.
  CHECK(s.update(0.5f, stood + 8.0f, kT) == doctest::Approx(100.0f - 300.0f * kT));
  // Reversing, even far from the target: falls.
  const float before = s.level();
  int ticks = 0;
  while (s.level() == before && ticks < 10) {
    s.update(5.0f, -20.0f, kT);
    ++ticks;
  }
  CHECK(s.level() == doctest::Approx(before - 300.0f * kT));
  CHECK_FALSE(s.stuck());
}

namespace {
// Encoder noise of half a count standard deviation on the mean of a joint's encoders
// (one count on each of four encoders), on its quarter-count grid: a fixed pseudo-random
// sequence.
struct Noise {
  uint32_t state = 12345u;
  float next() {
    float sum = 0.0f;
    for (int i = 0; i < 4; ++i) {
      state = state * 1664525u + 1013904223u;
      sum += static_cast<float>(state >> 8) / 16777216.0f - 0.5f;  // uniform +-0.5
    }
    return roundf(sum * 0.85f * 4.0f) / 4.0f;  // std ~0.5 count
  }
};
}  // namespace

TEST_CASE("stiction level: encoder noise on a joint at rest neither raises nor bleeds it") {
  // At rest half a count from the target (within it), at rest 1.5 counts off (stuck: it
  // must rise), and the noise only ever on the sample.
  StictionLevel s;
  Noise noise;
  s.start(100.0f, 0.0f);
  float lo = s.level();
  float hi = s.level();
  for (int k = 0; k < 2000; ++k) {  // 30 s
    const float q = 0.5f + noise.next();
    s.update(1.0f - q, q, kT);  // the target at 1 count, the shaft at 0.5
    lo = fminf(lo, s.level());
    hi = fmaxf(hi, s.level());
  }
  // On the raw sample alone the level went from floor to ceiling and back.
  CHECK(hi - lo <= 30.0f);
  // Stuck 2 counts off target under the same noise: it still rises.
  const float before = s.level();
  for (int k = 0; k < 100; ++k) {
    const float q = 0.5f + noise.next();
    s.update(2.5f - q, q, kT);
  }
  CHECK(s.level() > before + 100.0f);
}

TEST_CASE("stiction level: bounded by floor and ceiling whatever the inputs") {
  StictionLevel s;
  StictionLevelConfig c = StictionLevel::default_config();
  c.floor = 30.0f;
  c.ceiling = 90.0f;
  REQUIRE(s.configure(c) == Status::Ok);
  s.start(500.0f, 0.0f);
  CHECK(s.level() == 90.0f);
  CHECK(hold(s, 50.0f, 0.0f, 1000) == 90.0f);
  // Hunting around the target forever (4 counts, 12 ticks a cycle): never below the floor.
  for (int k = 0; k < 2000; ++k) s.update(0.0f, (k / 6) % 2 != 0 ? 4.0f : 0.0f, kT);
  CHECK(s.level() == 30.0f);
  // Garbage keeps the level.
  CHECK(s.update(NAN, 0.0f, kT) == 30.0f);
  CHECK(s.update(5.0f, INFINITY, kT) == 30.0f);
  CHECK(s.update(5.0f, 0.0f, -1.0f) == 30.0f);
  s.start(NAN, 0.0f);
  CHECK(s.level() == 30.0f);
}

TEST_CASE("stiction level: configuration checked as a whole") {
  StictionLevel s;
  StictionLevelConfig c = StictionLevel::default_config();
  c.floor = 100.0f;
  c.ceiling = 50.0f;
  CHECK(s.configure(c) == Status::BadRange);
  c = StictionLevel::default_config();
  c.motion_counts = 0.0f;
  CHECK(s.configure(c) == Status::NotPositive);
  c = StictionLevel::default_config();
  c.rise_per_s = NAN;
  CHECK(s.configure(c) == Status::NotFinite);
  CHECK(s.config().ceiling == StictionLevel::default_config().ceiling);
}

TEST_CASE("stall watch: high effort without motion trips after the set time") {
  StallWatch w;
  w.reset(0.0f);
  int ticks = 0;
  while (!w.update(500.0f, 0.5f, kT) && ticks < 1000) ++ticks;
  // 0.3 s at 15 ms: the 20th tick trips (float sums may take one more).
  CHECK(ticks >= 19);
  CHECK(ticks <= 21);
  CHECK(w.stalled());
  CHECK(w.update(0.0f, 50.0f, kT));  // latched until reset
  w.reset(50.0f);
  CHECK_FALSE(w.stalled());
}

TEST_CASE("stall watch: motion, low effort or a disabled watch never trip") {
  StallWatch w;
  w.reset(0.0f);
  // Moving 3 counts per 10 ticks at full effort: a joint doing its work.
  for (int k = 0; k < 2000; ++k) CHECK_FALSE(w.update(900.0f, 0.3f * static_cast<float>(k), kT));
  // Pressing at just below the threshold for a minute: a held load.
  w.reset(0.0f);
  for (int k = 0; k < 4000; ++k) CHECK_FALSE(w.update(299.0f, 0.0f, kT));
  // Bursts of high effort shorter than the time, separated by low effort.
  for (int k = 0; k < 4000; ++k) CHECK_FALSE(w.update(k % 15 < 10 ? 600.0f : 0.0f, 0.0f, kT));
  StallConfig off = StallWatch::default_config();
  off.effort_pwm = 0.0f;
  REQUIRE(w.configure(off) == Status::Ok);
  for (int k = 0; k < 100; ++k) CHECK_FALSE(w.update(1000.0f, 0.0f, kT));
}

TEST_CASE("stall watch: untrusted inputs") {
  StallWatch w;
  w.reset(0.0f);
  int ticks = 0;
  while (!w.update(NAN, 0.0f, kT) && ticks < 100) ++ticks;
  CHECK(ticks < 25);  // a non-finite effort is not small
  StallConfig c = StallWatch::default_config();
  c.time_s = 0.0f;
  CHECK(w.configure(c) == Status::NotPositive);
  c = StallWatch::default_config();
  c.effort_pwm = 2000.0f;
  CHECK(w.configure(c) == Status::OutOfRange);
}

TEST_CASE("the confirming mean spans the same time at any tick period") {
  const float mean_s = StictionLevel::default_config().mean_s;
  CHECK(StictionLevel::mean_ticks(mean_s, 0.015f) == 6);
  CHECK(StictionLevel::mean_ticks(mean_s, 0.005f) == 18);
  CHECK(StictionLevel::mean_ticks(mean_s, 0.0025f) == 36);
  CHECK(StictionLevel::mean_ticks(mean_s, 0.001f) == StictionLevel::kMaxMeanTicks);
  CHECK(StictionLevel::mean_ticks(mean_s, 1.0f) == 1);
}
