// Per-tick quantities come from times: the same law in seconds at any tick period.
#include <doctest.h>

#include "fakes.hpp"

using namespace aha;
using fake::Rig;

namespace {

constexpr uint8_t kReadInstr = 0x02;  // a unicast READ: the health block of one servo

// Health READs during `span_us` of ticking at `period_us`, health on.
size_t health_reads(uint32_t period_us, uint32_t span_us) {
  Rig rig;
  rig.options.tick_period_us = period_us;
  rig.make();
  rig.send(proto::SetTelemetry{0, 150});
  rig.ticks(2);
  rig.bus.requests.clear();
  rig.ticks(static_cast<int>(span_us / period_us));
  return rig.bus.count_instr(kReadInstr);
}

// The dither period of a joint configuration at this tick period, in seconds.
float dither_period_s(const proto::JointConfig& c, uint32_t period_us) {
  control::JointConfig k;
  REQUIRE(app::to_control(c, period_us, k).ok());
  return static_cast<float>(k.dither_period) * static_cast<float>(period_us) * 1e-6f;
}

}  // namespace

TEST_CASE("health reads keep their period in seconds at 15 ms and 5 ms ticks") {
  const uint32_t span_us = 600000;
  const size_t slow = health_reads(15000, span_us);
  const size_t fast = health_reads(5000, span_us);
  CHECK(slow == span_us / app::ServoJoints::kHealthReadIntervalUs);
  CHECK(fast == slow);
}

TEST_CASE("the dither keeps its period in seconds at 15 ms and 5 ms ticks") {
  app::JointTable t;
  app::default_table(proto::BoardRole::kArm, t);
  proto::JointConfig c = t.joints[0].cfg;
  c.dither_enable = true;
  c.dither_period = 4;  // 4 reference ticks: 60 ms
  CHECK(dither_period_s(c, 15000) == doctest::Approx(0.060f));
  CHECK(dither_period_s(c, 5000) == doctest::Approx(dither_period_s(c, 15000)));
  CHECK(dither_period_s(c, 2500) == doctest::Approx(0.060f));
  // Rounded to whole ticks within the dither's bounds.
  // An even count of ticks: both signs equally long.
  c.dither_period = 2;  // 30 ms
  control::JointConfig k;
  REQUIRE(app::to_control(c, 10000, k).ok());
  CHECK(k.dither_period == 4);
  REQUIRE(app::to_control(c, 5000, k).ok());
  CHECK(k.dither_period == 6);
  REQUIRE(app::to_control(c, 100000, k).ok());
  CHECK(k.dither_period == control::Dither::kMinPeriod);
}

TEST_CASE("SET_TICK_RATE: a new period between ticks, refused when powered or the bus is too slow") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.ticks(3);
  auto out = rig.send(proto::SetTickRate{5000});
  CHECK(fake::is_ack(out, proto::MsgId::kSetTickRate));
  CHECK(b.tick_period_us() == 5000);
  CHECK(b.controller(0).config().period_s == doctest::Approx(0.005f));
  rig.ticks(3);
  // Twelve servos' SYNC_READ and SYNC_WRITE do not fit in 80 % of 1 ms.
  out = rig.send(proto::SetTickRate{1000});
  CHECK(fake::error_code(out) == proto::ErrorCode::kOutOfRange);
  CHECK(b.tick_period_us() == 5000);
  out = rig.send(proto::SetTorque{0x01, true});
  REQUIRE(fake::is_ack(out, proto::MsgId::kSetTorque));
  out = rig.send(proto::SetTickRate{15000});
  CHECK(fake::error_code(out) == proto::ErrorCode::kBusy);
  CHECK(b.tick_period_us() == 5000);
}

TEST_CASE("SET_TICK_RATE on a lift board: not supported") {
  Rig rig(proto::BoardRole::kLift);
  app::Board& b = rig.make();
  const uint32_t before = b.tick_period_us();
  CHECK(fake::error_code(rig.send(proto::SetTickRate{5000})) == proto::ErrorCode::kNotSupported);
  CHECK(b.tick_period_us() == before);
}
