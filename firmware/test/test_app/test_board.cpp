// Board application: start-up, handshake, torque, targets, telemetry, host-link errors.
#include "../aha_test_main.hpp"
#include "board_common.hpp"
#include "fakes.hpp"

using namespace aha;
using fake::Host;
using fake::Rig;
using proto::ErrorCode;
using proto::MsgId;

TEST_CASE("start-up: every servo pinged, put in its mode with torque off; boot LOG") {
  Rig rig;
  for (auto& kv : rig.bus.servos) {
    kv.second.table[33] = 0;   // factory: position mode
    kv.second.table[40] = 1;   // torque left on by a previous run
  }
  app::Board& b = rig.make();
  CHECK(b.joint_count() == 6);
  CHECK(b.servo_count() == 12);
  for (auto& kv : rig.bus.servos) {
    CHECK(kv.second.mode() == 2);
    CHECK(kv.second.torque() == 0);
    CHECK(kv.second.table[55] == 1);  // EEPROM locked again
  }
  const auto out = rig.host.take();
  CHECK(Host::has_log(out, "boot: arm"));
  CHECK(Host::has_log(out, "nothing stored"));
  CHECK((b.status_bits() & proto::board_status::kTorque) == 0);
  CHECK((b.status_bits() & proto::board_status::kConfigUnsaved) != 0);
  CHECK(b.config_source() == app::ConfigSource::kDefaultsNoRecord);
}

TEST_CASE("head role: servos in position mode, joints pan and tilt") {
  Rig rig(proto::BoardRole::kHead);
  rig.bus[1].table[33] = 2;
  app::Board& b = rig.make();
  CHECK(b.joint_count() == 2);
  CHECK(rig.bus[1].mode() == 0);
  CHECK(rig.bus[2].mode() == 0);
  CHECK(strcmp(b.table().joints[0].name, "pan") == 0);
  CHECK(strcmp(b.table().joints[1].name, "tilt") == 0);
}

TEST_CASE("HELLO is answered with INFO; PING with PONG") {
  Rig rig;
  rig.make();
  rig.host.take();
  proto::Hello hello{proto::kProtocolVersion, proto::kSchemaHash};
  auto out = rig.send(hello);
  const proto::Message* info = Host::find(out, MsgId::kInfo);
  REQUIRE(info != nullptr);
  const proto::Info& i = info->body.info;
  CHECK(i.schema_hash == proto::kSchemaHash);
  CHECK(i.protocol_version == proto::kProtocolVersion);
  CHECK(i.role == proto::BoardRole::kArm);
  CHECK(i.boot_id == 0x1234);
  CHECK(i.tick_period_us == 15000);
  CHECK(i.servo_count == 12);
  REQUIRE(i.joints_count == 6);
  CHECK(strcmp(i.joints[0].name, "shoulder") == 0);
  CHECK(i.joints[0].motor_count == 4);
  CHECK(strcmp(i.joints[5].name, "gripper") == 0);
  CHECK(strcmp(i.firmware_version, AHA_FIRMWARE_VERSION) == 0);
  CHECK((rig.board->status_bits() & proto::board_status::kHostMismatch) == 0);

  proto::Ping ping{0xCAFEF00Du};
  out = rig.send(ping);
  const proto::Message* pong = Host::find(out, MsgId::kPong);
  REQUIRE(pong != nullptr);
  CHECK(pong->body.pong.token == 0xCAFEF00Du);
  CHECK(pong->body.pong.ref_seq == rig.host.seq - 1);
  CHECK(pong->body.pong.boot_id == 0x1234u);  // the INFO boot id: a reset shows on any PING

  hello.schema_hash = 0xDEADBEEFu;
  out = rig.send(hello);
  CHECK(Host::find(out, MsgId::kInfo) != nullptr);
  CHECK((rig.board->status_bits() & proto::board_status::kHostMismatch) != 0);
}

TEST_CASE("HELLO of another protocol version: ERROR bad_version, then INFO") {
  Rig rig;
  rig.make();
  rig.host.take();
  uint8_t payload[5] = {9, 1, 2, 3, 4};
  uint8_t buf[64];
  const size_t n = proto::encode_raw_frame(proto::Header{9, 0x01, 7}, payload, 5, buf, sizeof buf);
  rig.board->on_host_bytes(buf, n);
  const auto out = rig.host.take();
  CHECK(fake::error_code(out) == ErrorCode::kBadVersion);
  CHECK(Host::find(out, MsgId::kInfo) != nullptr);
}

TEST_CASE("torque on: goal PWM 0 then torque 1 on each servo; ACK; off again") {
  Rig rig;
  app::Board& b = rig.make();
  rig.host.take();
  auto out = rig.send(fake::torque(0xFF, true));
  CHECK(fake::is_ack(out, MsgId::kSetTorque));
  for (auto& kv : rig.bus.servos) {
    CHECK(kv.second.torque() == 1);
    CHECK(kv.second.u16(44) == 0);
  }
  CHECK(b.joint_torque(0));
  rig.ticks(2);
  CHECK(b.controller(0).state() == control::JointState::Enabled);
  CHECK((b.status_bits() & proto::board_status::kTorque) != 0);
  out = rig.send(fake::torque(0x01, false));
  CHECK(fake::is_ack(out, MsgId::kSetTorque));
  for (int id : {4, 5, 6, 7}) CHECK(rig.bus[id].torque() == 0);
  CHECK(rig.bus[8].torque() == 1);
  CHECK(!b.joint_torque(0));
  CHECK(b.joint_torque(1));
}

TEST_CASE("SET_TORQUE with a mask naming a joint the board does not have: bad_joint") {
  Rig rig;
  rig.make();
  rig.host.take();
  const auto out = rig.send(fake::torque(0x40, true));
  CHECK(fake::error_code(out) == ErrorCode::kBadJoint);
  for (auto& kv : rig.bus.servos) CHECK(kv.second.torque() == 0);
}

TEST_CASE("targets: the PID drives every counter-driven servo by its mount sign") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  auto out = rig.send(fake::targets({{1, 0.5f}}));
  CHECK(out.empty());  // the stream is not acknowledged
  rig.ticks(10);
  // Elbow (ids 8-11, mounts +,-,+,-) below its setpoint: + PWM on 8 and 10, - on 9 and 11.
  CHECK(rig.bus[8].pwm() > 0);
  CHECK(rig.bus[10].pwm() > 0);
  CHECK(rig.bus[9].pwm() < 0);
  CHECK(rig.bus[11].pwm() < 0);
  CHECK(b.controller(1).trajectory().target() == doctest::Approx(0.5f));
  out = rig.host.take();
  const proto::Message* t = Host::last(out, MsgId::kTelemetry);
  REQUIRE(t != nullptr);
  const proto::Telemetry& tm = t->body.telemetry;
  CHECK(tm.joints_count == 6);
  CHECK(tm.motors_count == 12);
  CHECK(tm.joints[1].q_r == doctest::Approx(0.5f));
  CHECK((tm.joints[1].status & proto::joint_status::kTorqueOn) != 0);
  CHECK((tm.joints[1].status & proto::joint_status::kMoving) != 0);
  CHECK(tm.motors[4].pwm == rig.bus[8].pwm());
  CHECK(tm.motors[5].pwm == rig.bus[9].pwm());
  CHECK(proto::validate(tm).ok());
}

TEST_CASE("targets beyond the limits are clamped and flagged; others refused whole") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make();
  rig.send(fake::torque(0x03, true));  // shoulder, elbow
  rig.ticks(2);
  auto out = rig.send(fake::targets({{0, 9.0f}}));
  CHECK(out.empty());
  CHECK(b.controller(0).trajectory().target() == doctest::Approx(2.0f));
  rig.ticks(1);
  out = rig.host.take();
  const proto::Message* t = Host::last(out, MsgId::kTelemetry);
  REQUIRE(t != nullptr);
  CHECK((t->body.telemetry.joints[0].status & proto::joint_status::kLimited) != 0);
  CHECK(t->body.telemetry.joints[0].q_r == doctest::Approx(b.table().joints[0].cfg.q_max));

  // One target for a torque-off joint voids the whole frame.
  out = rig.send(fake::targets({{1, 0.2f}, {2, 0.1f}}));
  REQUIRE(Host::find(out, MsgId::kError) != nullptr);
  CHECK(fake::error_code(out) == ErrorCode::kTorqueOff);
  CHECK(Host::find(out, MsgId::kError)->body.error.index == 1);
  CHECK(b.controller(1).trajectory().target() == doctest::Approx(0.0f).epsilon(1e-3));

  out = rig.send(fake::targets({{6, 0.2f}}));
  CHECK(fake::error_code(out) == ErrorCode::kBadJoint);
}

TEST_CASE("telemetry divider and servo health period") {
  Rig rig;
  app::Board& b = rig.make();
  rig.host.take();
  rig.ticks(5);
  CHECK(Host::count(rig.host.take(), MsgId::kTelemetry) == 0);  // quiet until asked
  proto::SetTelemetry st{3, 150};
  auto out = rig.send(st);
  CHECK(fake::is_ack(out, MsgId::kSetTelemetry));
  rig.ticks(30);
  out = rig.host.take();
  CHECK(Host::count(out, MsgId::kTelemetry) == 10);
  CHECK(Host::count(out, MsgId::kServoHealth) >= 2);
  const proto::Message* h = Host::last(out, MsgId::kServoHealth);
  REQUIRE(h != nullptr);
  CHECK(h->body.servo_health.servos_count == 12);  // one read per tick: all seen in 30 ticks
  CHECK(proto::validate(h->body.servo_health).ok());
  CHECK(b.stats().ticks == 35);
}

TEST_CASE("garbage on the host link: ERROR per bad frame, nothing applied, link recovers") {
  Rig rig;
  app::Board& b = rig.make();
  rig.host.take();
  const uint8_t noise[] = {0x13, 0x37, 0x00, 0xFF, 0xFE, 0x01, 0x02, 0x03, 0x04, 0x05,
                           0x06, 0x07, 0x08, 0x09, 0x00, 0x00, 0x42};
  b.on_host_bytes(noise, sizeof noise);
  auto out = rig.host.take();
  CHECK(Host::count(out, MsgId::kError) == 2);  // two non-empty frames, both rejected
  // The trailing 0x42 is a partial frame; a 0x00 ends it (rejected as well).
  const uint8_t zero = 0;
  b.on_host_bytes(&zero, 1);
  CHECK(Host::count(rig.host.take(), MsgId::kError) == 1);
  fake::Bytes f = rig.host.frame(fake::torque(0xFF, true));
  f[2] ^= 0x01;  // message id byte damaged in transit: CRC mismatch
  b.on_host_bytes(f.data(), f.size());
  out = rig.host.take();
  CHECK(fake::error_code(out) == ErrorCode::kCrcMismatch);
  for (auto& kv : rig.bus.servos) CHECK(kv.second.torque() == 0);
  const fake::Bytes ping = rig.host.frame(proto::Ping{7});
  b.on_host_bytes(ping.data(), ping.size());
  out = rig.host.take();
  CHECK(Host::find(out, MsgId::kPong) != nullptr);
  CHECK(b.stats().frames_rejected == 4);
}

TEST_CASE("LINK_STATS: rejections by reason, sequence gaps, refusals and each servo's bus counters") {
  Rig rig;
  rig.bus[14].mute = true;  // wrist_roll: missing from start-up, its probe timed out
  app::Board& b = rig.make();
  const uint8_t noise[] = {0x05, 0x01, 0x02, 0x00};  // a COBS block cut short
  b.on_host_bytes(noise, sizeof noise);
  fake::Bytes f = rig.host.frame(proto::Ping{1});
  f[2] ^= 0x01;  // message id damaged in transit
  b.on_host_bytes(f.data(), f.size());
  rig.send(proto::Ack{1, 2});            // wrong direction
  rig.send(fake::torque(0x04, true));    // wrist_pitch: ACK
  rig.host.seq = 500;                    // frames lost on the way
  rig.send(proto::LiftHome{1});          // refused: not a lift board
  const auto out = rig.send(proto::GetLinkStats{});
  const proto::Message* reply = Host::find(out, MsgId::kLinkStats);
  REQUIRE(reply != nullptr);
  const proto::LinkStats& s = reply->body.link_stats;
  CHECK(s.frames_ok == 3);  // SET_TORQUE, LIFT_HOME, this request
  CHECK(s.bad_cobs == 1);
  CHECK(s.crc_mismatch == 1);
  CHECK(s.wrong_direction == 1);
  CHECK(s.bad_length == 0);
  CHECK(s.bad_value == 0);
  CHECK(s.short_frame == 0);
  CHECK(s.frame_overrun == 0);
  // The first accepted frame (seq 3) starts the count; 3 -> 500 is one gap, 500 -> 501 none.
  CHECK(s.seq_gaps == 1);
  CHECK(s.commands_refused == 1);
  CHECK(s.frames_dropped == 0);
  CHECK(s.frames_sent == b.stats().frames_sent - 1);  // not counting itself
  CHECK(s.watchdog_trips == 0);
  REQUIRE(s.servos_count == 12);
  for (uint8_t k = 0; k < s.servos_count; ++k) {
    const proto::ServoBusStats& v = s.servos[k];
    CHECK(v.servo_id == 4 + k);  // TELEMETRY.motors order
    CHECK(v.requests > 0);
    CHECK(v.checksum_errors == 0);
    if (v.servo_id == 14) {
      CHECK(v.timeouts > 0);
    } else {
      CHECK(v.timeouts == 0);
    }
  }
  rig.host.seq = 9000;
  rig.send(proto::Hello{proto::kProtocolVersion, proto::kSchemaHash});  // a new session: no gap
  const auto again = rig.send(proto::GetLinkStats{});
  REQUIRE(Host::find(again, MsgId::kLinkStats) != nullptr);
  CHECK(Host::find(again, MsgId::kLinkStats)->body.link_stats.seq_gaps == 1);
}

TEST_CASE("link counters stop at their maximum") {
  uint32_t c = 0xFFFFFFFEu;
  app::count_up(c);
  CHECK(c == 0xFFFFFFFFu);
  app::count_up(c);
  CHECK(c == 0xFFFFFFFFu);
}

TEST_CASE("board-to-host messages and lift messages are refused") {
  Rig rig;
  rig.make();
  rig.host.take();
  auto out = rig.send(proto::Ack{1, 2});
  CHECK(fake::error_code(out) == ErrorCode::kWrongDirection);
  out = rig.send(proto::LiftHome{1});
  CHECK(fake::error_code(out) == ErrorCode::kNotSupported);
  out = rig.send(proto::GetLiftStatus{});
  CHECK(fake::error_code(out) == ErrorCode::kNotSupported);
}

TEST_CASE("lift role: no servo joints, answers INFO") {
  Rig rig(proto::BoardRole::kLift);
  app::Board& b = rig.make();
  CHECK(b.joint_count() == 0);
  auto out = rig.send(proto::Hello{proto::kProtocolVersion, proto::kSchemaHash});
  const proto::Message* info = Host::find(out, MsgId::kInfo);
  REQUIRE(info != nullptr);
  CHECK(info->body.info.role == proto::BoardRole::kLift);
  CHECK(info->body.info.joints_count == 0);
  proto::LiftHome home{};
  home.axis_mask = 1;
  CHECK(fake::error_code(rig.send(home)) == ErrorCode::kBadJoint);
  rig.ticks(3);
  CHECK(rig.bus.requests.empty());
}

TEST_CASE("tick timing: bus time measured through the clock; overruns counted") {
  Rig rig;
  app::Board& b = rig.make();
  rig.ticks(10);
  const app::BoardStats& s = b.stats();
  CHECK(s.ticks == 10);
  // SYNC_READ 20 + 12 x 8 bytes, SYNC_WRITE 44 bytes: 160 bytes = 1600 us of wire time.
  CHECK(s.last_wire_us == 1600);
  CHECK(s.last_bus_us >= 1600);
  CHECK(s.last_bus_us < 2000);
  CHECK(s.overruns == 0);

  Rig fast;
  fast.options.tick_period_us = 1000;  // shorter than the bus needs
  fast.options.telemetry_divider = 1;
  app::Board& f = fast.make();
  fast.host.take();
  fast.ticks(5);
  CHECK(f.stats().overruns == 5);
  const auto out = fast.host.take();
  CHECK(Host::has_log(out, "tick overrun"));
  // TELEMETRY carries the previous tick's times and the overruns before this tick.
  const proto::Message* t = Host::last(out, MsgId::kTelemetry);
  REQUIRE(t != nullptr);
  const proto::Telemetry& tm = t->body.telemetry;
  CHECK(tm.overruns == 4);
  CHECK(tm.tick_time_us > 1000);
  CHECK(tm.bus_time_us >= 1600);
  CHECK(tm.bus_time_us <= tm.tick_time_us);
}

TEST_CASE("the board object has a bounded size") {
  // It is meant to live in static storage on the ESP32: keep an eye on it.
  CHECK(sizeof(app::Board) < 24 * 1024);
}

namespace {

// The at_target bit of joint j after one tick with its servos `off` counts from where it
// holds (`set` moves the fake encoders).
template <class Set>
bool at_target_when_off(Rig& rig, uint8_t j, int off, Set set) {
  set(off);
  rig.host.take();
  rig.ticks(1);
  const auto out = rig.host.take();
  const proto::Message* t = Host::last(out, MsgId::kTelemetry);
  REQUIRE(t != nullptr);
  return (t->body.telemetry.joints[j].status & proto::joint_status::kAtTarget) != 0;
}

}  // namespace

TEST_CASE("telemetry: at_target is the band of the joint's kind") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make_unwatched();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);  // holding where they stand
  const auto elbow = [&rig](int off) { rig.bus.set_joint({8, 9, 10, 11}, off, true); };
  const auto wrist = [&rig](int off) { rig.bus[12].set_position(2048 + off); };
  const int cd = app::at_target_counts(b.table().joints[1].cfg);
  const int lone = app::at_target_counts(b.table().joints[2].cfg);
  CHECK(cd == proto::kAtTargetCounts);
  CHECK(lone == proto::kAtTargetCountsLonePwm);
  REQUIRE(lone > cd + 1);
  CHECK(at_target_when_off(rig, 1, cd - 1, elbow));
  CHECK_FALSE(at_target_when_off(rig, 1, cd + 1, elbow));
  elbow(0);
  CHECK(at_target_when_off(rig, 2, lone - 1, wrist));  // a lone servo floats in its gap
  CHECK_FALSE(at_target_when_off(rig, 2, lone + 1, wrist));
  // Switching counter-drive off (torque off: the bias signs are layout) makes the elbow a
  // joint of lone servos.
  proto::JointConfig c = b.table().joints[1].cfg;
  c.counter_drive_enable = false;
  rig.send(fake::torque(1u << 1, false));
  REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
  rig.send(fake::torque(1u << 1, true));
  rig.ticks(2);
  CHECK(at_target_when_off(rig, 1, lone - 1, elbow));

  Rig head(proto::BoardRole::kHead);
  head.options.telemetry_divider = 1;
  app::Board& h = head.make_unwatched();
  head.send(fake::torque(0xFF, true));
  head.ticks(2);
  const int own = app::at_target_counts(h.table().joints[0].cfg);
  CHECK(own == proto::kAtTargetCountsLonePosition);
  const auto pan = [&head](int off) { head.bus[1].set_position(2048 + off); };
  CHECK(at_target_when_off(head, 0, own - 1, pan));
  CHECK_FALSE(at_target_when_off(head, 0, own + 1, pan));
}
