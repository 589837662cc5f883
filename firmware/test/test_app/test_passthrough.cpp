// Board application: the servo bus pass-through (BUS_EXCHANGE / BUS_REPLY): what it
// refuses, when it sends, and the probe of every table servo it wrote.
#include <doctest.h>

#include "fakes.hpp"

using namespace fake;  // Host, Rig and the aha namespaces
using proto::ErrorCode;
using proto::MsgId;

namespace {

// A whole instruction packet: FF FF id len instr params checksum.
proto::BusExchange packet(uint8_t id, uint8_t instr, std::initializer_list<uint8_t> params) {
  proto::BusExchange m{};
  Bytes p = {0xFF, 0xFF, id, static_cast<uint8_t>(params.size() + 2), instr};
  p.insert(p.end(), params.begin(), params.end());
  unsigned sum = 0;
  for (size_t k = 2; k < p.size(); ++k) sum += p[k];
  p.push_back(static_cast<uint8_t>(~sum & 0xFFu));
  for (uint8_t b : p) m.packet[m.packet_count++].value = b;
  return m;
}

constexpr uint8_t kPing = 0x01;
constexpr uint8_t kRead = 0x02;
constexpr uint8_t kWrite = 0x03;
constexpr uint8_t kBroadcast = 0xFE;

// The ERROR among the board's answers (code kNone when there is none).
proto::Error error_of(const std::vector<proto::Message>& v) {
  const proto::Message* e = Host::find(v, MsgId::kError);
  proto::Error out{};
  if (e != nullptr) out = e->body.error;
  return out;
}

size_t pings_to(const Bus& bus, uint8_t id) {
  size_t n = 0;
  for (const Bytes& r : bus.requests) n += (r[2] == id && r[4] == kPing) ? 1 : 0;
  return n;
}

}  // namespace

TEST_CASE("pass-through: a READ goes out at the end of the next tick, its reply comes back") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.bus[12].table[7] = 0;
  auto out = rig.send(packet(12, kRead, {3, 2}));
  CHECK(out.empty());  // nothing before the tick
  CHECK(b.pass_through().pending());
  rig.ticks(1);
  const auto got = rig.host.take();
  const proto::Message* r = Host::find(got, MsgId::kBusReply);
  REQUIRE(r != nullptr);
  const proto::BusReply& reply = r->body.bus_reply;
  CHECK(reply.result == proto::BusResult::kOk);
  REQUIRE(reply.reply_count == 8);
  CHECK(reply.reply[2].value == 12);
  CHECK((reply.reply[5].value | (reply.reply[6].value << 8)) == 777);
  CHECK(reply.bus_time_us > 0);
  CHECK(reply.bus_time_us < app::BusPassThrough::kMaxWindowUs);
  CHECK_FALSE(b.pass_through().pending());
  // A broadcast PING collects every servo's reply until the line is quiet.
  rig.send(packet(kBroadcast, kPing, {}));
  rig.ticks(1);
  const auto all = rig.host.take();
  r = Host::find(all, MsgId::kBusReply);
  REQUIRE(r != nullptr);
  CHECK(r->body.bus_reply.reply_count == 12 * 6);
  // Nobody at id 30.
  rig.send(packet(30, kPing, {}));
  rig.ticks(1);
  const auto none = rig.host.take();
  r = Host::find(none, MsgId::kBusReply);
  REQUIRE(r != nullptr);
  CHECK(r->body.bus_reply.result == proto::BusResult::kNoReply);
  CHECK(b.stats().overruns == 0);
}

TEST_CASE("pass-through: packets that are not one whole PING, READ or WRITE are refused") {
  Rig rig;
  rig.make_unwatched();
  proto::BusExchange bad = packet(12, kPing, {});
  bad.packet[5].value ^= 1;  // checksum
  proto::Error e = error_of(rig.send(bad));
  CHECK(e.code == ErrorCode::kInconsistent);
  CHECK(e.field == 1);
  CHECK(e.index == 5);
  e = error_of(rig.send(packet(12, 0x04, {40, 1})));  // REG_WRITE
  CHECK(e.code == ErrorCode::kNotSupported);
  CHECK(e.index == 4);
  e = error_of(rig.send(packet(kBroadcast, kRead, {56, 2})));
  CHECK(e.code == ErrorCode::kInconsistent);
  // One at a time.
  CHECK(rig.send(packet(12, kPing, {})).empty());
  e = error_of(rig.send(packet(13, kPing, {})));
  CHECK(e.code == ErrorCode::kBusy);
}

TEST_CASE("pass-through: writes only to servos of unpowered joints, never torque on") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  rig.send(torque(0x02, true));  // elbow: servos 8-11
  rig.ticks(2);
  REQUIRE(b.joint_torque(1));
  proto::Error e = error_of(rig.send(packet(8, kWrite, {7, 0})));
  CHECK(e.code == ErrorCode::kTorqueOn);
  CHECK(e.index == 2);
  // Renumbering and broadcast writes need every joint unpowered.
  e = error_of(rig.send(packet(12, kWrite, {5, 30})));
  CHECK(e.code == ErrorCode::kTorqueOn);
  e = error_of(rig.send(packet(kBroadcast, kWrite, {7, 0})));
  CHECK(e.code == ErrorCode::kTorqueOn);
  // Reads pass, and so does a write to a joint that is off.
  CHECK(rig.send(packet(8, kRead, {56, 2})).empty());
  rig.ticks(1);
  CHECK(rig.send(packet(12, kWrite, {7, 0})).empty());
  rig.ticks(1);
  CHECK(Host::count(rig.host.take(), MsgId::kBusReply) == 1);
  // Never torque on, whatever the joint.
  e = error_of(rig.send(packet(13, kWrite, {39, 0, 1})));
  CHECK(e.code == ErrorCode::kNotSupported);
  CHECK(e.index == 7);
  CHECK(rig.bus[13].torque() == 0);
  // No id twice, no renumbering by broadcast.
  e = error_of(rig.send(packet(12, kWrite, {5, 13})));
  CHECK(e.code == ErrorCode::kInconsistent);
  rig.send(torque(0xFF, false));
  e = error_of(rig.send(packet(kBroadcast, kWrite, {5, 30})));
  CHECK(e.code == ErrorCode::kInconsistent);
  // During an e-stop no write passes.
  rig.send(proto::Estop{});
  e = error_of(rig.send(packet(12, kWrite, {7, 0})));
  CHECK(e.code == ErrorCode::kEstopActive);
  CHECK(rig.send(packet(12, kRead, {62, 1})).empty());
}

TEST_CASE("pass-through: a write is checked again when it goes out") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  CHECK(rig.send(packet(8, kWrite, {48, 0x10, 0})).empty());  // elbow is off: accepted
  rig.send(torque(0x02, true));  // and switched on before the tick
  REQUIRE(b.joint_torque(1));
  const size_t writes = rig.bus.count_instr(kWrite);
  rig.ticks(1);
  const auto got = rig.host.take();
  CHECK(error_of(got).code == ErrorCode::kTorqueOn);
  CHECK(Host::count(got, MsgId::kBusReply) == 0);
  CHECK(rig.bus.count_instr(kWrite) == writes);  // the tick's own writes are SYNC_WRITEs
  CHECK(rig.bus[8].u16(48) != 0x0010);
  CHECK_FALSE(b.pass_through().pending());
}

TEST_CASE("pass-through: a written servo is probed again; one gone faults its joint") {
  Rig rig;
  app::Board& b = rig.make_unwatched();
  const size_t before = pings_to(rig.bus, 12);
  rig.send(packet(12, kWrite, {7, 0}));
  rig.ticks(1);  // the exchange
  rig.ticks(1);  // the probe, in the next tick's spare time
  CHECK(pings_to(rig.bus, 12) == before + 1);
  CHECK(b.pass_through().reprobes_due() == 0);
  rig.ticks(5);
  CHECK(b.joint_fault(2) == 0);  // wrist_yaw goes on
  // A broadcast write reaches every servo: each is probed, a few per tick.
  rig.send(packet(kBroadcast, kWrite, {7, 0}));
  rig.ticks(1);
  CHECK(b.pass_through().reprobes_due() == 0x0FFF);
  rig.ticks(6);
  CHECK(b.pass_through().reprobes_due() == 0);
  CHECK(b.stats().overruns == 0);
  for (uint8_t j = 0; j < b.joint_count(); ++j) CHECK(b.joint_fault(j) == 0);
  // Servo 15 (gripper) stops answering after a write (renumbered away, say).
  rig.send(packet(15, kWrite, {7, 0}));
  rig.ticks(1);
  rig.bus[15].present = false;
  rig.ticks(6);
  CHECK((b.joint_fault(5) & proto::joint_fault::kServoTimeout) != 0);
  CHECK(Host::has_log(rig.host.take(), "probe failed"));
  // Back, and CLEAR_FAULT finds it.
  rig.bus[15].present = true;
  CHECK(is_ack(rig.send(proto::ClearFault{0x20}), MsgId::kClearFault));
  CHECK(b.joint_fault(5) == 0);
}

TEST_CASE("pass-through: a tick without spare time defers the exchange, then refuses it") {
  Rig rig;
  rig.options.tick_period_us = 2000;  // the 12-servo tick alone takes most of it
  rig.make_unwatched();
  rig.send(packet(kBroadcast, kPing, {}));
  rig.ticks(static_cast<int>(app::BusPassThrough::kMaxWaitTicks) - 1);
  CHECK(Host::count(rig.host.take(), MsgId::kBusReply) == 0);
  rig.ticks(1);
  const auto got = rig.host.take();
  const proto::Message* r = Host::find(got, MsgId::kBusReply);
  REQUIRE(r != nullptr);
  CHECK(r->body.bus_reply.result == proto::BusResult::kNoTime);
}

TEST_CASE("pass-through: a lift board has no servo bus") {
  Rig rig(proto::BoardRole::kLift, false);
  rig.make();
  proto::Error e = error_of(rig.send(packet(1, kPing, {})));
  CHECK(e.code == ErrorCode::kNotSupported);
}
