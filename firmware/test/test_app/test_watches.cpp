// Board application: a powered joint is watched - stall, tracking and position limits.
#include <doctest.h>

#include <functional>
#include <vector>

#include "fakes.hpp"

using namespace aha;
using fake::Rig;
namespace jf = proto::joint_fault;

namespace {

constexpr uint8_t kElbow = 1;                       // servos 8-11, counter-driven
constexpr int kElbowServos[] = {8, 9, 10, 11};
constexpr float kCountsPerRad = 4096.0f / 6.28318530717958647692f;

bool elbow_torque_off(Rig& rig) {
  for (int id : kElbowServos) {
    if (rig.bus[id].torque() != 0 || rig.bus[id].pwm() != 0) return false;
  }
  return true;
}

proto::JointConfig elbow_config(Rig& rig) { return rig.board->table().joints[kElbow].cfg; }

}  // namespace

TEST_CASE("watches: a blocked joint faults stall within 0.5 s of its first move") {
  Rig rig;  // the fake servos hold still: a blocked shaft, or motors fighting each other
  app::Board& b = rig.make();
  REQUIRE(elbow_config(rig).stall_pwm > 0);
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  rig.send(fake::targets({{kElbow, 0.3f}}, proto::TargetKind::kOneShot));
  int ticks = 0;
  while ((b.joint_fault(kElbow) & jf::kStall) == 0 && ticks < 200) {
    rig.ticks(1);
    ++ticks;
  }
  CHECK((b.joint_fault(kElbow) & jf::kStall) != 0);
  CHECK(static_cast<float>(ticks) * 0.015f < 0.5f);
  rig.ticks(2);
  CHECK_FALSE(b.joint_torque(kElbow));
  CHECK(elbow_torque_off(rig));
  // The other joints were not touched by the elbow's fault.
  CHECK((b.joint_fault(0) & jf::kStall) == 0);
}

TEST_CASE("watches: a joint holding where it is never trips, however long") {
  Rig rig;
  app::Board& b = rig.make();
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2000);  // 30 s at the target it stands on
  for (uint8_t j = 0; j < b.table().count; ++j) CHECK(b.joint_fault(j) == 0);
  CHECK(b.joint_torque(kElbow));
}

TEST_CASE("watches: the stall watch can be switched off; tracking then catches the joint") {
  Rig rig;
  app::Board& b = rig.make();
  proto::JointConfig c = elbow_config(rig);
  c.stall_pwm = 0;
  c.tracking_limit = 50.0f / kCountsPerRad;
  c.tracking_ms = 200;
  REQUIRE(fake::is_ack(rig.send(c), proto::MsgId::kJointConfig));
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  rig.send(fake::targets({{kElbow, 0.3f}}, proto::TargetKind::kOneShot));
  // The command runs 50 counts ahead after about 0.16 s (a = 4 rad/s^2), then 0.2 s more.
  rig.ticks(15);
  CHECK(b.joint_fault(kElbow) == 0);
  rig.ticks(30);
  CHECK((b.joint_fault(kElbow) & jf::kTracking) != 0);
  CHECK((b.joint_fault(kElbow) & jf::kStall) == 0);
  rig.ticks(2);
  CHECK(elbow_torque_off(rig));
}

TEST_CASE("watches: a joint enabled outside its limits faults position_limit at once") {
  Rig rig;
  app::Board& b = rig.make();
  proto::JointConfig c = elbow_config(rig);
  c.q_min = 0.3f;  // the shaft stands at 0: 0.3 rad below the range, margin 40 counts
  c.q_max = 1.0f;
  REQUIRE(fake::is_ack(rig.send(c), proto::MsgId::kJointConfig));
  rig.send(fake::torque(static_cast<uint8_t>(1u << kElbow), true));
  rig.ticks(3);
  CHECK((b.joint_fault(kElbow) & jf::kPositionLimit) != 0);
  CHECK_FALSE(b.joint_torque(kElbow));
  // Within the margin is still inside.
  Rig near;
  app::Board& b2 = near.make();
  c = near.board->table().joints[kElbow].cfg;
  c.q_min = 30.0f / kCountsPerRad;  // 30 counts above the shaft: inside the 40-count margin
  c.q_max = 1.0f;
  REQUIRE(fake::is_ack(near.send(c), proto::MsgId::kJointConfig));
  near.send(fake::torque(static_cast<uint8_t>(1u << kElbow), true));
  near.ticks(3);
  CHECK(b2.joint_fault(kElbow) == 0);
  CHECK(b2.joint_torque(kElbow));
}

namespace {

proto::MotorDrive elbow_drive(int pwm, uint16_t ms) {
  proto::MotorDrive d{};
  d.joint = kElbow;
  for (int k = 0; k < 4; ++k) d.pwm[d.pwm_count++].pwm = static_cast<int16_t>(k % 2 == 0 ? pwm : -pwm);
  d.duration_ms = ms;
  return d;
}

// Ticks a renewed drive (the calibration's way: a MOTOR_DRIVE every tick) until the elbow
// faults or `limit` ticks pass; `move` sets the fake encoders before each tick. Returns
// the ticks run.
template <class Move>
int drive_until_fault(Rig& rig, int pwm, int limit, Move move) {
  int k = 0;
  for (; k < limit && rig.board->joint_fault(kElbow) == 0; ++k) {
    move(k);
    REQUIRE(fake::is_ack(rig.send(elbow_drive(pwm, 300)), proto::MsgId::kMotorDrive));
    rig.ticks(1);
  }
  return k;
}

// Moves the fake encoders of `ids` 3 counts from 2048 and back, every 60 ticks (0.9 s).
std::function<void(int)> wiggle(Rig& rig, std::vector<int> ids) {
  return [&rig, ids](int k) {
    for (int id : ids) rig.bus[id].set_position((k / 60) % 2 == 0 ? 2048 : 2051);
  };
}

int drive_stall_ticks(Rig& rig) {
  const float s = static_cast<float>(elbow_config(rig).stall_ms) * 1.0e-3f * app::kDriveStallFactor;
  return static_cast<int>(s / 0.015f + 0.5f);
}

}  // namespace

TEST_CASE("watches: a drive pushing without motion faults stall after its time, renewed or not") {
  Rig rig;  // the fake servos hold still: pressing against a stop, or against each other
  app::Board& b = rig.make();
  rig.ticks(1);
  REQUIRE(elbow_config(rig).stall_pwm == 300);
  const int expected = drive_stall_ticks(rig);
  REQUIRE(expected > 100);
  const int ran = drive_until_fault(rig, 400, 2 * expected, [](int) {});
  CHECK((b.joint_fault(kElbow) & jf::kStall) != 0);
  CHECK(ran >= expected - 2);
  CHECK(ran <= expected + 2);
  rig.ticks(2);
  CHECK(elbow_torque_off(rig));
  CHECK((b.status_bits() & proto::board_status::kTorque) == 0);
  // Latched: the next drive is refused until CLEAR_FAULT.
  CHECK(fake::error_code(rig.send(elbow_drive(400, 300))) == proto::ErrorCode::kFaultActive);
}

TEST_CASE("watches: a drive that moves, or pushes below stall_pwm, goes on") {
  Rig rig;
  app::Board& b = rig.make();
  rig.ticks(1);
  const int stall = drive_stall_ticks(rig);
  // Every motor's encoder moves 3 counts (and back) now and then, well within its time.
  CHECK(drive_until_fault(rig, 800, 3 * stall, wiggle(rig, {8, 9, 10, 11})) == 3 * stall);
  CHECK(b.joint_fault(kElbow) == 0);
  // Below the effort bound nothing counts, however long.
  CHECK(drive_until_fault(rig, 299, 3 * stall, [](int) {}) == 3 * stall);
  CHECK(b.joint_fault(kElbow) == 0);
}

TEST_CASE("watches: a drive's motor is watched by its own encoder") {
  Rig rig;
  app::Board& b = rig.make();
  rig.ticks(1);
  const int stall = drive_stall_ticks(rig);
  // Servos 8 and 10 turn, 9 and 11 stand still at the same duty: those two stall.
  const int ran = drive_until_fault(rig, 500, 2 * stall, wiggle(rig, {8, 10}));
  CHECK((b.joint_fault(kElbow) & jf::kStall) != 0);
  CHECK(ran <= stall + 2);
}

TEST_CASE("watches: stall_pwm 0 switches the drive's watch off with the closed loop's") {
  Rig rig;
  app::Board& b = rig.make();
  proto::JointConfig c = elbow_config(rig);
  c.stall_pwm = 0;
  REQUIRE(fake::is_ack(rig.send(c), proto::MsgId::kJointConfig));
  rig.ticks(1);
  const int stall = drive_stall_ticks(rig);
  CHECK(drive_until_fault(rig, 800, 2 * stall, [](int) {}) == 2 * stall);
  CHECK(b.joint_fault(kElbow) == 0);
}

TEST_CASE("watches: a blocked servo-position joint faults stall too (the board's PID on its error)") {
  Rig rig(proto::BoardRole::kHead);
  app::Board& b = rig.make();
  REQUIRE(b.table().joints[0].cfg.mode == proto::JointMode::kServoPosition);
  rig.send(fake::torque(0xFF, true));
  rig.ticks(2);
  rig.send(fake::targets({{0, 0.5f}}, proto::TargetKind::kOneShot));
  rig.ticks(40);  // 0.6 s: the fake servo never follows its goal
  CHECK((b.joint_fault(0) & jf::kStall) != 0);
  CHECK(rig.bus[1].torque() == 0);
}
