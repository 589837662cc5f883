#include "bus_passthrough.hpp"

#include <string.h>

#include "board_common.hpp"

namespace aha {
namespace app {

namespace {

using proto::ErrorCode;
using proto::LogLevel;
using servo::Instr;

// Packet layout: FF FF id len instruction params... checksum (len = params + 2).
constexpr uint8_t kId = 2;
constexpr uint8_t kLen = 3;
constexpr uint8_t kInstr = 4;
constexpr uint8_t kParams = 5;
constexpr size_t kOverhead = servo::kOverheadBytes;
// ERROR field indices of BUS_EXCHANGE: 0 the packet, 1 its bytes (index = byte).
constexpr uint8_t kFieldPacket = 0;
constexpr uint8_t kFieldByte = 1;

uint8_t checksum(const uint8_t* p, size_t n) {
  uint32_t sum = 0;
  for (size_t i = kId; i + 1 < n; ++i) sum += p[i];
  return static_cast<uint8_t>(~sum & 0xFFu);
}

bool covers(uint8_t addr, size_t count, uint8_t reg) { return addr <= reg && reg < addr + count; }

template <class R>
bool refuse(R& why, ErrorCode code, size_t byte) {
  why.code = code;
  why.byte = static_cast<uint8_t>(byte);
  return false;
}

}  // namespace

BusPassThrough::BusPassThrough(servo::Transport& link, const servo::BusConfig& bus, Clock& clock,
                               HostLink& host, ServoJoints& joints, bool enabled)
    : link_(link),
      bus_(bus),
      clock_(clock),
      host_(host),
      joints_(joints),
      enabled_(enabled),
      pending_(false),
      waited_ticks_(0),
      header_{},
      packet_len_(0),
      listen_(false),
      expected_(0),
      reprobe_due_(0) {
  memset(packet_, 0, sizeof packet_);
}

// ---- the request ----------------------------------------------------------------------

bool BusPassThrough::check_packet(const uint8_t* p, size_t n, Refusal& why) const {
  if (p[0] != servo::kHeaderByte) return refuse(why, ErrorCode::kInconsistent, 0);
  if (p[1] != servo::kHeaderByte) return refuse(why, ErrorCode::kInconsistent, 1);
  if (p[kId] > servo::kBroadcastId) return refuse(why, ErrorCode::kOutOfRange, kId);
  if (p[kLen] + 4u != n) return refuse(why, ErrorCode::kInconsistent, kLen);
  if (p[n - 1] != checksum(p, n)) return refuse(why, ErrorCode::kInconsistent, static_cast<uint8_t>(n - 1));
  const bool broadcast = p[kId] == servo::kBroadcastId;
  switch (static_cast<Instr>(p[kInstr])) {
    case Instr::Ping:
      if (n != kOverhead) return refuse(why, ErrorCode::kInconsistent, kLen);
      return true;
    case Instr::Read:
      if (n != kOverhead + 2) return refuse(why, ErrorCode::kInconsistent, kLen);
      // A broadcast READ would have every servo answer at once.
      if (broadcast) return refuse(why, ErrorCode::kInconsistent, kId);
      if (p[kParams + 1] == 0 || p[kParams + 1] + kOverhead > kMaxReply) {
        return refuse(why, ErrorCode::kOutOfRange, kParams + 1);
      }
      return true;
    case Instr::Write:
      if (n < kOverhead + 2) return refuse(why, ErrorCode::kInconsistent, kLen);
      return true;
    default:
      // REG_WRITE/ACTION would apply a write later, unchecked; sync packets address many.
      return refuse(why, ErrorCode::kNotSupported, kInstr);
  }
}

bool BusPassThrough::servo_powered(uint8_t k) const {
  const ServoRun& s = joints_.servos().at(k);
  // A missing servo keeps its torque off pending until a probe finds it, but it is told
  // PWM 0 and torque off with every tick's writes: a missing servo that hears the bus
  // (the one the pass-through talks to) is limp, so only a present one awaiting its
  // read-back counts as powered.
  return (s.present && s.torque_off_pending) || joints_.joint_powered(s.joint);
}

bool BusPassThrough::any_joint_powered() const {
  for (uint8_t k = 0; k < joints_.servos().count(); ++k) {
    if (servo_powered(k)) return true;
  }
  return false;
}

bool BusPassThrough::check_write(const uint8_t* p, size_t n, Refusal& why) const {
  const uint8_t id = p[kId];
  const uint8_t addr = p[kParams];
  const uint8_t* data = p + kParams + 1;
  const size_t count = n - kOverhead - 1;
  if (joints_.estop_latched()) return refuse(why, ErrorCode::kEstopActive, kNoByte);
  // The pass-through never powers a servo: only torque off (0) may be written.
  const uint8_t torque = servo::reg::kTorqueEnable;
  if (covers(addr, count, torque) && data[torque - addr] != 0) {
    return refuse(why, ErrorCode::kNotSupported, static_cast<uint8_t>(kParams + 1 + torque - addr));
  }
  const bool broadcast = id == servo::kBroadcastId;
  const bool renumbers = covers(addr, count, servo::reg::kId);
  if (renumbers) {
    const uint8_t at = static_cast<uint8_t>(kParams + 1 + servo::reg::kId - addr);
    if (broadcast) return refuse(why, ErrorCode::kInconsistent, kId);
    const uint8_t new_id = data[servo::reg::kId - addr];
    if (new_id > servo::kMaxServoId) return refuse(why, ErrorCode::kOutOfRange, at);
    for (uint8_t k = 0; k < joints_.servos().count(); ++k) {
      const ServoRun& s = joints_.servos().at(k);
      if (s.present && s.id == new_id && new_id != id) {
        return refuse(why, ErrorCode::kInconsistent, at);
      }
    }
  }
  if ((broadcast || renumbers) && any_joint_powered()) {
    return refuse(why, ErrorCode::kTorqueOn, kId);
  }
  for (uint8_t k = 0; k < joints_.servos().count(); ++k) {
    if (joints_.servos().at(k).id == id && servo_powered(k)) {
      return refuse(why, ErrorCode::kTorqueOn, kId);
    }
  }
  return true;
}

void BusPassThrough::on_exchange(const proto::Header& h, const proto::BusExchange& m) {
  if (!enabled_) return host_.error(h, ErrorCode::kNotSupported);
  uint8_t p[kMaxPacket];
  const size_t n = m.packet_count <= kMaxPacket ? m.packet_count : kMaxPacket;
  for (size_t i = 0; i < n; ++i) p[i] = m.packet[i].value;
  Refusal why{ErrorCode::kNone, kNoByte};
  bool ok = n >= kOverhead ? check_packet(p, n, why) : refuse(why, ErrorCode::kBadLength, kNoByte);
  if (ok && pending_) ok = refuse(why, ErrorCode::kBusy, kNoByte);
  if (ok && static_cast<Instr>(p[kInstr]) == Instr::Write) ok = check_write(p, n, why);
  if (!ok) return refuse_now(h, why);
  memcpy(packet_, p, n);
  packet_len_ = static_cast<uint8_t>(n);
  header_ = h;
  waited_ticks_ = 0;
  const Instr instr = static_cast<Instr>(p[kInstr]);
  const bool broadcast = p[kId] == servo::kBroadcastId;
  listen_ = !(broadcast && instr == Instr::Write);
  // A unicast exchange ends with its one status packet; a broadcast PING when the line
  // goes quiet.
  expected_ = broadcast ? uint8_t{0}
                        : static_cast<uint8_t>(kOverhead + (instr == Instr::Read ? p[kParams + 1] : 0));
  pending_ = true;
}

void BusPassThrough::refuse_now(const proto::Header& h, const Refusal& why) {
  if (why.byte == kNoByte) return host_.error(h, why.code, kFieldPacket);
  host_.error(h, why.code, kFieldByte, why.byte);
}

// ---- in the tick's spare time ---------------------------------------------------------

uint32_t BusPassThrough::time_left(uint32_t tick_start_us, uint32_t period_us) {
  const uint32_t used = clock_.now_us() - tick_start_us + kTickMarginUs;
  return used >= period_us ? 0u : period_us - used;
}

void BusPassThrough::run(uint32_t tick_start_us, uint32_t period_us) {
  for (uint8_t k = 0; k < kMaxBoardServos && reprobe_due_ != 0; ++k) {
    if ((reprobe_due_ & (1u << k)) == 0) continue;
    if (time_left(tick_start_us, period_us) < kProbeReserveUs) break;  // next tick
    reprobe_due_ = static_cast<uint16_t>(reprobe_due_ & ~(1u << k));
    reprobe(k);
  }
  if (!pending_) return;
  // A joint may have been switched on, or the e-stop latched, since the request came.
  Refusal why{ErrorCode::kNone, kNoByte};
  if (static_cast<Instr>(packet_[kInstr]) == Instr::Write && !check_write(packet_, packet_len_, why)) {
    pending_ = false;
    return refuse_now(header_, why);
  }
  const uint32_t left = time_left(tick_start_us, period_us);
  const uint32_t send_us = packet_len_ * bus_.byte_time_ns / 1000u;
  // Room for the packet and the first reply byte at least; the window takes the rest.
  const uint32_t least = send_us + (listen_ ? bus_.reply_timeout_us + expected_ * bus_.byte_time_ns / 1000u : 0u);
  if (left < least) {
    if (++waited_ticks_ < kMaxWaitTicks) return;
    proto::BusReply r;
    memset(&r, 0, sizeof r);
    r.ref_seq = header_.seq;
    r.result = proto::BusResult::kNoTime;
    pending_ = false;
    return host_.send(r);
  }
  const uint32_t window = left - send_us;
  exchange(window < kMaxWindowUs ? window : kMaxWindowUs);
}

void BusPassThrough::exchange(uint32_t window_us) {
  pending_ = false;
  proto::BusReply r;
  memset(&r, 0, sizeof r);
  r.ref_seq = header_.seq;
  uint8_t reply[kMaxReply];
  size_t got = 0;
  link_.flush_input();  // late replies of the tick's own traffic
  const uint32_t t0 = clock_.now_us();
  const bool sent = link_.write(packet_, packet_len_);
  if (sent && listen_) {
    const size_t want_total = expected_ != 0 ? expected_ : kMaxReply;
    while (got < want_total) {
      const uint32_t elapsed = clock_.now_us() - t0;
      if (elapsed >= window_us) break;
      const uint32_t rest = window_us - elapsed;
      const uint32_t wait = rest < bus_.reply_timeout_us ? rest : bus_.reply_timeout_us;
      size_t n = link_.read(reply + got, want_total - got, wait);
      if (n == 0) break;  // the line went quiet
      if (n > want_total - got) n = want_total - got;
      got += n;
    }
  }
  const uint32_t dt = clock_.now_us() - t0;
  r.result = !sent ? proto::BusResult::kSendFailed
                   : got != 0 ? proto::BusResult::kOk : proto::BusResult::kNoReply;
  r.bus_time_us = saturate16(dt);
  r.reply_count = static_cast<uint8_t>(got);
  for (size_t i = 0; i < got; ++i) r.reply[i].value = reply[i];
  add_bus_time(dt, packet_len_ + got);
  // A write that may have reached a servo of the table: probed again before it is used.
  if (sent && static_cast<Instr>(packet_[kInstr]) == Instr::Write) mark_written(packet_, packet_len_);
  host_.send(r);
}

void BusPassThrough::mark_written(const uint8_t* p, size_t n) {
  const uint8_t id = p[kId];
  const uint8_t addr = p[kParams];
  const bool renumbers = covers(addr, n - kOverhead - 1, servo::reg::kId);
  const uint8_t new_id = renumbers ? p[kParams + 1 + servo::reg::kId - addr] : id;
  ServoSet& servos = joints_.servos();
  for (uint8_t k = 0; k < servos.count(); ++k) {
    ServoRun& s = servos.at(k);
    if (id != servo::kBroadcastId && s.id != id && s.id != new_id) continue;
    // Out of the tick's reads and writes until the probe; its joint is unpowered.
    s.present = false;
    reprobe_due_ = static_cast<uint16_t>(reprobe_due_ | (1u << k));
  }
}

void BusPassThrough::reprobe(uint8_t k) {
  ServoSet& servos = joints_.servos();
  if (k >= servos.count()) return;
  ServoRun& s = servos.at(k);
  // A table rebuilt meanwhile has probed its servos itself; a powered one is not touched.
  if (s.present || servo_powered(k)) return;
  s.present = servos.probe(s);
  s.miss_run = 0;
  Text t;
  t.s("servo ").u(s.id).s(" written through the bus pass-through: ");
  if (s.present) {
    t.s("probed again, in use");
    return host_.log(LogLevel::kDebug, t);
  }
  t.s("probe failed (").s(servo::bus_status_name(static_cast<servo::BusStatus>(s.probe_status)))
      .s("), left out; CLEAR_FAULT probes it again");
  host_.log(LogLevel::kWarning, t);
}

void BusPassThrough::add_bus_time(uint32_t dt_us, size_t bytes) {
  BusTime& t = joints_.servos().time();
  if (!t.in_tick) {
    t.command_us += dt_us;
    return;
  }
  t.tick_us += dt_us;
  t.tick_wire_us += static_cast<uint32_t>(bytes * bus_.byte_time_ns / 1000u);
}

}  // namespace app
}  // namespace aha
