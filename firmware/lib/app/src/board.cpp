#include "board.hpp"

#include <string.h>

#include "board_common.hpp"

namespace aha {
namespace app {

namespace {

using proto::ErrorCode;
using proto::LogLevel;

proto::BoardRole known_role(proto::BoardRole role) {
  return proto::is_known(role) ? role : proto::BoardRole::kArm;
}

// A lift board's step generator plans at most this far ahead.
constexpr uint32_t kLiftMaxTickUs = lift::StepGenerator::kMaxTickNs / 1000u;
// A new tick period is refused when the servo bus already needs more than this share of it.
constexpr uint32_t kBusSharePercent = 80;

uint32_t tick_period(const BoardOptions& o) {
  uint32_t p = o.tick_period_us;
  if (p < 1000u) p = 1000u;
  if (p > 1000000u) p = 1000000u;
  if (known_role(o.role) == proto::BoardRole::kLift && p > kLiftMaxTickUs) p = kLiftMaxTickUs;
  return p;
}

}  // namespace

Board::Board(servo::Transport& servo_link, HostSink& host, Clock& clock, Storage& storage,
             const BoardOptions& options, LiftIo* lift)
    : host_(host),
      clock_(clock),
      role_(known_role(options.role)),
      period_us_(tick_period(options)),
      boot_id_(options.boot_id),
      watchdog_(host_, options.watchdog_timeout_us, options.watchdog_action),
      config_(storage, host_),
      servo_(servo_link, options.bus, clock, host_, watchdog_, period_us_,
             options.fault_ticks == 0 ? uint8_t{1} : options.fault_ticks),
      lift_(role_ == proto::BoardRole::kLift ? lift : nullptr, options.lift,
            options.lift_home_on_start, period_us_, clock, host_, watchdog_),
      telemetry_(host_, options.telemetry_divider, options.health_period_ms),
      pass_(servo_link, options.bus, clock, host_, servo_, role_ != proto::BoardRole::kLift),
      n_groups_(0),
      host_mismatch_(false),
      started_(false),
      ticked_(false),
      last_tick_us_(0),
      tick_(0),
      last_overrun_log_us_(0),
      overrun_logged_(false),
      bus_peak_us_(0),
      bus_peak_prev_us_(0) {
  copy_text(name_, sizeof name_, options.name != nullptr ? options.name : proto::name_of(role_));
  memset(&stats_, 0, sizeof stats_);
  // The role's one wiring decision: which joint groups this board has.
  groups_[n_groups_++] = role_ == proto::BoardRole::kLift ? static_cast<JointGroup*>(&lift_)
                                                          : static_cast<JointGroup*>(&servo_);
  servo_.set_health_reads(telemetry_.health_on());
}

void Board::start() {
  if (started_) return;
  started_ = true;
  config_.load(role_, period_us_, servo_.table());
  for (uint8_t g = 0; g < n_groups_; ++g) groups_[g]->start();
  Text t;
  t.s("boot: ").s(proto::name_of(role_)).s(" '").s(name_).s("' fw ").s(AHA_FIRMWARE_VERSION)
      .s(", ").u(servo_.table().count).s(" joints, ").u(servo_count()).s(" servos, tick ")
      .u(period_us_).s(" us");
  host_.log(LogLevel::kInfo, t);
  config_.send_note();
}

// ---- host link ------------------------------------------------------------------------

void Board::on_host_bytes(const uint8_t* data, size_t len) {
  if (data == nullptr) return;
  if (!started_) start();
  host_.receive(data, len, *this);
}

void Board::on_rejected(const proto::Rejection& r) {
  host_.send(proto::error_reply(r));
  // HELLO and INFO are frozen across protocol versions: a host speaking another version
  // still learns who this board is, so it can name what it refuses.
  if (r.code == ErrorCode::kBadVersion && r.has_header &&
      r.header.msg_id == static_cast<uint8_t>(proto::MsgId::kHello)) {
    host_mismatch_ = true;
    send_info();
  }
}

void Board::on_message(const proto::Header& h, const proto::Message& m) {
  for (uint8_t g = 0; g < n_groups_; ++g) {
    if (!groups_[g]->handle(h, m)) continue;
    // JOINT_CONFIG is the one group command that may change the stored table.
    if (m.id == proto::MsgId::kJointConfig) config_.note_change(servo_.table());
    return;
  }
  on_board_message(h, m);
}

void Board::on_board_message(const proto::Header& h, const proto::Message& m) {
  switch (m.id) {
    case proto::MsgId::kHello:
      return on_hello(m.body.hello);
    case proto::MsgId::kPing:
      return on_ping(h, m.body.ping);
    case proto::MsgId::kSetTelemetry: {
      const proto::SetTelemetry& s = m.body.set_telemetry;
      telemetry_.configure(s.divider, s.health_period_ms, clock_.now_us());
      servo_.set_health_reads(telemetry_.health_on());
      return host_.ack(h);
    }
    case proto::MsgId::kSetTickRate:
      return on_set_tick_rate(h, m.body.set_tick_rate);
    case proto::MsgId::kGetLinkStats:
      return telemetry_.send_link_stats(watchdog_.trips(), servo_.servos());
    case proto::MsgId::kSaveConfig:
      if (!config_.save(servo_.table(), role_)) return host_.error(h, ErrorCode::kStorageFailed);
      return host_.ack(h);
    case proto::MsgId::kBusExchange:
      return pass_.on_exchange(h, m.body.bus_exchange);
    case proto::MsgId::kRestoreDefaults:
      if (!servo_.restore_defaults(role_)) return host_.error(h, ErrorCode::kBusy);
      config_.restored(servo_.table());
      return host_.ack(h);
    default:
      // Anything this board's groups do not serve (MOTOR_DRIVE on a lift board, lift
      // messages on an arm board).
      return host_.error(h, ErrorCode::kNotSupported);
  }
}

void Board::on_hello(const proto::Hello& m) {
  host_mismatch_ = m.schema_hash != proto::kSchemaHash ||
                   m.protocol_version != proto::kProtocolVersion;
  send_info();
  send_standing_notes();
}

void Board::on_ping(const proto::Header& h, const proto::Ping& m) {
  proto::Pong p;
  p.ref_seq = h.seq;
  p.token = m.token;
  p.board_time_us = clock_.now_us();
  p.tick = tick_;
  p.boot_id = boot_id_;  // lets the host see a reset from any PING, not only HELLO
  host_.send(p);
}

void Board::send_info() {
  proto::Info info;
  memset(&info, 0, sizeof info);
  info.protocol_version = proto::kProtocolVersion;
  info.schema_hash = proto::kSchemaHash;
  copy_text(info.firmware_version, sizeof info.firmware_version, AHA_FIRMWARE_VERSION);
  info.role = role_;
  copy_text(info.board_name, sizeof info.board_name, name_);
  info.boot_id = boot_id_;
  info.tick_period_us = period_us_;
  info.servo_count = servo_count();
  for (uint8_t g = 0; g < n_groups_; ++g) groups_[g]->describe(info);
  host_.send(info);
}

void Board::send_standing_notes() {
  // What a host connecting late would otherwise have missed.
  config_.send_note();
  for (uint8_t g = 0; g < n_groups_; ++g) groups_[g]->standing_notes();
  if (estop_latched()) {
    Text t;
    t.s("e-stop latched: CLEAR_FAULT to release");
    host_.log(LogLevel::kWarning, t);
  }
}

// ---- state --------------------------------------------------------------------------

BoardStats Board::stats() const {
  BoardStats s = stats_;
  const HostLink::Counters& c = host_.counters();
  s.frames_ok = c.frames_ok;
  s.frames_rejected = c.frames_rejected;
  s.commands_refused = c.commands_refused;
  s.frames_sent = c.frames_sent;
  s.frames_dropped = c.frames_dropped;
  s.command_bus_us = servo_.servos().time().command_us;
  s.watchdog_trips = watchdog_.trips();
  s.sync_read_failures = servo_.servos().sync_read_failures();
  s.faults_raised = 0;
  for (uint8_t g = 0; g < n_groups_; ++g) s.faults_raised += groups_[g]->faults_raised();
  return s;
}

uint16_t Board::status_bits() const {
  uint16_t b = config_.status_bits();
  for (uint8_t g = 0; g < n_groups_; ++g) b |= groups_[g]->status_bits();
  if (watchdog_.tripped()) b |= proto::board_status::kCommandTimeout;
  if (host_mismatch_) b |= proto::board_status::kHostMismatch;
  return b;
}

uint8_t Board::joint_count() const {
  uint8_t n = 0;
  for (uint8_t g = 0; g < n_groups_; ++g) n = static_cast<uint8_t>(n + groups_[g]->joint_count());
  return n;
}

const JointGroup* Board::group_of(uint8_t joint, uint8_t& local) const {
  local = joint;
  for (uint8_t g = 0; g < n_groups_; ++g) {
    if (local < groups_[g]->joint_count()) return groups_[g];
    local = static_cast<uint8_t>(local - groups_[g]->joint_count());
  }
  return nullptr;
}

uint16_t Board::joint_fault(uint8_t joint) const {
  uint8_t local = 0;
  const JointGroup* g = group_of(joint, local);
  return g == nullptr ? uint16_t{0} : g->joint_fault(local);
}

bool Board::joint_torque(uint8_t joint) const {
  uint8_t local = 0;
  const JointGroup* g = group_of(joint, local);
  return g != nullptr && g->joint_torque(local);
}

bool Board::estop_latched() const {
  for (uint8_t g = 0; g < n_groups_; ++g) {
    if (groups_[g]->estop_latched()) return true;
  }
  return false;
}

void Board::on_set_tick_rate(const proto::Header& h, const proto::SetTickRate& m) {
  // A lift board's rails always hold their position: its step timing stays as built.
  if (role_ == proto::BoardRole::kLift) return host_.error(h, ErrorCode::kNotSupported);
  const uint32_t p = m.tick_period_us;
  for (uint8_t j = 0; j < servo_.joint_count(); ++j) {
    if (servo_.joint_powered(j)) return host_.error(h, ErrorCode::kBusy);
  }
  // The bus work of a tick does not shrink with the period: refuse a period it would fill.
  if (static_cast<uint64_t>(recent_bus_us()) * 100u > static_cast<uint64_t>(p) * kBusSharePercent) {
    return host_.error(h, ErrorCode::kOutOfRange, 0);
  }
  uint8_t bad = 0;
  if (!check_table(servo_.table(), p, &bad).ok()) return host_.error(h, ErrorCode::kInconsistent, 0);
  telemetry_.set_period(period_us_, p);
  period_us_ = p;
  servo_.set_period(p);
  Text t;
  t.s("tick period ").u(p).s(" us, telemetry every ").u(telemetry_.divider()).s(" ticks");
  host_.log(LogLevel::kInfo, t);
  host_.ack(h);
}

uint32_t Board::recent_bus_us() const {
  return bus_peak_us_ > bus_peak_prev_us_ ? bus_peak_us_ : bus_peak_prev_us_;
}

// ---- tick -----------------------------------------------------------------------------

void Board::tick(uint32_t now_us) {
  if (!started_) start();
  BusTime& bus = servo_.servos().time();
  bus.in_tick = true;
  const uint32_t t0 = clock_.now_us();
  if (ticked_ && now_us - last_tick_us_ > period_us_ + period_us_ / 2u) ++stats_.late_ticks;
  ticked_ = true;
  last_tick_us_ = now_us;
  bus.tick_us = 0;
  bus.tick_wire_us = 0;

  // 1. the command watchdog; 2. each group's tick (servos: read, control, write,
  // health; lift: step generation); 3. the reports; 4. the bus pass-through.
  for (uint8_t g = 0; g < n_groups_; ++g) watchdog_.check(now_us, *groups_[g]);
  for (uint8_t g = 0; g < n_groups_; ++g) groups_[g]->run(now_us);
  const TickTiming previous{stats_.last_tick_us, stats_.last_bus_us, stats_.overruns};
  telemetry_.send_telemetry(tick_, now_us, status_bits(), groups_, n_groups_, servo_.servos(),
                            previous);
  telemetry_.send_health(now_us, servo_.servos());
  // 4. a BUS_EXCHANGE (and the re-probes after pass-through writes) in the time left.
  pass_.run(t0, period_us_);
  ++tick_;
  host_.set_tick(tick_);
  bus.in_tick = false;
  finish_tick(now_us, t0);
}

void Board::finish_tick(uint32_t now_us, uint32_t t0) {
  const BusTime& bus = servo_.servos().time();
  const uint32_t dt = clock_.now_us() - t0;
  BoardStats& s = stats_;
  ++s.ticks;
  s.last_tick_us = dt;
  s.last_bus_us = bus.tick_us;
  s.last_wire_us = bus.tick_wire_us;
  if (dt > s.max_tick_us) s.max_tick_us = dt;
  if (bus.tick_us > s.max_bus_us) s.max_bus_us = bus.tick_us;
  s.sum_tick_us += dt;
  s.sum_bus_us += bus.tick_us;
  if (bus.tick_us > bus_peak_us_) bus_peak_us_ = bus.tick_us;
  if (s.ticks % kBusWindowTicks == 0) {
    bus_peak_prev_us_ = bus_peak_us_;
    bus_peak_us_ = 0;
  }
  if (dt <= period_us_) return;
  ++s.overruns;
  // At most one line a second, so an overloaded board does not flood the link.
  if (overrun_logged_ && now_us - last_overrun_log_us_ < 1000000u) return;
  overrun_logged_ = true;
  last_overrun_log_us_ = now_us;
  Text t;
  t.s("tick overrun: ").u(dt).s(" us (bus ").u(bus.tick_us).s(" us) > period ").u(period_us_)
      .s(" us; ").u(s.overruns).s(" so far");
  host_.log(LogLevel::kWarning, t);
}

}  // namespace app
}  // namespace aha
