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

namespace {

// TELEMETRY frames during `span_us` after SET_TELEMETRY{divider} at 15 ms ticks, then
// SET_TICK_RATE to `period_us`.
size_t telemetry_frames(uint8_t divider, uint32_t period_us, uint32_t span_us) {
  Rig rig;
  app::Board& b = rig.make();
  REQUIRE(fake::is_ack(rig.send(proto::SetTelemetry{divider, 0}), proto::MsgId::kSetTelemetry));
  if (period_us != b.tick_period_us()) {
    REQUIRE(fake::is_ack(rig.send(proto::SetTickRate{period_us}), proto::MsgId::kSetTickRate));
  }
  rig.host.take();
  rig.ticks(static_cast<int>(span_us / period_us));
  return fake::Host::count(rig.host.take(), proto::MsgId::kTelemetry);
}

// Ticks from the gripper's servo going silent until its joint faults (no valid reading),
// at `period_us` set at run time (the board's fault_ticks is given at 15 ms).
int ticks_to_fault(uint32_t period_us) {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.ticks(3);
  if (period_us != b.tick_period_us()) {
    REQUIRE(fake::is_ack(rig.send(proto::SetTickRate{period_us}), proto::MsgId::kSetTickRate));
  }
  rig.ticks(3);
  rig.bus[15].mute = true;
  for (int n = 1; n <= 100; ++n) {
    rig.ticks(1);
    if ((b.joint_fault(5) & proto::joint_fault::kServoTimeout) != 0) return n;
  }
  return -1;
}

}  // namespace

TEST_CASE("TELEMETRY keeps its period in seconds when SET_TICK_RATE changes the tick") {
  const uint32_t span_us = 600000;
  CHECK(telemetry_frames(1, 15000, span_us) == 40);
  CHECK(telemetry_frames(1, 5000, span_us) == 40);  // every 3rd tick
  CHECK(telemetry_frames(2, 5000, span_us) == 20);  // every 6th
  CHECK(telemetry_frames(0, 5000, span_us) == 0);   // off stays off
}

TEST_CASE("a silent servo faults its joint after the same time at 15 ms and 5 ms ticks") {
  const int slow = ticks_to_fault(15000);
  CHECK(slow == app::BoardOptions{}.fault_ticks);
  CHECK(ticks_to_fault(5000) == 3 * slow);
}
