#include "motor_drive.hpp"

#include <string.h>

namespace aha {
namespace app {

namespace {

// Two motors of one joint whose joint-frame motion since the joint was powered differs
// in sign by more than this each way have a wrong mount sign. Far above what a correct
// joint shows: both gear gaps (~11 counts each) plus contact deflection at stall.
constexpr int32_t kSignCheckCounts = 32;

}  // namespace

MotorDrive::MotorDrive() { reset_all(); }

void MotorDrive::reset(uint8_t j) { memset(&run_[j], 0, sizeof run_[j]); }

void MotorDrive::reset_all() { memset(run_, 0, sizeof run_); }

bool MotorDrive::mark_start(uint8_t j, const ServoRun* s, uint8_t n) {
  for (uint8_t i = 0; i < n; ++i) {
    // No reading to watch it by: before the first tick, or a servo that just missed one.
    if (!s[i].valid) return false;
    run_[j].start[i] = static_cast<int16_t>(s[i].raw);
  }
  return true;
}

void MotorDrive::set(uint8_t j, const proto::DrivePwm* pwm, uint8_t n, uint32_t until_us) {
  Run& r = run_[j];
  if (!r.driving) {
    r.driving = true;
    r.sign_ref_valid = false;
  }
  for (uint8_t i = 0; i < n; ++i) r.pwm[i] = pwm[i].pwm;
  r.until_us = until_us;
}

bool MotorDrive::end(uint8_t j) {
  const bool was = run_[j].driving;
  run_[j].driving = false;
  return was;
}

void MotorDrive::watch_stall(uint8_t j, const control::StallConfig& closed_loop, const ServoRun* s,
                             uint8_t n) {
  control::StallConfig c = closed_loop;
  const float longest = control::StallWatch::kMaxTime;
  c.time_s = c.time_s * kDriveStallFactor < longest ? c.time_s * kDriveStallFactor : longest;
  for (uint8_t i = 0; i < n && i < control::kMaxMotors; ++i) {
    // The closed loop's configuration was validated; a longer time within kMaxTime is too.
    (void)stall_[j][i].configure(c);
    stall_[j][i].reset(static_cast<float>(s[i].raw));
  }
}

bool MotorDrive::stalled(uint8_t j, const ServoRun* s, uint8_t n, float period_s) {
  bool any = false;
  for (uint8_t i = 0; i < n && i < control::kMaxMotors; ++i) {
    // Each motor by its own duty and its own encoder: one pushing against a stop, or
    // against the other motors of the shaft (a fight), stalls whatever the others do.
    const float duty = static_cast<float>(run_[j].pwm[i]);
    if (stall_[j][i].update(duty, static_cast<float>(s[i].raw), period_s)) any = true;
  }
  return any;
}

const char* MotorDrive::stop_reason(uint8_t j, const ServoRun* s, uint8_t n, bool estop,
                                    uint32_t now_us, const control::JointTelemetry& t,
                                    const proto::JointConfig& cfg) const {
  const Run& r = run_[j];
  if (estop) return "e-stop";
  if (static_cast<int32_t>(now_us - r.until_us) >= 0) return "time is up";
  for (uint8_t i = 0; i < n; ++i) {
    // Never drive blind: one missed reading ends the drive.
    if (!s[i].valid) return "a servo reading is missing";
    const int32_t moved = control::JointSensor::wrap_counts(s[i].raw - r.start[i]);
    if (moved > static_cast<int32_t>(proto::kDriveMaxTravel) ||
        moved < -static_cast<int32_t>(proto::kDriveMaxTravel)) {
      return "a motor turned farther than the drive allows";
    }
  }
  if (t.valid) {
    const float q = t.q / cfg.ratio;
    if (q < cfg.q_min || q > cfg.q_max) return "the joint left q_min..q_max";
  }
  return nullptr;
}

bool MotorDrive::mount_signs_wrong(uint8_t j, bool powered, const ServoRun* s, uint8_t n,
                                   const proto::JointConfig& cfg, int32_t& lo, int32_t& hi) {
  Run& r = run_[j];
  if (!powered || n < 2) {
    r.sign_ref_valid = false;
    return false;
  }
  for (uint8_t i = 0; i < n; ++i) {
    if (!s[i].valid) return false;  // judged only on a full set of readings
  }
  if (!r.sign_ref_valid) {
    for (uint8_t i = 0; i < n; ++i) r.sign_ref[i] = static_cast<int16_t>(s[i].raw);
    r.sign_ref_valid = true;
    return false;
  }
  lo = 0;
  hi = 0;
  for (uint8_t i = 0; i < n; ++i) {
    const int32_t moved = static_cast<int32_t>(cfg.motors[i].mount) *
                          control::JointSensor::wrap_counts(s[i].raw - r.sign_ref[i]);
    if (moved < lo) lo = moved;
    if (moved > hi) hi = moved;
  }
  return hi > kSignCheckCounts && lo < -kSignCheckCounts;
}

}  // namespace app
}  // namespace aha
