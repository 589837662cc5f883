// The servo joints of an arm or head board: the joint table, one joint controller per
// joint, their servos (ServoSet), faults, MOTOR_DRIVE and the mount-sign check
// (MotorDrive), and the host commands that address them.
#pragma once

#include <stdint.h>

#include "app_config.hpp"
#include "app_interfaces.hpp"
#include "control.hpp"
#include "host_link.hpp"
#include "joint_group.hpp"
#include "motor_drive.hpp"
#include "servo_set.hpp"
#include "stream_watchdog.hpp"

namespace aha {
namespace app {

class ServoJoints final : public JointGroup {
 public:
  // One servo's health block is read every this long (at least every tick), whatever the
  // tick period: the bus time it costs stays the same share of each second.
  static constexpr uint32_t kHealthReadIntervalUs = 15000;

  ServoJoints(servo::Transport& link, const servo::BusConfig& bus, Clock& clock, HostLink& host,
              StreamWatchdog& watchdog, uint32_t period_us, uint8_t fault_ticks);

  // Every joint disabled and configured from the table, the servos rebuilt (all probed
  // when probe_all); a servo that fails its probe faults its joint. Latched faults are
  // the caller's: they stay as they are.
  void apply_table(bool probe_all);
  // The role's default table, unless a joint has torque, closed loop or a drive (false:
  // refused). A joint on the
  // same servos keeps its latched faults (the mount-sign lock only while its signs stay
  // too); a joint on other servos starts clean but for the e-stop latch.
  bool restore_defaults(proto::BoardRole role);
  JointTable& table() { return table_; }
  const JointTable& table() const { return table_; }
  const control::JointController& controller(uint8_t j) const { return ctl_[j % kMaxJoints]; }
  const ServoSet& servos() const { return servos_; }
  ServoSet& servos() { return servos_; }
  void set_health_reads(bool on) { health_reads_ = on; }
  // A new tick period (every joint disabled): the controllers, the health read interval and
  // the missing-reading run that faults a joint (fault_ticks at the first period: a time)
  // are derived again from it.
  void set_period(uint32_t period_us);
  uint8_t fault_ticks() const { return fault_ticks_; }
  // Ticks between two health reads at the current tick period.
  uint32_t health_read_ticks() const { return health_every_; }

  // JointGroup
  uint8_t joint_count() const override { return table_.count; }
  void start() override { apply_table(true); }
  void run(uint32_t now_us) override;
  WatchdogAction timeout_action(WatchdogAction asked) const override { return asked; }
  bool stop_stream(uint8_t j, WatchdogAction action) override;
  uint16_t joint_fault(uint8_t j) const override;
  bool joint_torque(uint8_t j) const override;
  // Closed loop or an open-loop drive: the joint's servos may have torque.
  bool joint_powered(uint8_t j) const { return joint_torque(j) || drive_.driving(j % kMaxJoints); }
  bool estop_latched() const override { return estop_; }
  uint32_t faults_raised() const override { return faults_raised_; }
  uint16_t status_bits() const override;
  void describe(proto::Info& info) const override;
  void report(proto::Telemetry& m) const override;
  void standing_notes() override;

 private:
  // Host commands (servo_commands.cpp).
  void on_targets(const proto::Header& h, const proto::JointTargets& m) override;
  void on_set_torque(const proto::Header& h, const proto::SetTorque& m) override;
  bool enable_all_or_none(const proto::Header& h, uint8_t joints);
  void on_estop(const proto::Header& h) override;
  void on_clear_fault(const proto::Header& h, const proto::ClearFault& m) override;
  void on_get_joint_config(const proto::Header& h, const proto::GetJointConfig& m) override;
  void on_joint_config(const proto::Header& h, const proto::JointConfig& m) override;
  bool refuse_joint_config(const proto::Header& h, const proto::JointConfig& m, bool& rewire);
  void on_motor_drive(const proto::Header& h, const proto::MotorDrive& m) override;
  // Lift messages: not served here.
  void on_lift_home(const proto::Header& h, const proto::LiftHome&) override { not_supported(h); }
  void on_get_lift_status(const proto::Header& h) override { not_supported(h); }
  void not_supported(const proto::Header& h) { host_.error(h, proto::ErrorCode::kNotSupported); }
  bool resolve_mask(uint8_t mask, uint8_t& joints) const;

  // Joints.
  void configure_controller(uint8_t j);
  void rebuild_servos(bool probe_all);
  bool enable_joint(uint8_t j);
  void torque_off_joint(uint8_t j);
  void torque_off_next_tick(uint8_t j);
  void raise_fault(uint8_t j, uint16_t bits, const char* why, uint8_t servo_id);
  void stop_on_trapezoid(uint8_t j);
  // Ends a MOTOR_DRIVE: PWM 0 with this tick's writes, then torque off.
  void stop_drive(uint8_t j, const char* why);
  uint8_t motors(uint8_t j) const { return table_.joints[j].cfg.motors_count; }
  const ServoRun* joint_servos(uint8_t j) const { return &servos_.at(first_[j]); }

  // Tick phases.
  void check_error_bits();
  void step_joint(uint8_t j, uint32_t now_us);
  void check_mount_signs(uint8_t j);
  // Stall, tracking and position-limit faults of a running joint.
  void check_motion(uint8_t j, const control::JointTelemetry& t);
  void set_outputs();

  HostLink& host_;
  StreamWatchdog& watchdog_;
  Clock& clock_;
  uint32_t period_us_;
  uint32_t fault_us_;  // how long readings may be missing before a joint faults
  uint8_t fault_ticks_;  // that time in ticks at the current period (at least 1)
  bool health_reads_;
  uint32_t health_every_;  // ticks between health reads (kHealthReadIntervalUs)
  uint32_t health_wait_;   // ticks since the last one
  bool estop_;
  uint32_t faults_raised_;
  JointTable table_;
  control::JointController ctl_[kMaxJoints];
  uint16_t fault_[kMaxJoints];   // latched joint_fault bits
  bool limited_[kMaxJoints];     // the last target was clamped to the limits
  uint8_t first_[kMaxJoints];    // the joint's first servo in servos_
  uint32_t off_track_us_[kMaxJoints];  // time beyond the tracking limit, running joints
  ServoSet servos_;
  MotorDrive drive_;
};

}  // namespace app
}  // namespace aha
