#include "board.hpp"

#include <math.h>
#include <string.h>

namespace aha {
namespace app {

namespace {

using proto::ErrorCode;
using proto::JointMode;
using proto::LogLevel;
using servo::BusStatus;
namespace jf = proto::joint_fault;
namespace js = proto::joint_status;
namespace bs = proto::board_status;

constexpr float kPi = 3.14159265358979323846f;
constexpr float kCountsPerRad = 4096.0f / (2.0f * kPi);
// |q_r - q| below this (servo frame) counts as at target: 3 encoder counts.
constexpr float kAtTargetRad = 3.0f / kCountsPerRad;

// Faults that take the joint out of service until CLEAR_FAULT. A command timeout is
// latched for the host to see, but the joint stays usable (new targets resume it).
constexpr uint16_t kBlockingFaults = static_cast<uint16_t>(jf::kKnownMask & ~jf::kCommandTimeout);
// Faults that also stop (and refuse) an open-loop MOTOR_DRIVE. A drive reads the raw
// encoders only, so disagreeing encoders or wrong mount signs - what calibration is
// there to find - do not stop it.
constexpr uint16_t kDriveBlockingFaults =
    static_cast<uint16_t>(kBlockingFaults & ~(jf::kEncoderDisagree | jf::kMountSign));
// Two motors of one joint whose joint-frame motion since the joint was powered differs
// in sign by more than this each way have a wrong mount sign. Far above what a correct
// joint shows: both gear gaps (~11 counts each) plus contact deflection at stall.
constexpr int32_t kSignCheckCounts = 32;
// Servo error bits that fault a joint. An angle-sensor error also voids the reading.
constexpr uint8_t kFaultErrorBits =
    static_cast<uint8_t>(servo::err::kVoltage | servo::err::kAngleSensor |
                         servo::err::kOverheat | servo::err::kOvercurrent |
                         servo::err::kOverload);

float clampf(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }

// Schema ranges of the TELEMETRY fields: a frame the host would reject is never sent.
float tele_pos(float x) { return clampf(x, -proto::kPositionLimit, proto::kPositionLimit); }
float tele_vel(float x) { return clampf(x, -proto::kVelocityLimit, proto::kVelocityLimit); }

uint16_t wrap_counts(float counts) {
  int32_t k = static_cast<int32_t>(floorf(counts + 0.5f)) % 4096;
  if (k < 0) k += 4096;
  return static_cast<uint16_t>(k);
}

void copy_text(char* dst, size_t cap, const char* src) {
  size_t n = 0;
  if (src != nullptr) {
    while (n + 1 < cap && src[n] != '\0') {
      const char c = src[n];
      dst[n] = (c >= 0x20 && c <= 0x7E) ? c : '?';
      ++n;
    }
  }
  dst[n] = '\0';
}

uint16_t saturate16(uint32_t v) { return v > 0xFFFFu ? uint16_t{0xFFFF} : static_cast<uint16_t>(v); }

}  // namespace

Board::Board(servo::Transport& servo_link, HostSink& host, Clock& clock, Storage& storage,
             const BoardOptions& options, LiftIo* lift)
    : bus_(servo_link, options.bus),
      host_(host),
      lift_io_(options.role == proto::BoardRole::kLift ? lift : nullptr),
      n_axes_(0),
      lift_cfg_(options.lift),
      lift_home_on_start_(options.lift_home_on_start),
      clock_(clock),
      store_(storage),
      decoder_(proto::Receiver::kBoard),
      role_(options.role),
      boot_id_(options.boot_id),
      period_us_(options.tick_period_us),
      watchdog_us_(options.watchdog_timeout_us),
      watchdog_action_(options.watchdog_action),
      fault_ticks_(options.fault_ticks == 0 ? uint8_t{1} : options.fault_ticks),
      telemetry_divider_(options.telemetry_divider),
      health_period_ms_(options.health_period_ms > 60000 ? uint16_t{60000} : options.health_period_ms),
      n_servos_(0),
      config_source_(ConfigSource::kDefaultsNoRecord),
      stored_digest_(0),
      stored_valid_(false),
      config_defaulted_(false),
      unsaved_(true),
      estop_(false),
      host_mismatch_(false),
      watchdog_tripped_(false),
      stream_armed_(false),
      last_stream_us_(0),
      bus_error_(false),
      started_(false),
      ticked_(false),
      in_tick_(false),
      last_tick_us_(0),
      tick_(0),
      tick_bus_us_(0),
      tick_wire_us_(0),
      last_health_us_(0),
      last_overrun_log_us_(0),
      overrun_logged_(false),
      health_next_(0),
      tx_seq_(0) {
  if (!proto::is_known(role_)) role_ = proto::BoardRole::kArm;
  if (period_us_ < 1000u) period_us_ = 1000u;
  if (period_us_ > 1000000u) period_us_ = 1000000u;
  if (lift_io_ != nullptr) {
    const uint8_t n = lift_io_->axis_count();
    n_axes_ = n > kMaxLiftAxes ? kMaxLiftAxes : n;
  }
  if (lift_role() && period_us_ > lift::StepGenerator::kMaxTickNs / 1000u) {
    period_us_ = lift::StepGenerator::kMaxTickNs / 1000u;
  }
  memset(lift_seen_state_, 0, sizeof lift_seen_state_);
  memset(lift_seen_fault_, 0, sizeof lift_seen_fault_);
  copy_text(name_, sizeof name_, options.name != nullptr ? options.name : proto::name_of(role_));
  memset(&table_, 0, sizeof table_);
  memset(jr_, 0, sizeof jr_);
  memset(servos_, 0, sizeof servos_);
  memset(old_servos_, 0, sizeof old_servos_);
  memset(&load_report_, 0, sizeof load_report_);
  memset(&stats_, 0, sizeof stats_);
  memset(ids_, 0, sizeof ids_);
  memset(map_, 0, sizeof map_);
  memset(duty_, 0, sizeof duty_);
  memset(pos_, 0, sizeof pos_);
  memset(results_, 0, sizeof results_);
  memset(block_, 0, sizeof block_);
  memset(&out_, 0, sizeof out_);
}

// ---- start-up and configuration ---------------------------------------------------

void Board::start() {
  if (started_) return;
  started_ = true;
  load_report_ = store_.load(role_, period_us_, table_);
  config_source_ = load_report_.source;
  stored_valid_ = config_source_ == ConfigSource::kStored;
  config_defaulted_ = !stored_valid_;
  stored_digest_ = table_digest(table_);
  apply_table(true);
  update_unsaved();
  if (lift_role()) start_lift();
  Text t;
  t.s("boot: ").s(proto::name_of(role_)).s(" '").s(name_).s("' fw ").s(AHA_FIRMWARE_VERSION)
      .s(", ").u(table_.count).s(" joints, ").u(n_servos_).s(" servos, tick ").u(period_us_)
      .s(" us");
  log(LogLevel::kInfo, t);
  send_config_note();
}

void Board::apply_table(bool probe_all) {
  memset(jr_, 0, sizeof jr_);
  for (uint8_t j = 0; j < kMaxJoints; ++j) ctl_[j].disable();
  for (uint8_t j = 0; j < table_.count; ++j) configure_joint_controller(j);
  rebuild_servos(probe_all);
}

void Board::configure_joint_controller(uint8_t j) {
  control::JointConfig k;
  const proto::Verdict v = to_control(table_.joints[j].cfg, period_us_, k);
  if (!v.ok() || ctl_[j].configure(k) != control::Status::Ok) {
    // Tables are checked before they get here; this is a firmware bug, so say so.
    Text t;
    t.s("joint ").u(j).s(": configuration refused by the controller");
    log(LogLevel::kError, t);
  }
}

void Board::rebuild_servos(bool probe_all) {
  const uint8_t n_old = n_servos_;
  memcpy(old_servos_, servos_, sizeof servos_);
  memset(servos_, 0, sizeof servos_);
  uint8_t n = 0;
  for (uint8_t j = 0; j < table_.count; ++j) {
    const proto::JointConfig& c = table_.joints[j].cfg;
    jr_[j].first_servo = n;
    for (uint8_t i = 0; i < c.motors_count && n < kMaxBoardServos; ++i, ++n) {
      ServoRun& s = servos_[n];
      s.id = c.motors[i].servo_id;
      s.joint = j;
      s.motor = i;
      s.mode = c.mode;
      s.raw = -1;
      bool kept = false;
      if (!probe_all) {
        for (uint8_t k = 0; k < n_old; ++k) {
          const ServoRun& o = old_servos_[k];
          if (o.id == s.id && o.mode == s.mode && o.present) {
            s.present = true;
            s.valid = o.valid;
            s.health_valid = o.health_valid;
            s.health = o.health;
            s.error_bits = o.error_bits;
            s.miss_run = o.miss_run;
            s.raw = o.raw;
            s.probe_status = o.probe_status;
            s.torque_off_pending = o.torque_off_pending;
            kept = true;
            break;
          }
        }
      }
      if (!kept) s.present = probe_servo(s);
    }
  }
  n_servos_ = n;
  for (uint8_t k = 0; k < n_servos_; ++k) {
    if (!servos_[k].present) {
      raise_fault(servos_[k].joint, jf::kServoTimeout, "servo missing at start-up",
                  servos_[k].id);
    }
  }
  health_next_ = 0;
}

bool Board::probe_servo(ServoRun& s) {
  const uint32_t t0 = bus_begin();
  BusStatus st = bus_.check_model(s.id, servo::kModelSts3215);
  if (st == BusStatus::Ok) {
    // Torque off first in both modes: the board starts with every joint limp.
    st = s.mode == JointMode::kPwmPid ? bus_.configure_pwm_mode(s.id, false)
                                      : configure_position_mode(s.id);
  }
  bus_end(t0);
  s.probe_status = static_cast<uint8_t>(st);
  return st == BusStatus::Ok;
}

BusStatus Board::configure_position_mode(uint8_t id) {
  BusStatus st = bus_.set_torque(id, false);
  if (st != BusStatus::Ok) return st;
  uint8_t mode = 0xFF;
  st = bus_.read_u8(id, servo::reg::kMode, mode);
  if (st != BusStatus::Ok) return st;
  if (mode == static_cast<uint8_t>(servo::Mode::Position)) return BusStatus::Ok;
  // EEPROM write only when needed (a reboot does not wear it), always re-locked.
  st = bus_.write_u8(id, servo::reg::kLock, 0);
  if (st != BusStatus::Ok) return st;
  st = bus_.write_u8(id, servo::reg::kMode, static_cast<uint8_t>(servo::Mode::Position));
  const BusStatus lock = bus_.write_u8(id, servo::reg::kLock, 1);
  if (st != BusStatus::Ok) return st;
  if (lock != BusStatus::Ok) return lock;
  st = bus_.read_u8(id, servo::reg::kMode, mode);
  if (st != BusStatus::Ok) return st;
  return mode == static_cast<uint8_t>(servo::Mode::Position) ? BusStatus::Ok
                                                              : BusStatus::VerifyFailed;
}

void Board::update_unsaved() {
  unsaved_ = !stored_valid_ || table_digest(table_) != stored_digest_;
}

// ---- host link ----------------------------------------------------------------------

void Board::on_host_bytes(const uint8_t* data, size_t len) {
  if (data == nullptr) return;
  if (!started_) start();
  for (size_t i = 0; i < len; ++i) {
    switch (decoder_.push(data[i])) {
      case proto::FrameDecoder::Result::kMessage:
        ++stats_.frames_ok;
        handle(decoder_.header(), decoder_.message());
        break;
      case proto::FrameDecoder::Result::kRejected:
        ++stats_.frames_rejected;
        on_rejected(decoder_.rejection());
        break;
      case proto::FrameDecoder::Result::kNone:
        break;
    }
  }
}

void Board::on_rejected(const proto::Rejection& r) {
  send(proto::error_reply(r));
  // HELLO and INFO are frozen across protocol versions: a host speaking another version
  // still learns who this board is, so it can name what it refuses.
  if (r.code == ErrorCode::kBadVersion && r.has_header &&
      r.header.msg_id == static_cast<uint8_t>(proto::MsgId::kHello)) {
    host_mismatch_ = true;
    send_info();
  }
}

void Board::handle(const proto::Header& h, const proto::Message& m) {
  if (lift_role() && handle_lift(h, m)) return;
  switch (m.id) {
    case proto::MsgId::kHello:
      on_hello(h, m.body.hello);
      return;
    case proto::MsgId::kPing: {
      proto::Pong& p = out_.body.pong;
      p.ref_seq = h.seq;
      p.token = m.body.ping.token;
      p.board_time_us = clock_.now_us();
      p.tick = tick_;
      p.boot_id = boot_id_;  // lets the host see a reset from any PING, not only HELLO
      send(p);
      return;
    }
    case proto::MsgId::kJointTargets:
      on_joint_targets(h, m.body.joint_targets);
      return;
    case proto::MsgId::kSetTorque:
      on_set_torque(h, m.body.set_torque);
      return;
    case proto::MsgId::kEstop:
      on_estop(h);
      return;
    case proto::MsgId::kClearFault:
      on_clear_fault(h, m.body.clear_fault);
      return;
    case proto::MsgId::kSetTelemetry:
      on_set_telemetry(h, m.body.set_telemetry);
      return;
    case proto::MsgId::kGetJointConfig:
      on_get_joint_config(h, m.body.get_joint_config);
      return;
    case proto::MsgId::kJointConfig:
      on_joint_config(h, m.body.joint_config);
      return;
    case proto::MsgId::kSaveConfig:
      on_save_config(h);
      return;
    case proto::MsgId::kRestoreDefaults:
      on_restore_defaults(h);
      return;
    case proto::MsgId::kMotorDrive:
      on_motor_drive(h, m.body.motor_drive);
      return;
    default:
      // Lift messages (homing is later work) and anything else a board does not serve.
      send_error(h, ErrorCode::kNotSupported);
      return;
  }
}

void Board::on_hello(const proto::Header&, const proto::Hello& m) {
  host_mismatch_ = m.schema_hash != proto::kSchemaHash ||
                   m.protocol_version != proto::kProtocolVersion;
  send_info();
  send_standing_notes();
}

void Board::send_info() {
  proto::Info& info = out_.body.info;
  memset(&info, 0, sizeof info);
  info.protocol_version = proto::kProtocolVersion;
  info.schema_hash = proto::kSchemaHash;
  copy_text(info.firmware_version, sizeof info.firmware_version, AHA_FIRMWARE_VERSION);
  info.role = role_;
  copy_text(info.board_name, sizeof info.board_name, name_);
  info.boot_id = boot_id_;
  info.tick_period_us = period_us_;
  info.servo_count = n_servos_;
  info.joints_count = table_.count;
  for (uint8_t j = 0; j < table_.count; ++j) {
    copy_text(info.joints[j].name, sizeof info.joints[j].name, table_.joints[j].name);
    info.joints[j].kind = proto::JointKind::kRevolute;
    info.joints[j].motor_count = table_.joints[j].cfg.motors_count;
  }
  if (lift_role()) {
    info.joints_count = n_axes_;
    for (uint8_t a = 0; a < n_axes_; ++a) {
      copy_text(info.joints[a].name, sizeof info.joints[a].name,
                a == 0 ? "lift_left" : "lift_right");
      info.joints[a].kind = proto::JointKind::kPrismatic;
      info.joints[a].motor_count = 1;  // one stepper
    }
  }
  send(info);
}

void Board::send_config_note() {
  Text t;
  LogLevel level = LogLevel::kInfo;
  switch (config_source_) {
    case ConfigSource::kStored:
      t.s("config: record ").u(load_report_.sequence).s(" from slot ").u(load_report_.slot);
      break;
    case ConfigSource::kDefaultsNoRecord:
      t.s("config: nothing stored, role defaults in use");
      break;
    case ConfigSource::kDefaultsFallback:
      level = LogLevel::kWarning;
      t.s("config: no usable record, role defaults in use");
      break;
    case ConfigSource::kDefaultsRestored:
      t.s("config: role defaults restored (not saved)");
      break;
  }
  if (config_source_ != ConfigSource::kDefaultsRestored) {
    t.s(" (slot 0 ").s(record_status_name(load_report_.slot_status[0])).s(", slot 1 ")
        .s(record_status_name(load_report_.slot_status[1])).s(")");
  }
  log(level, t);
}

void Board::send_standing_notes() {
  // What a host connecting late would otherwise have missed.
  send_config_note();
  for (uint8_t k = 0; k < n_servos_; ++k) {
    const ServoRun& s = servos_[k];
    if (s.present) continue;
    Text t;
    t.s("servo ").u(s.id).s(" (").s(table_.joints[s.joint].name).s(") missing: ")
        .s(servo::bus_status_name(static_cast<BusStatus>(s.probe_status)));
    log(LogLevel::kWarning, t);
  }
  if (estop_) {
    Text t;
    t.s("e-stop latched: CLEAR_FAULT to release");
    log(LogLevel::kWarning, t);
  }
}

bool Board::resolve_mask(uint8_t mask, uint8_t& joints) const {
  const uint8_t all = table_.count >= 8 ? uint8_t{0xFF}
                                        : static_cast<uint8_t>((1u << table_.count) - 1u);
  if (mask == 0xFF) {
    joints = all;
    return true;
  }
  if ((mask & static_cast<uint8_t>(~all)) != 0) return false;
  joints = mask;
  return true;
}

void Board::on_joint_targets(const proto::Header& h, const proto::JointTargets& m) {
  constexpr uint8_t kFieldJoint = 1;  // targets.joint
  // Check every target first: a frame is applied whole or not at all.
  for (uint8_t i = 0; i < m.targets_count; ++i) {
    const uint8_t j = m.targets[i].joint;
    if (j >= table_.count) return send_error(h, ErrorCode::kBadJoint, kFieldJoint, i);
    if ((jr_[j].fault & jf::kEstop) != 0 || estop_) {
      return send_error(h, ErrorCode::kEstopActive, kFieldJoint, i);
    }
    if ((jr_[j].fault & kBlockingFaults) != 0) {
      return send_error(h, ErrorCode::kFaultActive, kFieldJoint, i);
    }
    if (ctl_[j].state() == control::JointState::Disabled) {
      return send_error(h, ErrorCode::kTorqueOff, kFieldJoint, i);
    }
  }
  const uint32_t now = clock_.now_us();
  for (uint8_t i = 0; i < m.targets_count; ++i) {
    const uint8_t j = m.targets[i].joint;
    const proto::JointConfig& c = table_.joints[j].cfg;
    // Limits are enforced here whatever the host sends: clamped and flagged (joint
    // status "limited"), so a teleoperation stream pushing at a stop keeps working.
    const float q = clampf(m.targets[i].q_r, c.q_min, c.q_max);
    const control::JointConfig& k = ctl_[j].config();
    const float q_servo = clampf(q * c.ratio, k.q_min, k.q_max);
    (void)ctl_[j].set_target(q_servo);  // finite, enabled, within limits: cannot fail
    JointRun& r = jr_[j];
    r.limited = q != m.targets[i].q_r;
    note_target(r, m.kind, now);
  }
  end_targets_frame(m.kind, now);
}

void Board::note_target(JointRun& r, proto::TargetKind kind, uint32_t now) {
  switch (kind) {
    case proto::TargetKind::kStream:
      r.streaming = watchdog_us_ != 0;
      break;
    case proto::TargetKind::kOneShot:
      // Runs to its end whatever follows, and ends a stream this joint was in.
      r.streaming = false;
      break;
    case proto::TargetKind::kAuto:
      // A host that does not say: a target that follows another within the watchdog
      // time belongs to a stream, a lone one is a one-shot.
      r.streaming =
          watchdog_us_ != 0 && r.seen_target && now - r.last_target_us <= watchdog_us_;
      break;
  }
  r.seen_target = true;
  r.last_target_us = now;
  if (r.streaming) stream_armed_ = true;
}

void Board::end_targets_frame(proto::TargetKind kind, uint32_t now) {
  // A one-shot frame is never watched, so it must not keep another joint's stream alive.
  if (kind != proto::TargetKind::kOneShot) last_stream_us_ = now;
  watchdog_tripped_ = false;
}

void Board::on_set_torque(const proto::Header& h, const proto::SetTorque& m) {
  uint8_t joints = 0;
  if (!resolve_mask(m.joint_mask, joints)) return send_error(h, ErrorCode::kBadJoint, 0);
  if (!m.enable) {
    for (uint8_t j = 0; j < table_.count; ++j) {
      if ((joints & (1u << j)) == 0) continue;
      ctl_[j].disable();
      jr_[j].streaming = false;
      jr_[j].driving = false;
      torque_off_joint(j);
    }
    return send_ack(h);
  }
  for (uint8_t j = 0; j < table_.count; ++j) {
    if ((joints & (1u << j)) == 0) continue;
    if ((jr_[j].fault & jf::kEstop) != 0 || estop_) return send_error(h, ErrorCode::kEstopActive, 0);
    if ((jr_[j].fault & jf::kMountSign) != 0) return send_error(h, ErrorCode::kMountSign, 0);
    if ((jr_[j].fault & kBlockingFaults) != 0) return send_error(h, ErrorCode::kFaultActive, 0);
  }
  uint8_t done = 0;
  for (uint8_t j = 0; j < table_.count; ++j) {
    if ((joints & (1u << j)) == 0 || ctl_[j].state() != control::JointState::Disabled) continue;
    if (!enable_joint(j)) {
      // All or nothing: the joints switched on by this command go off again.
      for (uint8_t k = 0; k < table_.count; ++k) {
        if ((done & (1u << k)) != 0) torque_off_joint(k);
      }
      torque_off_joint(j);
      raise_fault(j, jf::kServoTimeout, "torque on not confirmed", 0);
      return send_error(h, ErrorCode::kFaultActive, 0);
    }
    done = static_cast<uint8_t>(done | (1u << j));
  }
  for (uint8_t j = 0; j < table_.count; ++j) {
    if ((done & (1u << j)) == 0) continue;
    ctl_[j].enable();  // holds at the measured position from the next valid tick
    jr_[j].driving = false;
    jr_[j].sign_ref_valid = false;  // the check starts from where the joint is now
    jr_[j].streaming = false;
    jr_[j].seen_target = false;
    jr_[j].limited = false;
  }
  send_ack(h);
}

bool Board::enable_joint(uint8_t j) {
  const uint32_t t0 = bus_begin();
  bool ok = true;
  const uint8_t first = jr_[j].first_servo;
  uint8_t k = 0;
  for (; k < joint_servo_count(j) && ok; ++k) {
    ServoRun& s = servos_[first + k];
    if (!s.present) {
      ok = false;
      break;
    }
    if (s.mode == JointMode::kPwmPid) {
      // Duty 0 (direction bit clear) before torque: nothing moves until the PID runs.
      ok = bus_.write_u16(s.id, servo::reg::kGoalPwm, 0) == BusStatus::Ok;
    } else {
      // The servo's own loop starts from where it is, not from a stale goal.
      uint16_t present = 0;
      ok = bus_.read_u16(s.id, servo::reg::kPresentPosition, present) == BusStatus::Ok &&
           present <= 4095u &&
           bus_.write_u16(s.id, servo::reg::kGoalPosition, present) == BusStatus::Ok;
    }
    ok = ok && bus_.set_torque(s.id, true) == BusStatus::Ok;
  }
  bus_end(t0);
  return ok;
}

void Board::torque_off_joint(uint8_t j) {
  const uint32_t t0 = bus_begin();
  const uint8_t first = jr_[j].first_servo;
  uint8_t unconfirmed = 0;
  for (uint8_t k = 0; k < joint_servo_count(j); ++k) {
    ServoRun& s = servos_[first + k];
    if (!s.present) continue;
    bool ok = true;
    if (s.mode == JointMode::kPwmPid) {
      ok = bus_.write_u16(s.id, servo::reg::kGoalPwm, 0) == BusStatus::Ok;
    }
    ok = bus_.set_torque(s.id, false) == BusStatus::Ok && ok;
    if (!ok) {
      // PWM 0 goes out every tick anyway; retry the torque write with the next one.
      s.torque_off_pending = true;
      ++unconfirmed;
    }
  }
  bus_end(t0);
  if (unconfirmed != 0) {
    Text t;
    t.s("joint ").s(table_.joints[j].name).s(": torque off not confirmed by ").u(unconfirmed)
        .s(" servo(s)");
    log(LogLevel::kWarning, t);
  }
}

void Board::on_estop(const proto::Header& h) {
  estop_ = true;
  for (uint8_t j = 0; j < table_.count; ++j) {
    ctl_[j].disable();
    jr_[j].streaming = false;
    jr_[j].driving = false;
    jr_[j].fault = static_cast<uint16_t>(jr_[j].fault | jf::kEstop);
  }
  stream_armed_ = false;
  // Right now, not at the next tick: PWM 0 to every PWM servo, then torque off to all.
  const uint32_t t0 = bus_begin();
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_servos_; ++k) {
    servos_[k].pwm = 0;
    if (servos_[k].present && servos_[k].mode == JointMode::kPwmPid) {
      ids_[n] = servos_[k].id;
      duty_[n] = 0;
      ++n;
    }
  }
  if (n != 0) (void)bus_.sync_write_pwm(ids_, duty_, n);
  (void)bus_.write_u8(servo::kBroadcastId, servo::reg::kTorqueEnable, 0);
  bus_end(t0);
  Text t;
  t.s("e-stop: PWM 0 and torque off on every joint, latched until CLEAR_FAULT");
  log(LogLevel::kError, t);
  send_ack(h);
}

void Board::on_clear_fault(const proto::Header& h, const proto::ClearFault& m) {
  uint8_t joints = 0;
  if (!resolve_mask(m.joint_mask, joints)) return send_error(h, ErrorCode::kBadJoint, 0);
  // A servo that failed its probe is probed again; while one is still missing its
  // joint keeps the fault, and then nothing is cleared.
  for (uint8_t j = 0; j < table_.count; ++j) {
    if ((joints & (1u << j)) == 0) continue;
    for (uint8_t k = 0; k < joint_servo_count(j); ++k) {
      ServoRun& s = servos_[jr_[j].first_servo + k];
      if (!s.present) s.present = probe_servo(s);
      if (!s.present) return send_error(h, ErrorCode::kFaultActive, 0);
    }
  }
  bool estop_left = false;
  for (uint8_t j = 0; j < table_.count; ++j) {
    if ((joints & (1u << j)) != 0) {
      // A wrong mount sign is not cleared by asking: only a JOINT_CONFIG that changes
      // the signs (or a reset) does.
      jr_[j].fault = static_cast<uint16_t>(jr_[j].fault & jf::kMountSign);
      for (uint8_t k = 0; k < joint_servo_count(j); ++k) {
        servos_[jr_[j].first_servo + k].miss_run = 0;
      }
    }
    if ((jr_[j].fault & jf::kEstop) != 0) estop_left = true;
  }
  estop_ = estop_left;
  watchdog_tripped_ = false;
  send_ack(h);
}

void Board::on_set_telemetry(const proto::Header& h, const proto::SetTelemetry& m) {
  telemetry_divider_ = m.divider;
  health_period_ms_ = m.health_period_ms;
  last_health_us_ = clock_.now_us() - static_cast<uint32_t>(m.health_period_ms) * 1000u;
  send_ack(h);
}

void Board::on_get_joint_config(const proto::Header& h, const proto::GetJointConfig& m) {
  if (m.joint >= table_.count) return send_error(h, ErrorCode::kBadJoint, 0);
  send(table_.joints[m.joint].cfg);
}

void Board::on_joint_config(const proto::Header& h, const proto::JointConfig& m) {
  namespace f = jc_field;
  const uint8_t j = m.joint;
  // One past the last joint appends a joint (named "jointN"; RESTORE_DEFAULTS undoes it).
  if (j > table_.count || j >= kMaxJoints) return send_error(h, ErrorCode::kBadJoint, f::kJoint);
  control::JointConfig k;
  const proto::Verdict v = to_control(m, period_us_, k);
  if (!v.ok()) return send_error(h, v.code, v.field, v.index);
  unsigned servos = m.motors_count;
  for (uint8_t o = 0; o < table_.count; ++o) {
    if (o == j) continue;
    const proto::JointConfig& oc = table_.joints[o].cfg;
    servos += oc.motors_count;
    for (uint8_t i = 0; i < m.motors_count; ++i) {
      for (uint8_t q = 0; q < oc.motors_count; ++q) {
        if (oc.motors[q].servo_id == m.motors[i].servo_id) {
          return send_error(h, ErrorCode::kInconsistent, f::kServoId, i);
        }
      }
    }
  }
  if (servos > kMaxBoardServos) return send_error(h, ErrorCode::kOutOfRange, f::kMotors);

  bool rewire = j == table_.count;
  if (!rewire) {
    const proto::JointConfig& cur = table_.joints[j].cfg;
    rewire = cur.mode != m.mode || cur.motors_count != m.motors_count;
    for (uint8_t i = 0; i < m.motors_count && !rewire; ++i) {
      rewire = cur.motors[i].servo_id != m.motors[i].servo_id;
    }
    if (ctl_[j].state() != control::JointState::Disabled) {
      if (rewire) return send_error(h, ErrorCode::kBusy, f::kMotors);
      // The ratio maps every servo angle to a joint angle: geometry, like the mounts.
      if (cur.ratio != m.ratio) return send_error(h, ErrorCode::kBusy, f::kRatio);
    }
  }
  switch (ctl_[j].configure(k)) {
    case control::Status::Ok:
      break;
    case control::Status::Busy:  // mounts, bias signs or offsets while torque is on
      return send_error(h, ErrorCode::kBusy, f::kMotors);
    case control::Status::OutOfRange:  // the target in use lies outside the new limits
      return send_error(h, ErrorCode::kOutOfRange, f::kQMin);
    default:
      return send_error(h, ErrorCode::kInconsistent);
  }
  JointEntry& e = table_.joints[j];
  if (j == table_.count) {
    fallback_name(j, e.name);
    table_.count = static_cast<uint8_t>(table_.count + 1);
    memset(&jr_[j], 0, sizeof jr_[j]);
  } else {
    bool signs_changed = rewire;
    for (uint8_t i = 0; i < m.motors_count && !signs_changed; ++i) {
      signs_changed = e.cfg.motors[i].mount != m.motors[i].mount;
    }
    if (signs_changed) jr_[j].fault = static_cast<uint16_t>(jr_[j].fault & ~jf::kMountSign);
    if (jr_[j].driving) {
      stop_drive(j, "joint reconfigured");
      // At once and by the old wiring: a servo the new table drops is never written
      // again, so a pending torque-off would not reach it.
      torque_off_joint(j);
    }
    jr_[j].sign_ref_valid = false;
  }
  e.cfg = m;
  if (rewire) rebuild_servos(false);
  update_unsaved();
  send_ack(h);
}

void Board::on_save_config(const proto::Header& h) {
  if (!store_.save(table_, role_)) {
    Text t;
    t.s("config: save failed, the previous record is kept");
    log(LogLevel::kError, t);
    return send_error(h, ErrorCode::kStorageFailed);
  }
  stored_digest_ = table_digest(table_);
  stored_valid_ = true;
  config_defaulted_ = false;  // a good record is stored now
  update_unsaved();
  send_ack(h);
}

void Board::on_restore_defaults(const proto::Header& h) {
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (ctl_[j].state() != control::JointState::Disabled) return send_error(h, ErrorCode::kBusy);
  }
  default_table(role_, table_);
  apply_table(false);
  if (estop_) {
    for (uint8_t j = 0; j < table_.count; ++j) {
      jr_[j].fault = static_cast<uint16_t>(jr_[j].fault | jf::kEstop);
    }
  }
  config_source_ = ConfigSource::kDefaultsRestored;
  update_unsaved();
  send_ack(h);
}

void Board::send_ack(const proto::Header& h) {
  proto::Ack& a = out_.body.ack;
  a.ref_seq = h.seq;
  a.ref_id = h.msg_id;
  send(a);
}

void Board::send_error(const proto::Header& h, ErrorCode code, uint8_t field, uint8_t index) {
  ++stats_.commands_refused;
  proto::Error& e = out_.body.error;
  e.ref_seq = h.seq;
  e.ref_id = h.msg_id;
  e.code = code;
  e.field = field;
  e.index = index;
  send(e);
}

template <class M>
void Board::send(const M& msg) {
  const size_t n = proto::encode_frame(msg, tx_seq_, tx_, sizeof tx_);
  if (n == 0) {
    ++stats_.frames_dropped;  // cannot happen for messages built here; counted anyway
    return;
  }
  tx_seq_ = static_cast<uint16_t>(tx_seq_ + 1u);
  if (host_.write(tx_, n)) {
    ++stats_.frames_sent;
  } else {
    ++stats_.frames_dropped;
  }
}

void Board::log(LogLevel level, const Text& text) {
  proto::Log& l = out_.body.log;
  l.level = level;
  l.tick = tick_;
  copy_text(l.text, sizeof l.text, text.c_str());
  send(l);
}

// ---- joints -------------------------------------------------------------------------

bool Board::estop_latched() const { return estop_; }

uint16_t Board::joint_fault(uint8_t joint) const {
  if (lift_role()) {
    return joint < n_axes_ ? static_cast<uint16_t>(jr_[joint].fault | lift_fault_bits(joint))
                           : uint16_t{0};
  }
  return joint < table_.count ? jr_[joint].fault : uint16_t{0};
}

bool Board::joint_torque(uint8_t joint) const {
  if (lift_role()) return joint < n_axes_;
  return joint < table_.count && ctl_[joint].state() != control::JointState::Disabled;
}

void Board::raise_fault(uint8_t j, uint16_t bits, const char* why, uint8_t servo_id) {
  if (j >= table_.count) return;
  JointRun& r = jr_[j];
  const uint16_t fresh = static_cast<uint16_t>(bits & ~r.fault);
  if (fresh == 0) return;
  r.fault = static_cast<uint16_t>(r.fault | bits);
  ++stats_.faults_raised;
  if ((bits & kBlockingFaults) != 0) {
    ctl_[j].disable();
    r.streaming = false;
    if ((bits & kDriveBlockingFaults) != 0) r.driving = false;
    if (!r.driving) torque_off_next_tick(j);
  }
  Text t;
  t.s("joint ").s(table_.joints[j].name).s(" fault ").hex(r.fault, 4).s(": ").s(why);
  if (servo_id != 0) t.s(" (servo ").u(servo_id).s(")");
  t.s(r.driving ? "; closed loop refused, the drive goes on" : "; PWM 0, torque off");
  log(LogLevel::kError, t);
}

void Board::torque_off_next_tick(uint8_t j) {
  for (uint8_t k = 0; k < joint_servo_count(j); ++k) {
    servos_[jr_[j].first_servo + k].torque_off_pending = true;
  }
}

void Board::stop_on_trapezoid(uint8_t j) {
  control::JointController& c = ctl_[j];
  if (c.state() == control::JointState::Enabling) {
    // Not moving yet: forget the pending target, hold where it is when it starts.
    c.disable();
    c.enable();
    return;
  }
  const control::Trapezoid& tr = c.trajectory();
  const float v = tr.velocity();
  const float stop = tr.position() + v * fabsf(v) / (2.0f * tr.a_max());
  (void)c.set_target(clampf(stop, c.config().q_min, c.config().q_max));
}

// ---- tick -----------------------------------------------------------------------------

uint32_t Board::bus_begin() { return clock_.now_us(); }

void Board::bus_end(uint32_t t0) {
  const uint32_t dt = clock_.now_us() - t0;
  if (in_tick_) {
    tick_bus_us_ += dt;
    tick_wire_us_ += bus_.last_cost().wire_us;
  } else {
    stats_.command_bus_us += dt;
  }
}

void Board::tick(uint32_t now_us) {
  if (!started_) start();
  in_tick_ = true;
  const uint32_t t0 = clock_.now_us();
  if (ticked_ && now_us - last_tick_us_ > period_us_ + period_us_ / 2u) ++stats_.late_ticks;
  ticked_ = true;
  last_tick_us_ = now_us;
  tick_bus_us_ = 0;
  tick_wire_us_ = 0;

  check_watchdog(now_us);
  run_lift();
  read_positions();
  run_joints();
  write_outputs();
  read_health();
  send_telemetry(now_us);
  send_health(now_us);
  ++tick_;
  in_tick_ = false;

  const uint32_t dt = clock_.now_us() - t0;
  BoardStats& s = stats_;
  ++s.ticks;
  s.last_tick_us = dt;
  s.last_bus_us = tick_bus_us_;
  s.last_wire_us = tick_wire_us_;
  if (dt > s.max_tick_us) s.max_tick_us = dt;
  if (tick_bus_us_ > s.max_bus_us) s.max_bus_us = tick_bus_us_;
  s.sum_tick_us += dt;
  s.sum_bus_us += tick_bus_us_;
  if (dt > period_us_) {
    ++s.overruns;
    // At most one line a second, so an overloaded board does not flood the link.
    if (!overrun_logged_ || now_us - last_overrun_log_us_ >= 1000000u) {
      overrun_logged_ = true;
      last_overrun_log_us_ = now_us;
      Text t;
      t.s("tick overrun: ").u(dt).s(" us (bus ").u(tick_bus_us_).s(" us) > period ")
          .u(period_us_).s(" us; ").u(s.overruns).s(" so far");
      log(LogLevel::kWarning, t);
    }
  }
}

void Board::check_watchdog(uint32_t now_us) {
  if (watchdog_us_ == 0 || !stream_armed_) return;
  if (static_cast<int32_t>(now_us - last_stream_us_) <= static_cast<int32_t>(watchdog_us_)) return;
  stream_armed_ = false;
  uint8_t stopped = 0;
  for (uint8_t j = 0; j < joint_count(); ++j) {
    JointRun& r = jr_[j];
    if (!r.streaming) continue;
    r.streaming = false;
    if (lift_role()) {
      // Whatever the action: a stepper rail brakes and holds (it must not drop).
      axes_[j].hold();
      r.fault = static_cast<uint16_t>(r.fault | jf::kCommandTimeout);
      ++stopped;
      continue;
    }
    if (ctl_[j].state() == control::JointState::Disabled) continue;
    if (watchdog_action_ == WatchdogAction::kHold) {
      stop_on_trapezoid(j);
    } else {
      ctl_[j].disable();
      torque_off_next_tick(j);
    }
    r.fault = static_cast<uint16_t>(r.fault | jf::kCommandTimeout);
    ++stopped;
  }
  if (stopped == 0) return;
  watchdog_tripped_ = true;
  ++stats_.watchdog_trips;
  Text t;
  t.s("command watchdog: no targets for ").u((now_us - last_stream_us_) / 1000u).s(" ms; ")
      .u(stopped).s(watchdog_action_ == WatchdogAction::kHold || lift_role()
                        ? " joint(s) stop and hold"
                                                               : " joint(s) torque off");
  log(LogLevel::kWarning, t);
}

void Board::read_positions() {
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_servos_; ++k) {
    ServoRun& s = servos_[k];
    s.raw = -1;
    s.valid = false;
    if (!s.present) continue;
    ids_[n] = s.id;
    map_[n] = k;
    ++n;
  }
  bus_error_ = false;
  if (n == 0) return;
  const uint32_t t0 = bus_begin();
  const BusStatus st = bus_.sync_read_positions(ids_, n, pos_, results_);
  bus_end(t0);
  if (st != BusStatus::Ok) {
    bus_error_ = true;
    ++stats_.sync_read_failures;
  }
  for (uint8_t m = 0; m < n; ++m) {
    ServoRun& s = servos_[map_[m]];
    const servo::ReadResult& r = results_[m];
    s.error_bits = r.error_bits;
    // Only a reply that parsed, carried no invalidating error and holds an encoder
    // count can reach the joint sensor.
    if (r.valid() && pos_[m] >= 0 && pos_[m] <= 4095) {
      if (s.miss_run >= fault_ticks_) {
        Text t;
        t.s("servo ").u(s.id).s(" answering again");
        log(LogLevel::kInfo, t);
      }
      s.raw = pos_[m];
      s.valid = true;
      s.miss_run = 0;
    } else {
      if (s.miss_run < 0xFF) ++s.miss_run;
      if (s.miss_run == fault_ticks_) {
        Text t;
        t.s("servo ").u(s.id).s(" (").s(table_.joints[s.joint].name).s(") dropped from the measurement: ")
            .s(servo::bus_status_name(r.status));
        log(LogLevel::kWarning, t);
      }
    }
  }
}

void Board::run_joints() {
  // Error bits first, so a servo that reports one is not driven in this very tick.
  for (uint8_t k = 0; k < n_servos_; ++k) {
    const ServoRun& s = servos_[k];
    const uint8_t bits = static_cast<uint8_t>(s.error_bits & kFaultErrorBits);
    if (!s.present || bits == 0) continue;
    uint16_t f = jf::kServoError;
    if ((bits & servo::err::kOverheat) != 0) f = static_cast<uint16_t>(f | jf::kOverheat);
    if ((bits & (servo::err::kOverload | servo::err::kOvercurrent)) != 0) {
      f = static_cast<uint16_t>(f | jf::kOverload);
    }
    Text why;
    why.s("servo error bits ").hex(bits, 2);
    raise_fault(s.joint, f, why.c_str(), s.id);
  }
  for (uint8_t j = 0; j < table_.count; ++j) {
    int32_t raw[control::kMaxMotors] = {-1, -1, -1, -1};
    const uint8_t n = joint_servo_count(j);
    for (uint8_t i = 0; i < n && i < control::kMaxMotors; ++i) {
      raw[i] = servos_[jr_[j].first_servo + i].raw;
    }
    const control::JointTelemetry& t = ctl_[j].step(raw, n);
    if (!t.valid && t.invalid_run >= fault_ticks_) {
      const bool spread = (t.meas_flags & control::kMeasSpread) != 0;
      raise_fault(j, spread ? jf::kEncoderDisagree : jf::kServoTimeout,
                  spread ? "coupled encoders disagree" : "no valid position reading", 0);
    }
    check_mount_signs(j);
    if (jr_[j].driving) run_drive(j, last_tick_us_, t);
  }
}

void Board::check_mount_signs(uint8_t j) {
  JointRun& r = jr_[j];
  const uint8_t n = joint_servo_count(j);
  const bool powered = r.driving || ctl_[j].state() != control::JointState::Disabled;
  if (!powered || n < 2) {
    r.sign_ref_valid = false;
    return;
  }
  for (uint8_t i = 0; i < n; ++i) {
    if (!servos_[r.first_servo + i].valid) return;  // judged only on a full set of readings
  }
  const proto::JointConfig& cfg = table_.joints[j].cfg;
  if (!r.sign_ref_valid) {
    for (uint8_t i = 0; i < n; ++i) r.sign_ref[i] = static_cast<int16_t>(servos_[r.first_servo + i].raw);
    r.sign_ref_valid = true;
    return;
  }
  int32_t lo = 0;
  int32_t hi = 0;
  for (uint8_t i = 0; i < n; ++i) {
    const int32_t moved =
        static_cast<int32_t>(cfg.motors[i].mount) *
        control::JointSensor::wrap_counts(servos_[r.first_servo + i].raw - r.sign_ref[i]);
    if (moved < lo) lo = moved;
    if (moved > hi) hi = moved;
  }
  if (hi > kSignCheckCounts && lo < -kSignCheckCounts && (r.fault & jf::kMountSign) == 0) {
    Text why;
    why.s("motors turned the joint opposite ways (").i(lo).s(" and +").i(hi)
        .s(" counts): a mount sign is wrong; send the right signs");
    raise_fault(j, jf::kMountSign, why.c_str(), 0);
  }
}

void Board::run_drive(uint8_t j, uint32_t now_us, const control::JointTelemetry& t) {
  JointRun& r = jr_[j];
  if (estop_) return stop_drive(j, "e-stop");
  if (static_cast<int32_t>(now_us - r.drive_until_us) >= 0) return stop_drive(j, "time is up");
  const proto::JointConfig& cfg = table_.joints[j].cfg;
  for (uint8_t i = 0; i < joint_servo_count(j); ++i) {
    const ServoRun& s = servos_[r.first_servo + i];
    // Never drive blind: one missed reading ends the drive.
    if (!s.valid) return stop_drive(j, "a servo reading is missing");
    const int32_t moved = control::JointSensor::wrap_counts(s.raw - r.drive_start[i]);
    if (moved > static_cast<int32_t>(proto::kDriveMaxTravel) ||
        moved < -static_cast<int32_t>(proto::kDriveMaxTravel)) {
      return stop_drive(j, "a motor turned farther than the drive allows");
    }
  }
  if (t.valid) {
    const float q = t.q / cfg.ratio;
    if (q < cfg.q_min || q > cfg.q_max) return stop_drive(j, "the joint left q_min..q_max");
  }
}

void Board::stop_drive(uint8_t j, const char* why) {
  JointRun& r = jr_[j];
  if (!r.driving) return;
  r.driving = false;
  torque_off_next_tick(j);
  Text t;
  t.s("joint ").s(table_.joints[j].name).s(": drive stopped, PWM 0 and torque off: ").s(why);
  log(LogLevel::kInfo, t);
}

void Board::on_motor_drive(const proto::Header& h, const proto::MotorDrive& m) {
  namespace f = md_field;
  if (lift_role()) return send_error(h, ErrorCode::kNotSupported);
  const uint8_t j = m.joint;
  if (j >= table_.count) return send_error(h, ErrorCode::kBadJoint, f::kJoint);
  const proto::JointConfig& cfg = table_.joints[j].cfg;
  JointRun& r = jr_[j];
  if (cfg.mode != JointMode::kPwmPid) return send_error(h, ErrorCode::kNotSupported, f::kJoint);
  if (estop_ || (r.fault & jf::kEstop) != 0) return send_error(h, ErrorCode::kEstopActive);
  if ((r.fault & kDriveBlockingFaults) != 0) return send_error(h, ErrorCode::kFaultActive);
  if (ctl_[j].state() != control::JointState::Disabled) return send_error(h, ErrorCode::kTorqueOn);
  const uint8_t n = joint_servo_count(j);
  if (m.pwm_count != n) return send_error(h, ErrorCode::kInconsistent, f::kPwm);
  bool any = false;
  for (uint8_t i = 0; i < n; ++i) {
    const int16_t p = m.pwm[i].pwm;
    if (p > cfg.u_max || p < -cfg.u_max) return send_error(h, ErrorCode::kOutOfRange, f::kPwmPwm, i);
    any = any || p != 0;
  }
  if (m.duration_ms == 0 || !any) {
    stop_drive(j, "host asked");
    return send_ack(h);
  }
  if (!r.driving) {
    for (uint8_t i = 0; i < n; ++i) {
      const ServoRun& s = servos_[r.first_servo + i];
      // No reading to watch it by: before the first tick, or a servo that just missed one.
      if (!s.valid) return send_error(h, ErrorCode::kBusy);
      r.drive_start[i] = static_cast<int16_t>(s.raw);
    }
    if (!enable_joint(j)) {
      torque_off_joint(j);
      raise_fault(j, jf::kServoTimeout, "torque on not confirmed", 0);
      return send_error(h, ErrorCode::kFaultActive);
    }
    r.driving = true;
    r.sign_ref_valid = false;
  }
  for (uint8_t i = 0; i < n; ++i) r.drive_pwm[i] = m.pwm[i].pwm;
  r.drive_until_us = clock_.now_us() + static_cast<uint32_t>(m.duration_ms) * 1000u;
  send_ack(h);
}

void Board::write_outputs() {
  const uint32_t t0 = bus_begin();
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_servos_; ++k) {
    ServoRun& s = servos_[k];
    s.pwm = 0;
    if (!s.present || s.mode != JointMode::kPwmPid) continue;
    const control::JointController& c = ctl_[s.joint];
    if (!estop_ && jr_[s.joint].driving) {
      s.pwm = jr_[s.joint].drive_pwm[s.motor];
    } else if (!estop_ && c.state() == control::JointState::Enabled) {
      int16_t duty = 0;
      if (control::pwm_decode(c.telemetry().pwm_reg[s.motor], &duty) == control::Status::Ok) {
        s.pwm = duty;
      }
    }
    ids_[n] = s.id;
    duty_[n] = s.pwm;
    ++n;
  }
  // Every PWM servo gets its duty every tick, disabled ones 0.
  if (n != 0) (void)bus_.sync_write_pwm(ids_, duty_, n);

  n = 0;
  for (uint8_t k = 0; k < n_servos_; ++k) {
    const ServoRun& s = servos_[k];
    if (!s.present || s.mode != JointMode::kServoPosition || estop_) continue;
    const control::JointController& c = ctl_[s.joint];
    const control::JointTelemetry& t = c.telemetry();
    if (c.state() != control::JointState::Enabled || !t.valid) continue;
    const control::JointConfig& cfg = c.config();
    const float counts = static_cast<float>(cfg.offset_counts[s.motor]) +
                         static_cast<float>(cfg.mount[s.motor]) * t.q_s * kCountsPerRad;
    const uint16_t goal = wrap_counts(counts);
    ids_[n] = s.id;
    block_[2 * n] = static_cast<uint8_t>(goal & 0xFFu);
    block_[2 * n + 1] = static_cast<uint8_t>(goal >> 8);
    ++n;
  }
  if (n != 0) (void)bus_.sync_write(servo::reg::kGoalPosition, 2, ids_, n, block_);

  if (estop_ && !lift_role()) {
    // Repeated while latched: one broadcast packet, in case a servo missed the first.
    (void)bus_.write_u8(servo::kBroadcastId, servo::reg::kTorqueEnable, 0);
    for (uint8_t k = 0; k < n_servos_; ++k) servos_[k].torque_off_pending = false;
  } else {
    n = 0;
    for (uint8_t k = 0; k < n_servos_; ++k) {
      ServoRun& s = servos_[k];
      if (!s.torque_off_pending) continue;
      s.torque_off_pending = false;
      if (!s.present) continue;
      ids_[n] = s.id;
      block_[n] = 0;
      ++n;
    }
    if (n != 0) (void)bus_.sync_write(servo::reg::kTorqueEnable, 1, ids_, n, block_);
  }
  bus_end(t0);
}

void Board::read_health() {
  if (health_period_ms_ == 0 || n_servos_ == 0) return;
  // One servo per tick, round robin, skipping any that missed this tick's read (a
  // unicast read of a silent servo would cost its retries in timeouts).
  for (uint8_t tries = 0; tries < n_servos_; ++tries) {
    ServoRun& s = servos_[health_next_ % n_servos_];
    health_next_ = static_cast<uint8_t>((health_next_ + 1u) % n_servos_);
    if (!s.present || !s.valid) continue;
    servo::Health hl;
    const uint32_t t0 = bus_begin();
    const BusStatus st = bus_.read_health(s.id, hl);
    bus_end(t0);
    if (st == BusStatus::Ok) {
      s.health = hl;
      s.health_valid = true;
    }
    return;
  }
}

uint16_t Board::status_bits() const {
  uint16_t b = 0;
  if (estop_) b |= bs::kEstop;
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (jr_[j].fault != 0) b |= bs::kFault;
    if (ctl_[j].state() != control::JointState::Disabled || jr_[j].driving) b |= bs::kTorque;
  }
  for (uint8_t a = 0; a < n_axes_; ++a) {
    if (joint_fault(a) != 0) b |= bs::kFault;
    if (axes_[a].state() == lift::AxisState::Homing) b |= bs::kHoming;
    b |= bs::kTorque;  // the drivers stay energised
  }
  if (watchdog_tripped_) b |= bs::kCommandTimeout;
  if (unsaved_) b |= bs::kConfigUnsaved;
  if (config_defaulted_) b |= bs::kConfigDefaulted;
  if (host_mismatch_) b |= bs::kHostMismatch;
  if (bus_error_) b |= bs::kServoBusError;
  return b;
}

void Board::send_telemetry(uint32_t now_us) {
  if (telemetry_divider_ == 0 || tick_ % telemetry_divider_ != 0) return;
  proto::Telemetry& m = out_.body.telemetry;
  m.tick = tick_;
  m.time_us = now_us;
  m.status = status_bits();
  m.joints_count = table_.count;
  if (lift_role()) fill_lift_telemetry(m);
  for (uint8_t j = 0; j < table_.count; ++j) {
    const control::JointController& c = ctl_[j];
    const control::JointTelemetry& t = c.telemetry();
    const proto::JointConfig& cfg = table_.joints[j].cfg;
    const float r = cfg.ratio;
    const bool on = c.state() != control::JointState::Disabled;
    const bool running = c.state() == control::JointState::Enabled;
    const bool pwm = cfg.mode == JointMode::kPwmPid;
    proto::JointTelemetry& o = m.joints[j];
    o.q = tele_pos(t.q / r);
    // Without torque there is no command: report the measurement as setpoint.
    o.q_s = tele_pos((running ? t.q_s : t.q) / r);
    o.v_s = tele_vel(running ? t.v_s / r : 0.0f);
    o.q_r = tele_pos((running ? t.q_target : t.q) / r);
    o.u_o = running && pwm ? clampf(t.u_o, -1.0e6f, 1.0e6f) : 0.0f;
    uint8_t st = js::kHomed;  // absolute encoders
    if (on) st |= js::kTorqueOn;
    if (jr_[j].driving) st |= js::kDriving;
    if (running && !c.trajectory().done()) st |= js::kMoving;
    if (running && t.valid && fabsf(t.q_target - t.q) <= kAtTargetRad) st |= js::kAtTarget;
    if (on && jr_[j].limited) st |= js::kLimited;
    if (running && pwm) {
      bool sat = t.saturated;
      for (uint8_t i = 0; i < t.n_motors && i < control::kMaxMotors; ++i) {
        if (fabsf(t.u[i]) >= c.config().u_max) sat = true;
      }
      if (sat) st |= js::kSaturated;
    }
    o.status = st;
    o.fault = jr_[j].fault;
  }
  m.motors_count = n_servos_;
  m.positions_count = n_servos_;
  for (uint8_t k = 0; k < n_servos_; ++k) {
    m.motors[k].pwm = servos_[k].pwm;
    m.positions[k].raw = static_cast<int16_t>(servos_[k].raw);
  }
  // This tick is still running: the times are the previous tick's.
  m.tick_time_us = saturate16(stats_.last_tick_us);
  m.bus_time_us = saturate16(stats_.last_bus_us);
  m.overruns = stats_.overruns;
  send(m);
}

void Board::send_health(uint32_t now_us) {
  if (health_period_ms_ == 0) return;
  const uint32_t period = static_cast<uint32_t>(health_period_ms_) * 1000u;
  if (now_us - last_health_us_ < period) return;
  last_health_us_ = now_us;
  proto::ServoHealth& m = out_.body.servo_health;
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_servos_; ++k) {
    const ServoRun& s = servos_[k];
    if (!s.health_valid) continue;
    proto::ServoState& o = m.servos[n++];
    o.servo_id = s.id;
    o.temperature = clampf(static_cast<float>(s.health.temperature_c), -40.0f, 200.0f);
    o.voltage = clampf(static_cast<float>(s.health.voltage_dv) * 0.1f, 0.0f, 30.0f);
    const int16_t load = s.health.load;
    o.load = load > 1000 ? int16_t{1000} : (load < -1000 ? int16_t{-1000} : load);
    o.error = s.error_bits;
    const servo::ServoCounters* c = bus_.counters(s.id);
    uint32_t errors = 0;
    if (c != nullptr) {
      errors = c->timeouts + c->truncated + c->checksum_errors + c->length_errors + c->wrong_id;
    }
    o.comm_errors = saturate16(errors);
  }
  m.servos_count = n;
  send(m);
}

// The lift role's messages are sent from board_lift.cpp.
template void Board::send<proto::JointConfig>(const proto::JointConfig&);
template void Board::send<proto::LiftStatus>(const proto::LiftStatus&);

}  // namespace app
}  // namespace aha
