// Open-loop MOTOR_DRIVE (servo-frame PWM, no control law, for calibration) and the
// mount-sign check of coupled joints, per servo joint. The checks read the joint's
// servos (`s`: its first ServoRun, `n` of them) and report; ServoJoints acts on them.
#pragma once

#include <stdint.h>

#include "control.hpp"
#include "proto.hpp"
#include "servo_set.hpp"

namespace aha {
namespace app {

class MotorDrive {
 public:
  MotorDrive();

  void reset(uint8_t j);
  void reset_all();
  bool driving(uint8_t j) const { return run_[j].driving; }
  int16_t pwm(uint8_t j, uint8_t motor) const { return run_[j].pwm[motor]; }

  // Records where each motor starts; false when a servo has no reading to watch it by.
  bool mark_start(uint8_t j, const ServoRun* s, uint8_t n);
  // Starts (or renews) the drive: these PWMs until `until_us`.
  void set(uint8_t j, const proto::DrivePwm* pwm, uint8_t n, uint32_t until_us);
  // Ends the drive; true when one was running.
  bool end(uint8_t j);
  // The drive's stall watch, per motor, from where the drive begins: its duty at or above
  // the closed loop's effort bound while its own encoder does not move, for
  // kDriveStallFactor times the closed loop's time. A renewed drive keeps its clock.
  void watch_stall(uint8_t j, const control::StallConfig& closed_loop, const ServoRun* s, uint8_t n);
  // One tick of the watch; true from the tick a motor of the drive stalls.
  bool stalled(uint8_t j, const ServoRun* s, uint8_t n, float period_s);
  // Why the running drive of joint j must stop this tick, or nullptr.
  const char* stop_reason(uint8_t j, const ServoRun* s, uint8_t n, bool estop, uint32_t now_us,
                          const control::JointTelemetry& t, const proto::JointConfig& cfg) const;

  // The mount-sign check restarts from where the joint is now.
  void forget_sign_ref(uint8_t j) { run_[j].sign_ref_valid = false; }
  // On a powered joint of 2+ motors: true when one motor moved more than the check's
  // counts one way and another the other way (joint frame), with lo/hi those motions.
  bool mount_signs_wrong(uint8_t j, bool powered, const ServoRun* s, uint8_t n,
                         const proto::JointConfig& cfg, int32_t& lo, int32_t& hi);

 private:
  struct Run {
    bool driving;
    uint32_t until_us;
    int16_t pwm[control::kMaxMotors];
    int16_t start[control::kMaxMotors];  // raw counts where the drive began
    // Mount-sign check: raw counts when the joint was last powered (drive or enable).
    bool sign_ref_valid;
    int16_t sign_ref[control::kMaxMotors];
  };
  Run run_[kMaxJoints];
  control::StallWatch stall_[kMaxJoints][control::kMaxMotors];
};

// A calibration drive presses on purpose while it ramps slowly, so it may stand still at
// high duty far longer than a closed loop should: its stall time is the schema's
// drive_stall_factor times the joint's stall_ms (at most StallWatch::kMaxTime).
constexpr float kDriveStallFactor = static_cast<float>(proto::kDriveStallFactor);

}  // namespace app
}  // namespace aha
