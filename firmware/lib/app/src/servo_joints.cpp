// The servo joints' life cycle, tick and reports; their host commands are in
// servo_commands.cpp.
#include "servo_joints.hpp"

#include <math.h>
#include <string.h>

#include "board_common.hpp"
#include "servo_faults.hpp"

namespace aha {
namespace app {

namespace {

using proto::JointMode;
using proto::LogLevel;

// Servo error bits that fault a joint. An angle-sensor error also voids the reading.
constexpr uint8_t kFaultErrorBits =
    static_cast<uint8_t>(servo::err::kVoltage | servo::err::kAngleSensor |
                         servo::err::kOverheat | servo::err::kOvercurrent |
                         servo::err::kOverload);

// Schema ranges of the TELEMETRY fields: a frame the host would reject is never sent.
float tele_pos(float x) { return clampf(x, -proto::kPositionLimit, proto::kPositionLimit); }
float tele_vel(float x) { return clampf(x, -proto::kVelocityLimit, proto::kVelocityLimit); }

// What RESTORE_DEFAULTS needs to know of a joint's old configuration: its servos and
// their mount signs.
struct Wiring {
  JointMode mode;
  uint8_t count;
  uint8_t ids[proto::kMaxMotorsPerJoint];
  proto::Sign mounts[proto::kMaxMotorsPerJoint];
};

Wiring wiring_of(const proto::JointConfig& c) {
  Wiring w{};
  w.mode = c.mode;
  w.count = c.motors_count;
  for (uint8_t i = 0; i < c.motors_count && i < proto::kMaxMotorsPerJoint; ++i) {
    w.ids[i] = c.motors[i].servo_id;
    w.mounts[i] = c.motors[i].mount;
  }
  return w;
}

// The latched faults a joint keeps across a new configuration: a fault stays while its
// cause may still be there. On the same servos every latch stays (CLEAR_FAULT clears
// them) but the mount-sign lock, which new signs lift; a joint on other servos starts
// clean (the e-stop latch is set again from the board's e-stop).
uint16_t faults_kept(const Wiring& before, const proto::JointConfig& after, uint16_t fault) {
  if (before.mode != after.mode || before.count != after.motors_count) return 0;
  bool signs_changed = false;
  for (uint8_t i = 0; i < before.count; ++i) {
    if (before.ids[i] != after.motors[i].servo_id) return 0;
    signs_changed = signs_changed || before.mounts[i] != after.motors[i].mount;
  }
  return signs_changed ? static_cast<uint16_t>(fault & ~proto::joint_fault::kMountSign) : fault;
}

uint16_t wrap_counts(float counts) {
  int32_t k = static_cast<int32_t>(floorf(counts + 0.5f)) % 4096;
  if (k < 0) k += 4096;
  return static_cast<uint16_t>(k);
}

}  // namespace

ServoJoints::ServoJoints(servo::Transport& link, const servo::BusConfig& bus, Clock& clock,
                         HostLink& host, StreamWatchdog& watchdog, uint32_t period_us,
                         uint8_t fault_ticks)
    : host_(host),
      watchdog_(watchdog),
      clock_(clock),
      period_us_(period_us),
      fault_us_(static_cast<uint32_t>(fault_ticks) * period_us),
      fault_ticks_(fault_ticks),
      health_reads_(false),
      health_every_(ticks_for(kHealthReadIntervalUs, period_us, 1u, 0xFFFFu)),
      health_wait_(0),
      estop_(false),
      faults_raised_(0),
      servos_(link, bus, clock, host, table_, fault_ticks) {
  memset(&table_, 0, sizeof table_);
  memset(fault_, 0, sizeof fault_);
  memset(limited_, 0, sizeof limited_);
  memset(first_, 0, sizeof first_);
  memset(off_track_us_, 0, sizeof off_track_us_);
}

// ---- configuration --------------------------------------------------------------------

void ServoJoints::apply_table(bool probe_all) {
  memset(limited_, 0, sizeof limited_);
  memset(first_, 0, sizeof first_);
  drive_.reset_all();
  watchdog_.leave_all();
  for (uint8_t j = 0; j < kMaxJoints; ++j) ctl_[j].disable();
  for (uint8_t j = 0; j < table_.count; ++j) configure_controller(j);
  rebuild_servos(probe_all);
}

void ServoJoints::rebuild_servos(bool probe_all) {
  servos_.rebuild(probe_all, first_);
  for (uint8_t k = 0; k < servos_.count(); ++k) {
    const ServoRun& s = servos_.at(k);
    if (!s.present) raise_fault(s.joint, jf::kServoTimeout, "servo missing at start-up", s.id);
  }
}

bool ServoJoints::restore_defaults(proto::BoardRole role) {
  for (uint8_t j = 0; j < table_.count; ++j) {
    // A drive is torque too: the new table would forget it with its servos powered.
    if (ctl_[j].state() != control::JointState::Disabled || drive_.driving(j)) return false;
  }
  const uint8_t before_count = table_.count;
  Wiring before[kMaxJoints];
  for (uint8_t j = 0; j < before_count; ++j) before[j] = wiring_of(table_.joints[j].cfg);
  default_table(role, table_);
  for (uint8_t j = 0; j < kMaxJoints; ++j) {
    const bool kept = j < before_count && j < table_.count;
    fault_[j] = kept ? faults_kept(before[j], table_.joints[j].cfg, fault_[j]) : uint16_t{0};
  }
  apply_table(false);
  if (estop_) {
    for (uint8_t j = 0; j < table_.count; ++j) fault_[j] = static_cast<uint16_t>(fault_[j] | jf::kEstop);
  }
  return true;
}

void ServoJoints::set_period(uint32_t period_us) {
  period_us_ = period_us;
  fault_ticks_ = static_cast<uint8_t>(ticks_for(fault_us_, period_us, 1u, 0xFFu));
  servos_.set_fault_ticks(fault_ticks_);
  health_every_ = ticks_for(kHealthReadIntervalUs, period_us, 1u, 0xFFFFu);
  health_wait_ = 0;
  for (uint8_t j = 0; j < table_.count; ++j) configure_controller(j);
}

void ServoJoints::configure_controller(uint8_t j) {
  control::JointConfig k;
  const proto::Verdict v = to_control(table_.joints[j].cfg, period_us_, k);
  if (!v.ok() || ctl_[j].configure(k) != control::Status::Ok) {
    // Tables are checked before they get here; this is a firmware bug, so say so.
    Text t;
    t.s("joint ").u(j).s(": configuration refused by the controller");
    host_.log(LogLevel::kError, t);
  }
}

// ---- joints ---------------------------------------------------------------------------

bool ServoJoints::enable_joint(uint8_t j) { return servos_.enable(first_[j], motors(j)); }

void ServoJoints::torque_off_joint(uint8_t j) {
  const uint8_t unconfirmed = servos_.torque_off(first_[j], motors(j));
  if (unconfirmed == 0) return;
  Text t;
  t.s("joint ").s(table_.joints[j].name).s(": torque off not confirmed by ").u(unconfirmed)
      .s(" servo(s)");
  host_.log(LogLevel::kWarning, t);
}

void ServoJoints::torque_off_next_tick(uint8_t j) { servos_.torque_off_next_tick(first_[j], motors(j)); }

void ServoJoints::raise_fault(uint8_t j, uint16_t bits, const char* why, uint8_t servo_id) {
  if (j >= table_.count) return;
  const uint16_t fresh = static_cast<uint16_t>(bits & ~fault_[j]);
  if (fresh == 0) return;
  fault_[j] = static_cast<uint16_t>(fault_[j] | bits);
  ++faults_raised_;
  if ((bits & kBlockingFaults) != 0) {
    ctl_[j].disable();
    watchdog_.leave(j);
    if ((bits & kDriveBlockingFaults) != 0) (void)drive_.end(j);
    if (!drive_.driving(j)) torque_off_next_tick(j);
  }
  Text t;
  t.s("joint ").s(table_.joints[j].name).s(" fault ").hex(fault_[j], 4).s(": ").s(why);
  if (servo_id != 0) t.s(" (servo ").u(servo_id).s(")");
  t.s(drive_.driving(j) ? "; closed loop refused, the drive goes on" : "; PWM 0, torque off");
  host_.log(LogLevel::kError, t);
}

void ServoJoints::stop_on_trapezoid(uint8_t j) {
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

void ServoJoints::stop_drive(uint8_t j, const char* why) {
  if (!drive_.end(j)) return;
  torque_off_next_tick(j);
  Text t;
  t.s("joint ").s(table_.joints[j].name).s(": drive stopped, PWM 0 and torque off: ").s(why);
  host_.log(LogLevel::kInfo, t);
}

bool ServoJoints::stop_stream(uint8_t j, WatchdogAction action) {
  if (ctl_[j].state() == control::JointState::Disabled) return false;
  if (action == WatchdogAction::kHold) {
    stop_on_trapezoid(j);
  } else {
    ctl_[j].disable();
    torque_off_next_tick(j);
  }
  fault_[j] = static_cast<uint16_t>(fault_[j] | jf::kCommandTimeout);
  return true;
}

// ---- tick -----------------------------------------------------------------------------

void ServoJoints::run(uint32_t now_us) {
  servos_.read_positions();
  // Error bits first, so a servo that reports one is not driven in this very tick.
  check_error_bits();
  for (uint8_t j = 0; j < table_.count; ++j) step_joint(j, now_us);
  set_outputs();
  servos_.write_outputs(estop_);
  if (health_reads_ && ++health_wait_ >= health_every_) {
    health_wait_ = 0;
    servos_.read_health();
  }
}

void ServoJoints::check_error_bits() {
  for (uint8_t k = 0; k < servos_.count(); ++k) {
    const ServoRun& s = servos_.at(k);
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
}

void ServoJoints::step_joint(uint8_t j, uint32_t now_us) {
  int32_t raw[control::kMaxMotors] = {-1, -1, -1, -1};
  const uint8_t n = motors(j);
  const ServoRun* s = joint_servos(j);
  for (uint8_t i = 0; i < n && i < control::kMaxMotors; ++i) raw[i] = s[i].raw;
  const control::JointTelemetry& t = ctl_[j].step(raw, n);
  if (!t.valid && t.invalid_run >= fault_ticks_) {
    const bool spread = (t.meas_flags & control::kMeasSpread) != 0;
    raise_fault(j, spread ? jf::kEncoderDisagree : jf::kServoTimeout,
                spread ? "coupled encoders disagree" : "no valid position reading", 0);
  }
  check_mount_signs(j);
  check_motion(j, t);
  if (!drive_.driving(j)) return;
  const char* why = drive_.stop_reason(j, s, n, estop_, now_us, t, table_.joints[j].cfg);
  if (why != nullptr) return stop_drive(j, why);
  // A stall is a fault (it blocks the next drive and the closed loop until CLEAR_FAULT).
  if (drive_.stalled(j, s, n, static_cast<float>(period_us_) * 1.0e-6f)) {
    raise_fault(j, jf::kStall, "drive: a motor at high PWM without motion for too long (against "
                "a stop, or against the other motors)", 0);
  }
}

void ServoJoints::check_motion(uint8_t j, const control::JointTelemetry& t) {
  if (t.state != static_cast<uint8_t>(control::JointState::Enabled) || !t.valid) {
    off_track_us_[j] = 0;
    return;
  }
  const proto::JointConfig& c = table_.joints[j].cfg;
  // The controller works in the servo-shaft frame: joint values times the ratio.
  const float r = c.ratio;
  if (t.q < (c.q_min - c.limit_margin) * r || t.q > (c.q_max + c.limit_margin) * r) {
    raise_fault(j, jf::kPositionLimit, "outside its limits by more than the margin", 0);
    return;
  }
  if (t.stalled) {
    raise_fault(j, jf::kStall, "high effort without motion (blocked, or a motor mounted the "
                "other way than configured)", 0);
    return;
  }
  const bool tracking = c.tracking_limit > 0.0f && c.tracking_ms > 0;
  if (!tracking || fabsf(t.q_s - t.q) <= c.tracking_limit * r) {
    off_track_us_[j] = 0;
    return;
  }
  off_track_us_[j] += period_us_;
  if (off_track_us_[j] >= static_cast<uint32_t>(c.tracking_ms) * 1000u) {
    raise_fault(j, jf::kTracking, "the joint did not follow its command", 0);
  }
}

void ServoJoints::check_mount_signs(uint8_t j) {
  const bool powered = drive_.driving(j) || ctl_[j].state() != control::JointState::Disabled;
  int32_t lo = 0;
  int32_t hi = 0;
  if (!drive_.mount_signs_wrong(j, powered, joint_servos(j), motors(j), table_.joints[j].cfg, lo, hi)) {
    return;
  }
  if ((fault_[j] & jf::kMountSign) != 0) return;
  Text why;
  why.s("motors turned the joint opposite ways (").i(lo).s(" and +").i(hi)
      .s(" counts): a mount sign is wrong; send the right signs");
  raise_fault(j, jf::kMountSign, why.c_str(), 0);
}

void ServoJoints::set_outputs() {
  for (uint8_t k = 0; k < servos_.count(); ++k) {
    ServoRun& s = servos_.at(k);
    s.pwm = 0;
    s.goal_due = false;
    if (!s.present || estop_) continue;
    const control::JointController& c = ctl_[s.joint];
    const control::JointTelemetry& t = c.telemetry();
    const bool running = c.state() == control::JointState::Enabled;
    if (s.mode == JointMode::kPwmPid) {
      if (drive_.driving(s.joint)) {
        s.pwm = drive_.pwm(s.joint, s.motor);
      } else if (running) {
        s.pwm = t.pwm[s.motor];
      }
    } else if (s.mode == JointMode::kServoPosition && running && t.valid) {
      // The trapezoid setpoint, in the servo's own counts.
      const control::JointConfig& cfg = c.config();
      s.goal = wrap_counts(static_cast<float>(cfg.offset_counts[s.motor]) +
                           static_cast<float>(cfg.mount[s.motor]) * t.q_s * kCountsPerRad);
      s.goal_due = true;
    }
  }
}

// ---- reports --------------------------------------------------------------------------

uint16_t ServoJoints::joint_fault(uint8_t j) const { return j < table_.count ? fault_[j] : uint16_t{0}; }

bool ServoJoints::joint_torque(uint8_t j) const {
  return j < table_.count && ctl_[j].state() != control::JointState::Disabled;
}

uint16_t ServoJoints::status_bits() const {
  uint16_t b = 0;
  if (estop_) b |= bs::kEstop;
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (fault_[j] != 0) b |= bs::kFault;
    if (ctl_[j].state() != control::JointState::Disabled || drive_.driving(j)) b |= bs::kTorque;
  }
  if (servos_.bus_error()) b |= bs::kServoBusError;
  return b;
}

void ServoJoints::describe(proto::Info& info) const {
  for (uint8_t j = 0; j < table_.count; ++j) {
    proto::JointInfo& o = info.joints[info.joints_count++];
    copy_text(o.name, sizeof o.name, table_.joints[j].name);
    o.kind = proto::JointKind::kRevolute;
    o.motor_count = table_.joints[j].cfg.motors_count;
  }
}

void ServoJoints::report(proto::Telemetry& m) const {
  for (uint8_t j = 0; j < table_.count; ++j) {
    const control::JointController& c = ctl_[j];
    const control::JointTelemetry& t = c.telemetry();
    const proto::JointConfig& cfg = table_.joints[j].cfg;
    const float r = cfg.ratio;
    const bool on = c.state() != control::JointState::Disabled;
    const bool running = c.state() == control::JointState::Enabled;
    const bool pwm = cfg.mode == JointMode::kPwmPid;
    proto::JointTelemetry& o = m.joints[m.joints_count++];
    o.q = tele_pos(t.q / r);
    // Without torque there is no command: report the measurement as setpoint.
    o.q_s = tele_pos((running ? t.q_s : t.q) / r);
    o.v_s = tele_vel(running ? t.v_s / r : 0.0f);
    o.q_r = tele_pos((running ? t.q_target : t.q) / r);
    o.u_o = running && pwm ? clampf(t.u_o, -1.0e6f, 1.0e6f) : 0.0f;
    uint8_t st = js::kHomed;  // absolute encoders
    if (on) st |= js::kTorqueOn;
    if (drive_.driving(j)) st |= js::kDriving;
    if (running && !c.trajectory().done()) st |= js::kMoving;
    // |q_r - q| in the servo frame, within the band of the joint's kind.
    const float band = static_cast<float>(at_target_counts(cfg)) / kCountsPerRad;
    if (running && t.valid && fabsf(t.q_target - t.q) <= band) st |= js::kAtTarget;
    if (on && limited_[j]) st |= js::kLimited;
    if (running && pwm) {
      bool sat = t.saturated;
      for (uint8_t i = 0; i < t.n_motors && i < control::kMaxMotors; ++i) {
        if (fabsf(t.u[i]) >= c.config().u_max) sat = true;
      }
      if (sat) st |= js::kSaturated;
    }
    o.status = st;
    o.fault = fault_[j];
  }
}

void ServoJoints::standing_notes() {
  for (uint8_t k = 0; k < servos_.count(); ++k) {
    const ServoRun& s = servos_.at(k);
    if (s.present) continue;
    Text t;
    t.s("servo ").u(s.id).s(" (").s(table_.joints[s.joint].name).s(") missing: ")
        .s(servo::bus_status_name(static_cast<servo::BusStatus>(s.probe_status)));
    host_.log(LogLevel::kWarning, t);
  }
}

}  // namespace app
}  // namespace aha
