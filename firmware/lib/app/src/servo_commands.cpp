// The host commands of the servo joints. Each is checked whole first and then applied,
// or refused with ERROR (field and index point at the culprit where there is one).
#include <string.h>

#include "board_common.hpp"
#include "servo_faults.hpp"
#include "servo_joints.hpp"

namespace aha {
namespace app {

namespace {

using proto::ErrorCode;
using proto::JointMode;
using proto::LogLevel;

bool has(uint8_t joints, uint8_t j) { return (joints & (1u << j)) != 0; }

}  // namespace

bool ServoJoints::resolve_mask(uint8_t mask, uint8_t& joints) const {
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

void ServoJoints::on_targets(const proto::Header& h, const proto::JointTargets& m) {
  constexpr uint8_t kFieldJoint = 1;  // targets.joint
  for (uint8_t i = 0; i < m.targets_count; ++i) {
    const uint8_t j = m.targets[i].joint;
    if (j >= table_.count) return host_.error(h, ErrorCode::kBadJoint, kFieldJoint, i);
    if ((fault_[j] & jf::kEstop) != 0 || estop_) {
      return host_.error(h, ErrorCode::kEstopActive, kFieldJoint, i);
    }
    if ((fault_[j] & kBlockingFaults) != 0) return host_.error(h, ErrorCode::kFaultActive, kFieldJoint, i);
    if (ctl_[j].state() == control::JointState::Disabled) {
      return host_.error(h, ErrorCode::kTorqueOff, kFieldJoint, i);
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
    limited_[j] = q != m.targets[i].q_r;
    watchdog_.note_target(j, m.kind, now);
  }
  watchdog_.end_frame(m.kind, now);
}

void ServoJoints::on_set_torque(const proto::Header& h, const proto::SetTorque& m) {
  uint8_t joints = 0;
  if (!resolve_mask(m.joint_mask, joints)) return host_.error(h, ErrorCode::kBadJoint, 0);
  if (!m.enable) {
    for (uint8_t j = 0; j < table_.count; ++j) {
      if (!has(joints, j)) continue;
      ctl_[j].disable();
      watchdog_.leave(j);
      (void)drive_.end(j);
      torque_off_joint(j);
    }
    return host_.ack(h);
  }
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (!has(joints, j)) continue;
    if ((fault_[j] & jf::kEstop) != 0 || estop_) return host_.error(h, ErrorCode::kEstopActive, 0);
    if ((fault_[j] & jf::kMountSign) != 0) return host_.error(h, ErrorCode::kMountSign, 0);
    if ((fault_[j] & kBlockingFaults) != 0) return host_.error(h, ErrorCode::kFaultActive, 0);
  }
  if (!enable_all_or_none(h, joints)) return;
  host_.ack(h);
}

bool ServoJoints::enable_all_or_none(const proto::Header& h, uint8_t joints) {
  uint8_t done = 0;
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (!has(joints, j) || ctl_[j].state() != control::JointState::Disabled) continue;
    if (!enable_joint(j)) {
      // All or nothing: the joints switched on by this command go off again.
      for (uint8_t k = 0; k < table_.count; ++k) {
        if (has(done, k)) torque_off_joint(k);
      }
      torque_off_joint(j);
      raise_fault(j, jf::kServoTimeout, "torque on not confirmed", 0);
      host_.error(h, ErrorCode::kFaultActive, 0);
      return false;
    }
    done = static_cast<uint8_t>(done | (1u << j));
  }
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (!has(done, j)) continue;
    ctl_[j].enable();  // holds at the measured position from the next valid tick
    (void)drive_.end(j);
    drive_.forget_sign_ref(j);  // the check starts from where the joint is now
    watchdog_.leave(j, true);
    limited_[j] = false;
  }
  return true;
}

void ServoJoints::on_estop(const proto::Header& h) {
  estop_ = true;
  for (uint8_t j = 0; j < table_.count; ++j) {
    ctl_[j].disable();
    watchdog_.leave(j);
    (void)drive_.end(j);
    fault_[j] = static_cast<uint16_t>(fault_[j] | jf::kEstop);
  }
  watchdog_.disarm();
  // Right now, not at the next tick.
  servos_.estop_now();
  Text t;
  t.s("e-stop: PWM 0 and torque off on every joint, latched until CLEAR_FAULT");
  host_.log(LogLevel::kError, t);
  host_.ack(h);
}

void ServoJoints::on_clear_fault(const proto::Header& h, const proto::ClearFault& m) {
  uint8_t joints = 0;
  if (!resolve_mask(m.joint_mask, joints)) return host_.error(h, ErrorCode::kBadJoint, 0);
  // Every servo of the masked joints that failed its probe is probed again (one still
  // failing goes limp, as at start-up, but without the start-up's broadcast: other
  // joints may be running); while one is still missing, nothing is cleared.
  bool missing = false;
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (!has(joints, j)) continue;
    for (uint8_t k = 0; k < motors(j); ++k) {
      ServoRun& s = servos_.at(static_cast<uint8_t>(first_[j] + k));
      if (!s.present && !servos_.reprobe(s)) missing = true;
    }
  }
  if (missing) return host_.error(h, ErrorCode::kFaultActive, 0);
  bool estop_left = false;
  for (uint8_t j = 0; j < table_.count; ++j) {
    if (has(joints, j)) {
      // A wrong mount sign is not cleared by asking: only a JOINT_CONFIG that changes
      // the signs (or a reset) does.
      fault_[j] = static_cast<uint16_t>(fault_[j] & jf::kMountSign);
      for (uint8_t k = 0; k < motors(j); ++k) servos_.at(static_cast<uint8_t>(first_[j] + k)).miss_run = 0;
    }
    if ((fault_[j] & jf::kEstop) != 0) estop_left = true;
  }
  estop_ = estop_left;
  watchdog_.clear_trip();
  host_.ack(h);
}

void ServoJoints::on_get_joint_config(const proto::Header& h, const proto::GetJointConfig& m) {
  if (m.joint >= table_.count) return host_.error(h, ErrorCode::kBadJoint, 0);
  host_.send(table_.joints[m.joint].cfg);
}

bool ServoJoints::refuse_joint_config(const proto::Header& h, const proto::JointConfig& m,
                                      bool& rewire) {
  namespace f = jc_field;
  const uint8_t j = m.joint;
  unsigned servos = m.motors_count;
  for (uint8_t o = 0; o < table_.count; ++o) {
    if (o == j) continue;
    const proto::JointConfig& oc = table_.joints[o].cfg;
    servos += oc.motors_count;
    for (uint8_t i = 0; i < m.motors_count; ++i) {
      for (uint8_t q = 0; q < oc.motors_count; ++q) {
        if (oc.motors[q].servo_id == m.motors[i].servo_id) {
          host_.error(h, ErrorCode::kInconsistent, f::kServoId, i);
          return true;
        }
      }
    }
  }
  if (servos > kMaxBoardServos) {
    host_.error(h, ErrorCode::kOutOfRange, f::kMotors);
    return true;
  }
  rewire = j == table_.count;
  if (rewire) return false;
  const proto::JointConfig& cur = table_.joints[j].cfg;
  rewire = cur.mode != m.mode || cur.motors_count != m.motors_count;
  for (uint8_t i = 0; i < m.motors_count && !rewire; ++i) {
    rewire = cur.motors[i].servo_id != m.motors[i].servo_id;
  }
  if (ctl_[j].state() == control::JointState::Disabled) return false;
  if (rewire) {
    host_.error(h, ErrorCode::kBusy, f::kMotors);
    return true;
  }
  // The ratio maps every servo angle to a joint angle: geometry, like the mounts.
  if (cur.ratio != m.ratio) {
    host_.error(h, ErrorCode::kBusy, f::kRatio);
    return true;
  }
  return false;
}

void ServoJoints::on_joint_config(const proto::Header& h, const proto::JointConfig& m) {
  namespace f = jc_field;
  const uint8_t j = m.joint;
  // One past the last joint appends a joint (named "jointN"; RESTORE_DEFAULTS undoes it).
  if (j > table_.count || j >= kMaxJoints) return host_.error(h, ErrorCode::kBadJoint, f::kJoint);
  control::JointConfig k;
  const proto::Verdict v = to_control(m, period_us_, k);
  if (!v.ok()) return host_.error(h, v.code, v.field, v.index);
  bool rewire = false;
  if (refuse_joint_config(h, m, rewire)) return;
  switch (ctl_[j].configure(k)) {
    case control::Status::Ok:
      break;
    case control::Status::Busy:  // mounts, bias signs or offsets while torque is on
      return host_.error(h, ErrorCode::kBusy, f::kMotors);
    case control::Status::OutOfRange:  // the target in use lies outside the new limits
      return host_.error(h, ErrorCode::kOutOfRange, f::kQMin);
    default:
      return host_.error(h, ErrorCode::kInconsistent);
  }
  JointEntry& e = table_.joints[j];
  if (j == table_.count) {
    fallback_name(j, e.name);
    table_.count = static_cast<uint8_t>(table_.count + 1);
    fault_[j] = 0;
    limited_[j] = false;
    drive_.reset(j);
    watchdog_.leave(j, true);
  } else {
    bool signs_changed = rewire;
    for (uint8_t i = 0; i < m.motors_count && !signs_changed; ++i) {
      signs_changed = e.cfg.motors[i].mount != m.motors[i].mount;
    }
    if (signs_changed) fault_[j] = static_cast<uint16_t>(fault_[j] & ~jf::kMountSign);
    if (drive_.driving(j)) {
      stop_drive(j, "joint reconfigured");
      // At once and by the old wiring; a servo the new table drops without confirming it
      // is told torque off every tick from then on (ServoSet::released_count).
      torque_off_joint(j);
    }
    drive_.forget_sign_ref(j);
  }
  e.cfg = m;
  if (rewire) rebuild_servos(false);
  host_.ack(h);
}

void ServoJoints::on_motor_drive(const proto::Header& h, const proto::MotorDrive& m) {
  namespace f = md_field;
  const uint8_t j = m.joint;
  if (j >= table_.count) return host_.error(h, ErrorCode::kBadJoint, f::kJoint);
  const proto::JointConfig& cfg = table_.joints[j].cfg;
  if (cfg.mode != JointMode::kPwmPid) return host_.error(h, ErrorCode::kNotSupported, f::kJoint);
  if (estop_ || (fault_[j] & jf::kEstop) != 0) return host_.error(h, ErrorCode::kEstopActive);
  if ((fault_[j] & kDriveBlockingFaults) != 0) return host_.error(h, ErrorCode::kFaultActive);
  if (ctl_[j].state() != control::JointState::Disabled) return host_.error(h, ErrorCode::kTorqueOn);
  const uint8_t n = motors(j);
  if (m.pwm_count != n) return host_.error(h, ErrorCode::kInconsistent, f::kPwm);
  bool any = false;
  for (uint8_t i = 0; i < n; ++i) {
    const int16_t p = m.pwm[i].pwm;
    if (p > cfg.u_max || p < -cfg.u_max) return host_.error(h, ErrorCode::kOutOfRange, f::kPwmPwm, i);
    any = any || p != 0;
  }
  if (m.duration_ms == 0 || !any) {
    stop_drive(j, "host asked");
    return host_.ack(h);
  }
  if (!drive_.driving(j)) {
    if (!drive_.mark_start(j, joint_servos(j), n)) return host_.error(h, ErrorCode::kBusy);
    drive_.watch_stall(j, ctl_[j].config().stall, joint_servos(j), n);
    if (!enable_joint(j)) {
      torque_off_joint(j);
      raise_fault(j, jf::kServoTimeout, "torque on not confirmed", 0);
      return host_.error(h, ErrorCode::kFaultActive);
    }
  }
  drive_.set(j, m.pwm, n, clock_.now_us() + static_cast<uint32_t>(m.duration_ms) * 1000u);
  host_.ack(h);
}

}  // namespace app
}  // namespace aha
