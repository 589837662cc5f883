// Board application: command watchdog, e-stop, missing and failing servos, error bits.
#include <doctest.h>

#include "fakes.hpp"

using namespace aha;
using fake::Host;
using fake::Rig;
using proto::ErrorCode;
using proto::MsgId;
namespace jf = proto::joint_fault;
namespace bs = proto::board_status;

namespace {

// Streams `n` frames of targets for joint j, one per tick.
void stream(Rig& rig, int j, float from, float step, int n,
            proto::TargetKind kind = proto::TargetKind::kAuto) {
  for (int i = 0; i < n; ++i) {
    rig.send(fake::targets({{j, from + step * static_cast<float>(i)}}, kind));
    rig.ticks(1);
  }
}

// SYNC_WRITEs of torque enable (register 40) during the next `ticks` ticks.
size_t torque_writes_over(Rig& rig, int ticks) {
  const size_t before = rig.bus.requests.size();
  rig.ticks(ticks);
  size_t n = 0;
  for (size_t i = before; i < rig.bus.requests.size(); ++i) {
    const fake::Bytes& r = rig.bus.requests[i];
    n += (r[4] == 0x83 && r[5] == 40) ? 1 : 0;
  }
  return n;
}

constexpr proto::TargetKind kStream = proto::TargetKind::kStream;
constexpr proto::TargetKind kOneShot = proto::TargetKind::kOneShot;

}  // namespace

TEST_CASE("watchdog: a target stream that stops makes its joints stop on the trapezoid") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  stream(rig, 1, 0.0f, 0.05f, 10);  // elbow chasing a moving target
  const control::Trapezoid& tr = b.controller(1).trajectory();
  rig.host.take();
  // The last frame came ~2 ms after a tick; 300 ms later the 20th silent tick trips.
  rig.ticks(19);
  CHECK((b.status_bits() & bs::kCommandTimeout) == 0);
  REQUIRE(tr.velocity() > 0.0f);  // still on its way to the last streamed target
  const float q = tr.position();
  const float v = tr.velocity();
  const float stop = q + v * v / (2.0f * tr.a_max());
  rig.ticks(1);
  CHECK((b.status_bits() & bs::kCommandTimeout) != 0);
  CHECK((b.joint_fault(1) & jf::kCommandTimeout) != 0);
  CHECK(b.joint_torque(1));  // hold: torque stays on
  CHECK(tr.target() == doctest::Approx(stop).epsilon(1e-4));
  CHECK(tr.target() < 0.44f);  // short of the last streamed target
  rig.ticks(40);
  CHECK(tr.velocity() == 0.0f);
  CHECK(tr.position() == doctest::Approx(stop).epsilon(1e-4));
  CHECK(Host::has_log(rig.host.take(), "command watchdog"));
  CHECK(b.stats().watchdog_trips == 1);
  // The fault is not blocking: a new stream resumes the joint and clears the board bit.
  auto out = rig.send(fake::targets({{1, 0.1f}}));
  CHECK(out.empty());
  CHECK((b.status_bits() & bs::kCommandTimeout) == 0);
  CHECK((b.joint_fault(1) & jf::kCommandTimeout) != 0);  // latched until CLEAR_FAULT
  out = rig.send(proto::ClearFault{0x02});
  CHECK(fake::is_ack(out, MsgId::kClearFault));
  CHECK(b.joint_fault(1) == 0);
}

TEST_CASE("watchdog: a one-shot target runs to its end after the host goes silent") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  rig.send(fake::targets({{1, 1.0f}}));  // one frame, as a CLI move sends
  rig.ticks(60);
  CHECK((b.status_bits() & bs::kCommandTimeout) == 0);
  CHECK(b.controller(1).trajectory().target() == doctest::Approx(1.0f));
  CHECK(b.joint_fault(1) == 0);
  CHECK(b.stats().watchdog_trips == 0);
  // Two CLI moves a second apart are still one-shots each.
  rig.send(fake::targets({{1, 0.5f}}));
  rig.ticks(70);
  rig.send(fake::targets({{1, 0.2f}}));
  rig.ticks(40);
  CHECK(b.stats().watchdog_trips == 0);
  CHECK(b.controller(1).trajectory().target() == doctest::Approx(0.2f));
}

TEST_CASE("watchdog: two one-shot targets 100 ms apart are both run to their end") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  // Within the watchdog time of each other: the timing guess would call this a stream.
  rig.send(fake::targets({{1, 0.6f}}, kOneShot));
  rig.ticks(7);  // 105 ms
  rig.send(fake::targets({{1, 0.3f}}, kOneShot));
  rig.ticks(120);  // silence, far beyond the watchdog time
  CHECK(b.stats().watchdog_trips == 0);
  CHECK((b.status_bits() & bs::kCommandTimeout) == 0);
  CHECK(b.joint_fault(1) == 0);
  const control::Trapezoid& tr = b.controller(1).trajectory();
  CHECK(tr.target() == doctest::Approx(0.3f));
  CHECK(tr.done());
  CHECK(tr.position() == doctest::Approx(0.3f));
}

TEST_CASE("watchdog: an explicit stream is watched from its first frame and holds") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  // A single frame marked stream: the timing guess would call it a one-shot.
  rig.send(fake::targets({{1, 1.0f}}, kStream));
  rig.ticks(19);
  CHECK((b.status_bits() & bs::kCommandTimeout) == 0);
  rig.ticks(2);
  CHECK((b.status_bits() & bs::kCommandTimeout) != 0);
  CHECK((b.joint_fault(1) & jf::kCommandTimeout) != 0);
  CHECK(b.joint_torque(1));  // hold
  const control::Trapezoid& tr = b.controller(1).trajectory();
  CHECK(tr.target() < 1.0f);
  rig.ticks(60);
  CHECK(tr.velocity() == 0.0f);
  CHECK(b.stats().watchdog_trips == 1);
}

TEST_CASE("watchdog: a one-shot target ends the stream of the joints it names") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  stream(rig, 0, 0.0f, 0.01f, 5, kStream);
  stream(rig, 1, 0.0f, 0.01f, 5, kStream);
  rig.send(fake::targets({{1, 0.5f}}, kOneShot));  // the elbow leaves the stream
  rig.ticks(80);
  CHECK(b.stats().watchdog_trips == 1);
  CHECK((b.joint_fault(0) & jf::kCommandTimeout) != 0);  // the shoulder was still streaming
  CHECK((b.joint_fault(1) & jf::kCommandTimeout) == 0);
  CHECK(b.controller(1).trajectory().target() == doctest::Approx(0.5f));
  CHECK(b.controller(1).trajectory().position() == doctest::Approx(0.5f));
}

TEST_CASE("watchdog: one-shot frames do not keep another joint's stream alive") {
  Rig rig;
  app::Board& b = rig.make();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  stream(rig, 0, 0.0f, 0.01f, 5, kStream);
  for (int i = 0; i < 30; ++i) {  // 450 ms of one-shots for the elbow, every tick
    rig.send(fake::targets({{1, 0.01f * static_cast<float>(i)}}, kOneShot));
    rig.ticks(1);
  }
  CHECK(b.stats().watchdog_trips == 1);
  CHECK((b.joint_fault(0) & jf::kCommandTimeout) != 0);
  CHECK((b.joint_fault(1) & jf::kCommandTimeout) == 0);
}

TEST_CASE("watchdog with the torque-off action") {
  Rig rig;
  rig.options.watchdog_action = app::WatchdogAction::kTorqueOff;
  rig.options.watchdog_timeout_us = 100000;
  app::Board& b = rig.make();
  rig.send(fake::torque(0x03, true));
  rig.ticks(2);
  stream(rig, 0, 0.0f, 0.01f, 5);
  stream(rig, 1, 0.0f, 0.01f, 1);  // a lone target for the elbow: not part of the stream
  rig.ticks(9);
  CHECK(!b.joint_torque(0));
  CHECK(b.joint_torque(1));
  for (int id : {4, 5, 6, 7}) CHECK(rig.bus[id].torque() == 0);
  for (int id : {8, 9, 10, 11}) CHECK(rig.bus[id].torque() == 1);
}

TEST_CASE("e-stop: PWM 0 and torque off at once, latched until CLEAR_FAULT") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  rig.send(fake::targets({{1, 0.5f}}));
  rig.ticks(5);
  REQUIRE(rig.bus[8].pwm() != 0);
  const size_t writes_before = rig.bus.count_instr(0x83);
  const uint32_t broadcasts_before = rig.bus.broadcast_torque_off;  // the start-up's
  auto out = rig.send(proto::Estop{});
  CHECK(fake::is_ack(out, MsgId::kEstop));
  CHECK(Host::has_log(out, "e-stop"));
  // Before any tick: the PWM sync write and the broadcast torque off went out already.
  CHECK(rig.bus.count_instr(0x83) == writes_before + 1);
  CHECK(rig.bus.broadcast_torque_off == broadcasts_before + 1);
  for (auto& kv : rig.bus.servos) {
    CHECK(kv.second.pwm() == 0);
    CHECK(kv.second.torque() == 0);
  }
  CHECK((b.status_bits() & bs::kEstop) != 0);
  CHECK((b.joint_fault(0) & jf::kEstop) != 0);
  rig.host.take();
  rig.ticks(3);
  for (auto& kv : rig.bus.servos) CHECK(kv.second.pwm() == 0);
  const auto seen = rig.host.take();
  const proto::Message* tele = Host::last(seen, MsgId::kTelemetry);
  REQUIRE(tele != nullptr);
  const proto::Telemetry& tm = tele->body.telemetry;
  CHECK((tm.status & bs::kEstop) != 0);
  CHECK((tm.status & bs::kTorque) == 0);
  for (uint8_t j = 0; j < tm.joints_count; ++j) CHECK((tm.joints[j].fault & jf::kEstop) != 0);
  for (uint8_t k = 0; k < tm.motors_count; ++k) CHECK(tm.motors[k].pwm == 0);

  out = rig.send(fake::targets({{1, 0.1f}}));
  CHECK(fake::error_code(out) == ErrorCode::kEstopActive);
  out = rig.send(fake::torque(0xFF, true));
  CHECK(fake::error_code(out) == ErrorCode::kEstopActive);
  for (auto& kv : rig.bus.servos) CHECK(kv.second.torque() == 0);

  out = rig.send(proto::ClearFault{0xFF});
  CHECK(fake::is_ack(out, MsgId::kClearFault));
  CHECK((b.status_bits() & bs::kEstop) == 0);
  CHECK(!b.joint_torque(1));  // torque stays off after clearing
  out = rig.send(fake::torque(0x02, true));
  CHECK(fake::is_ack(out, MsgId::kSetTorque));
}

TEST_CASE("a servo missing at start-up faults its joint; the board runs on") {
  Rig rig;
  rig.bus[13].present = false;  // wrist_pitch
  app::Board& b = rig.make();
  auto out = rig.host.take();
  CHECK(Host::has_log(out, "servo missing"));
  CHECK((b.joint_fault(3) & jf::kServoTimeout) != 0);
  CHECK(b.joint_fault(2) == 0);
  CHECK((b.status_bits() & bs::kFault) != 0);
  out = rig.send(fake::torque(0x08, true));
  CHECK(fake::error_code(out) == ErrorCode::kFaultActive);
  out = rig.send(fake::torque(0x04, true));
  CHECK(fake::is_ack(out, MsgId::kSetTorque));
  rig.ticks(3);
  // The missing servo is not in the per-tick SYNC_READ (it would cost a wait every tick).
  const fake::Bytes& last_read = [&]() -> const fake::Bytes& {
    for (size_t i = rig.bus.requests.size(); i-- > 0;) {
      if (rig.bus.requests[i][4] == 0x82) return rig.bus.requests[i];
    }
    FAIL("no sync read");
    return rig.bus.requests[0];
  }();
  CHECK(last_read[3] == 11 + 4);  // 11 ids
  // Later HELLOs repeat the standing problem.
  out = rig.send(proto::Hello{proto::kProtocolVersion, proto::kSchemaHash});
  CHECK(Host::has_log(out, "servo 13 (wrist_pitch) missing"));
  // CLEAR_FAULT probes again: refused while absent, accepted once it answers.
  out = rig.send(proto::ClearFault{0x08});
  CHECK(fake::error_code(out) == ErrorCode::kFaultActive);
  rig.bus[13].present = true;
  rig.bus[13].table[33] = 0;
  out = rig.send(proto::ClearFault{0x08});
  CHECK(fake::is_ack(out, MsgId::kClearFault));
  CHECK(b.joint_fault(3) == 0);
  CHECK(rig.bus[13].mode() == 2);
  rig.ticks(1);
  CHECK(b.joint_fault(3) == 0);
}

TEST_CASE("a servo of a model other than the STS3215 is treated as missing") {
  Rig rig;
  rig.bus[12].table[3] = 0x34;
  app::Board& b = rig.make();
  CHECK((b.joint_fault(2) & jf::kServoTimeout) != 0);
  const auto out = rig.send(proto::Hello{proto::kProtocolVersion, proto::kSchemaHash});
  CHECK(Host::has_log(out, "servo 12 (wrist_yaw) missing: wrong_model"));
}

TEST_CASE("a servo that stops answering: dropped from a coupled joint, faults a single one") {
  Rig rig;
  app::Board& b = rig.make();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  rig.bus.set_joint({8, 9, 10, 11}, 100, true);
  rig.bus[9].mute = true;  // one of four elbow servos
  rig.ticks(5);
  CHECK(b.joint_fault(1) == 0);
  CHECK(b.controller(1).telemetry().valid);
  CHECK(b.controller(1).telemetry().n_used == 3);
  CHECK(b.controller(1).telemetry().q_counts == doctest::Approx(100.0f));
  CHECK(Host::has_log(rig.host.take(), "servo 9 (elbow) dropped"));

  rig.bus[14].mute = true;  // wrist_roll: its only servo
  rig.ticks(2);
  CHECK(b.joint_fault(4) == 0);  // PWM 0 already, but not latched yet
  CHECK(rig.bus[14].pwm() == 0);
  rig.ticks(1);
  CHECK((b.joint_fault(4) & jf::kServoTimeout) != 0);
  CHECK(!b.joint_torque(4));
  CHECK(Host::has_log(rig.host.take(), "no valid position reading"));
  rig.bus[14].mute = false;
  rig.ticks(2);
  CHECK(rig.bus[14].pwm() == 0);  // latched: stays off until CLEAR_FAULT and SET_TORQUE
  CHECK(rig.bus[14].torque() == 0);
}

TEST_CASE("an out-of-range position reading never reaches the control law") {
  Rig rig;
  app::Board& b = rig.make();
  rig.send(fake::torque(0x04, true));
  rig.ticks(2);
  rig.bus[12].position_override = 5000;  // not an encoder count
  rig.ticks(1);
  CHECK(!b.controller(2).telemetry().valid);
  CHECK(rig.bus[12].pwm() == 0);
}

TEST_CASE("servo error bits fault the joint: PWM 0, torque off, reported") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  rig.send(fake::targets({{1, 0.5f}}));
  rig.ticks(3);
  rig.bus[9].error = servo::err::kOverheat;
  rig.ticks(1);
  CHECK((b.joint_fault(1) & jf::kOverheat) != 0);
  CHECK((b.joint_fault(1) & jf::kServoError) != 0);
  for (int id : {8, 9, 10, 11}) {
    CHECK(rig.bus[id].pwm() == 0);
    CHECK(rig.bus[id].torque() == 0);
  }
  CHECK(b.joint_torque(0));  // the shoulder goes on
  auto out = rig.host.take();
  CHECK(Host::has_log(out, "servo error bits 0x04"));
  const proto::Message* t = Host::last(out, MsgId::kTelemetry);
  REQUIRE(t != nullptr);
  CHECK((t->body.telemetry.joints[1].fault & jf::kOverheat) != 0);
  CHECK((t->body.telemetry.status & bs::kFault) != 0);

  rig.bus[12].error = servo::err::kOverload;
  rig.ticks(1);
  CHECK((b.joint_fault(2) & jf::kOverload) != 0);
  rig.bus[13].error = servo::err::kVoltage;
  rig.ticks(1);
  CHECK((b.joint_fault(3) & jf::kServoError) != 0);

  out = rig.send(fake::targets({{1, 0.1f}}));
  CHECK(fake::error_code(out) == ErrorCode::kFaultActive);
  // Cleared while the bit is still reported: latched again on the next tick.
  rig.send(proto::ClearFault{0x02});
  rig.ticks(1);
  CHECK((b.joint_fault(1) & jf::kOverheat) != 0);
  rig.bus[9].error = 0;
  rig.send(proto::ClearFault{0x02});
  rig.ticks(1);
  CHECK(b.joint_fault(1) == 0);
  CHECK(!b.joint_torque(1));
}

TEST_CASE("torque on that a servo does not confirm: nothing switched on, joint faulted") {
  Rig rig;
  app::Board& b = rig.make();
  rig.bus[10].mute = true;
  auto out = rig.send(fake::torque(0x03, true));
  CHECK(fake::error_code(out) == ErrorCode::kFaultActive);
  CHECK(!b.joint_torque(0));
  CHECK(!b.joint_torque(1));
  for (int id : {4, 5, 6, 7, 8, 9, 11}) CHECK(rig.bus[id].torque() == 0);
  CHECK((b.joint_fault(1) & jf::kServoTimeout) != 0);
}

TEST_CASE("start-up: a servo that fails its probe but hears the bus is left at PWM 0, torque off") {
  Rig rig;
  // Torque and duty from before the board's reset.
  rig.bus[9].set_output(true, 300);
  rig.bus[9].mute = true;  // hears writes, never replies: its probe fails
  rig.bus[12].set_output(true, -300);
  rig.bus[12].table[3] = 0;  // answers, but the model check fails
  app::Board& b = rig.make();
  CHECK((b.joint_fault(1) & jf::kServoTimeout) != 0);
  CHECK((b.joint_fault(2) & jf::kServoTimeout) != 0);
  for (int id : {9, 12}) {
    CHECK(rig.bus[id].torque() == 0);
    CHECK(rig.bus[id].pwm() == 0);
  }
  CHECK(rig.bus.broadcast_torque_off == 1);
}

TEST_CASE("CLEAR_FAULT: a servo that fails its probe again is left at PWM 0, torque off") {
  Rig rig;
  rig.bus[9].mute = true;    // elbow, coupled: hears writes, never replies
  rig.bus[13].mute = true;   // wrist_pitch, alone
  app::Board& b = rig.make();
  REQUIRE((b.joint_fault(1) & jf::kServoTimeout) != 0);
  REQUIRE((b.joint_fault(3) & jf::kServoTimeout) != 0);
  // Since start-up something switched them on (a tool on the bus, a servo's own reset).
  rig.bus[9].set_output(true, 250);
  rig.bus[13].set_output(true, -250);
  rig.ticks(2);
  const uint32_t broadcasts = rig.bus.broadcast_torque_off;
  auto out = rig.send(proto::ClearFault{0xFF});
  CHECK(fake::error_code(out) == ErrorCode::kFaultActive);
  // Both probed (the first failure does not stop the second), both told to go limp.
  for (int id : {9, 13}) {
    CHECK(rig.bus[id].torque() == 0);
    CHECK(rig.bus[id].pwm() == 0);
  }
  // No broadcast: it would switch off joints that are running.
  CHECK(rig.bus.broadcast_torque_off == broadcasts);
  CHECK((b.joint_fault(1) & jf::kServoTimeout) != 0);
  CHECK((b.joint_fault(3) & jf::kServoTimeout) != 0);
  // Back on the bus: the next CLEAR_FAULT finds them and clears.
  rig.bus[9].mute = false;
  rig.bus[13].mute = false;
  CHECK(fake::is_ack(rig.send(proto::ClearFault{0xFF}), MsgId::kClearFault));
  CHECK(b.joint_fault(1) == 0);
  CHECK(b.joint_fault(3) == 0);
}

TEST_CASE("a torque off a servo misses is written and read back on later ticks until it takes") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0x04, true));  // wrist_pitch: servo 12
  rig.ticks(2);
  REQUIRE(rig.bus[12].torque() == 1);
  rig.bus[12].present = false;  // hears nothing, answers nothing
  auto out = rig.send(fake::torque(0x04, false));
  CHECK(fake::is_ack(out, MsgId::kSetTorque));
  CHECK(Host::has_log(out, "torque off not confirmed"));
  CHECK(!b.joint_torque(2));
  rig.ticks(6);
  rig.bus[12].present = true;  // back, still with torque on
  REQUIRE(rig.bus[12].torque() == 1);
  rig.ticks(2);
  CHECK(rig.bus[12].torque() == 0);
  CHECK(rig.bus[12].pwm() == 0);
  CHECK(!b.joint_torque(2));
  // Confirmed: no more torque writes for it.
  CHECK(torque_writes_over(rig, 3) == 0);
}

TEST_CASE("torque on drops a torque off still awaiting its read-back") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0x04, true));
  rig.ticks(2);
  rig.bus[12].mute = true;
  CHECK(Host::has_log(rig.send(fake::torque(0x04, false)), "torque off not confirmed"));
  rig.bus[12].mute = false;
  CHECK(fake::is_ack(rig.send(fake::torque(0x04, true)), MsgId::kSetTorque));
  rig.ticks(3);
  CHECK(b.joint_torque(2));
  CHECK(rig.bus[12].torque() == 1);
}

TEST_CASE("a servo that hears no e-stop broadcast is switched off when it returns after the clear") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  REQUIRE(rig.bus[12].torque() == 1);
  rig.bus[12].present = false;  // away through the e-stop and its latch
  CHECK(fake::is_ack(rig.send(proto::Estop{}), MsgId::kEstop));
  rig.ticks(2);
  CHECK(fake::is_ack(rig.send(proto::ClearFault{0xFF}), MsgId::kClearFault));
  rig.bus[12].present = true;  // back before its joint faults, torque still on
  REQUIRE(rig.bus[12].torque() == 1);
  rig.ticks(2);
  CHECK(!b.joint_torque(2));
  CHECK(rig.bus[12].torque() == 0);
  CHECK(rig.bus[12].pwm() == 0);
  // Every other servo's torque-off is confirmed in turn, one read-back a tick.
  rig.ticks(12);
  CHECK(torque_writes_over(rig, 3) == 0);
}

TEST_CASE("a servo missing at its probe gets PWM 0 and torque off every tick, so it is limp when it returns") {
  SUBCASE("away at start-up with torque and duty from before the reset") {
    Rig rig;
    rig.bus[12].set_output(true, 300);
    rig.bus[12].present = false;
    app::Board& b = rig.make();
    CHECK((b.joint_fault(2) & jf::kServoTimeout) != 0);
    rig.ticks(3);
    rig.bus[12].present = true;
    rig.ticks(1);
    CHECK(rig.bus[12].torque() == 0);
    CHECK(rig.bus[12].pwm() == 0);
  }
  SUBCASE("away when a JOINT_CONFIG re-probes it after a torque off it missed") {
    Rig rig;
    app::Board& b = rig.make_unwatched();
    rig.send(fake::torque(0x04, true));  // wrist_pitch: servo 12
    rig.ticks(2);
    rig.bus[12].present = false;
    CHECK(Host::has_log(rig.send(fake::torque(0x04, false)), "torque off not confirmed"));
    proto::JointConfig c = b.table().joints[2].cfg;
    c.mode = proto::JointMode::kServoPosition;  // a new mode: the servo is probed again
    CHECK(fake::is_ack(rig.send(c), MsgId::kJointConfig));
    CHECK((b.joint_fault(2) & jf::kServoTimeout) != 0);
    rig.ticks(3);
    rig.bus[12].present = true;  // back, still with torque on
    REQUIRE(rig.bus[12].torque() == 1);
    rig.ticks(1);
    CHECK(rig.bus[12].torque() == 0);
  }
}

TEST_CASE("a JOINT_CONFIG that drops a servo whose torque off is unconfirmed still switches it off") {
  SUBCASE("away through the drop: told torque off every tick, limp when it returns") {
    Rig rig;
    app::Board& b = rig.make_unwatched();
    rig.send(fake::torque(0x04, true));  // joint 2: servo 12
    rig.ticks(2);
    rig.bus[12].set_output(true, 300);   // as if its joint had been driving it
    rig.bus[12].present = false;
    CHECK(Host::has_log(rig.send(fake::torque(0x04, false)), "torque off not confirmed"));
    proto::JointConfig c = b.table().joints[2].cfg;
    c.motors[0].servo_id = 20;  // the joint moves to another servo; 12 leaves the table
    const auto out = rig.send(c);
    CHECK(fake::is_ack(out, MsgId::kJointConfig));
    CHECK(Host::has_log(out, "servo 12 left the table"));
    CHECK(b.released_servo_count() == 1);
    rig.ticks(3);
    rig.bus[12].present = true;  // back, still with torque and duty on
    REQUIRE(rig.bus[12].torque() == 1);
    rig.ticks(1);
    CHECK(rig.bus[12].torque() == 0);
    // A table that takes it again probes it: it is the table's again, and servo 20 (never
    // found, so never confirmed off either) is the released one now.
    c.motors[0].servo_id = 12;
    CHECK(fake::is_ack(rig.send(c), MsgId::kJointConfig));
    CHECK(b.released_servo_count() == 1);
    const size_t before = rig.bus.requests.size();
    rig.ticks(2);
    bool to_12 = false;
    bool to_20 = false;
    for (size_t i = before; i < rig.bus.requests.size(); ++i) {
      const fake::Bytes& r = rig.bus.requests[i];
      if (r[4] != 0x83 || r[5] != 40) continue;  // SYNC_WRITE of torque enable
      for (size_t k = 7; k + 1 < r.size(); k += 2) {
        to_12 = to_12 || r[k] == 12;
        to_20 = to_20 || r[k] == 20;
      }
    }
    CHECK_FALSE(to_12);
    CHECK(to_20);
  }
  SUBCASE("answering at the drop: switched off and confirmed then, nothing kept") {
    Rig rig;
    app::Board& b = rig.make_unwatched();
    rig.send(fake::torque(0xFF, true));
    rig.ticks(2);
    rig.bus[12].mute = true;  // hears, does not answer: the SET_TORQUE off is unconfirmed
    rig.send(fake::torque(0x04, false));
    rig.bus[12].mute = false;
    rig.bus[12].set_output(true, 300);  // and, say, it missed the write too
    proto::JointConfig c = b.table().joints[2].cfg;
    c.motors[0].servo_id = 20;
    CHECK(fake::is_ack(rig.send(c), MsgId::kJointConfig));
    CHECK(rig.bus[12].torque() == 0);
    CHECK(rig.bus[12].pwm() == 0);
    CHECK(b.released_servo_count() == 0);
  }
  SUBCASE("RESTORE_DEFAULTS drops an appended joint's servo the same way") {
    Rig rig;
    app::Board& b = rig.make_unwatched();
    rig.bus.add({30});
    proto::JointConfig c = b.table().joints[2].cfg;
    c.joint = b.table().count;  // appended: joint 6 on servo 30
    c.motors[0].servo_id = 30;
    REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
    rig.send(fake::torque(static_cast<uint8_t>(1u << c.joint), true));
    rig.ticks(2);
    REQUIRE(rig.bus[30].torque() == 1);
    rig.bus[30].present = false;
    rig.send(fake::torque(static_cast<uint8_t>(1u << c.joint), false));
    CHECK(fake::is_ack(rig.send(proto::RestoreDefaults{}), MsgId::kRestoreDefaults));
    CHECK(b.released_servo_count() == 1);
    rig.bus[30].present = true;
    rig.ticks(1);
    CHECK(rig.bus[30].torque() == 0);
  }
}
