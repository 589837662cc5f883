// Board application: MOTOR_DRIVE refusals, deadline and replacement, and the mount-sign
// fault, on the fake servo bus (positions only move when a test sets them).
#include <doctest.h>

#include "fakes.hpp"

using namespace aha;
using fake::Host;
using fake::Rig;
using proto::ErrorCode;
using proto::MsgId;
namespace jf = proto::joint_fault;
namespace js = proto::joint_status;
namespace bs = proto::board_status;

namespace {

constexpr uint8_t kElbow = 1;
constexpr int kElbowIds[4] = {8, 9, 10, 11};

proto::MotorDrive drive(uint8_t joint, std::initializer_list<int> pwm, uint16_t ms) {
  proto::MotorDrive d{};
  d.joint = joint;
  for (int p : pwm) d.pwm[d.pwm_count++].pwm = static_cast<int16_t>(p);
  d.duration_ms = ms;
  return d;
}

const proto::Error* err(const std::vector<proto::Message>& v) {
  const proto::Message* e = Host::find(v, MsgId::kError);
  return e == nullptr ? nullptr : &e->body.error;
}

proto::JointConfig config_of(Rig& rig, uint8_t j) {
  proto::GetJointConfig g{};
  g.joint = j;
  auto out = rig.send(g);
  const proto::Message* c = Host::find(out, MsgId::kJointConfig);
  REQUIRE(c != nullptr);
  return c->body.joint_config;
}

void check_elbow(Rig& rig, std::initializer_list<int> pwm, int torque) {
  int k = 0;
  for (int p : pwm) {
    CAPTURE(kElbowIds[k]);
    CHECK(rig.bus[kElbowIds[k]].pwm() == p);
    CHECK(rig.bus[kElbowIds[k]].torque() == torque);
    ++k;
  }
}

void check_all_limp(Rig& rig) {
  for (auto& kv : rig.bus.servos) {
    CAPTURE(int{kv.first});
    CHECK(kv.second.pwm() == 0);
    CHECK(kv.second.torque() == 0);
  }
}

}  // namespace

TEST_CASE("drive: exact servo PWM with torque on, then off at the deadline") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make();
  rig.ticks(1);
  auto out = rig.send(drive(kElbow, {120, -70, 30, -500}, 90));  // 6 ticks of 15 ms
  REQUIRE(fake::is_ack(out, MsgId::kMotorDrive));
  CHECK(!b.joint_torque(kElbow));  // no closed loop
  CHECK((b.status_bits() & bs::kTorque) != 0);
  rig.ticks(1);
  check_elbow(rig, {120, -70, 30, -500}, 1);
  rig.bus[8].set_position(2100);
  rig.host.take();
  rig.ticks(4);
  check_elbow(rig, {120, -70, 30, -500}, 1);
  auto tele = rig.host.take();
  const proto::Message* t = Host::last(tele, MsgId::kTelemetry);
  REQUIRE(t != nullptr);
  CHECK((t->body.telemetry.joints[kElbow].status & js::kDriving) != 0);
  CHECK((t->body.telemetry.joints[kElbow].status & js::kTorqueOn) == 0);
  REQUIRE(t->body.telemetry.positions_count == 12);
  CHECK(t->body.telemetry.positions[4].raw == 2100);
  CHECK(t->body.telemetry.positions[5].raw == 2048);
  CHECK(t->body.telemetry.motors[7].pwm == -500);
  rig.ticks(2);
  check_elbow(rig, {0, 0, 0, 0}, 0);
  tele = rig.host.take();
  CHECK(Host::has_log(tele, "time is up"));
  CHECK((b.status_bits() & bs::kTorque) == 0);
  CHECK(b.joint_fault(kElbow) == 0);
}

TEST_CASE("drive: a new MOTOR_DRIVE replaces the PWM and restarts the clock") {
  Rig rig;
  rig.make();
  rig.ticks(1);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 90)), MsgId::kMotorDrive));
  rig.ticks(4);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {-50, 50, -50, 50}, 90)), MsgId::kMotorDrive));
  rig.ticks(5);  // 9 ticks after the first: past its deadline
  check_elbow(rig, {-50, 50, -50, 50}, 1);
  rig.ticks(2);
  check_elbow(rig, {0, 0, 0, 0}, 0);
}

TEST_CASE("drive: duration 0 or all-zero PWM stops at once") {
  for (int variant = 0; variant < 2; ++variant) {
    CAPTURE(variant);
    Rig rig;
    rig.make();
    rig.ticks(1);
    REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 1000)), MsgId::kMotorDrive));
    rig.ticks(2);
    check_elbow(rig, {100, -100, 100, -100}, 1);
    const auto stop = variant == 0 ? drive(kElbow, {100, -100, 100, -100}, 0)
                                   : drive(kElbow, {0, 0, 0, 0}, 1000);
    REQUIRE(fake::is_ack(rig.send(stop), MsgId::kMotorDrive));
    rig.ticks(1);
    check_elbow(rig, {0, 0, 0, 0}, 0);
    // On a joint that was not driving: an ACK, nothing switched on.
    const auto idle = variant == 0 ? drive(2, {100}, 0) : drive(2, {0}, 1000);
    REQUIRE(fake::is_ack(rig.send(idle), MsgId::kMotorDrive));
    rig.ticks(1);
    CHECK(rig.bus[12].torque() == 0);
    CHECK(rig.bus[12].pwm() == 0);
  }
}

TEST_CASE("drive: refusals name the field and apply nothing") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make();
  rig.ticks(1);

  auto out = rig.send(drive(6, {100}, 100));
  REQUIRE(err(out) != nullptr);
  CHECK(err(out)->code == ErrorCode::kBadJoint);
  CHECK(err(out)->field == 0);

  out = rig.send(drive(kElbow, {100, -100, 100}, 100));
  REQUIRE(err(out) != nullptr);
  CHECK(err(out)->code == ErrorCode::kInconsistent);
  CHECK(err(out)->field == 1);
  out = rig.send(drive(2, {100, 100}, 100));  // two PWMs for a one-motor joint
  REQUIRE(err(out) != nullptr);
  CHECK(err(out)->code == ErrorCode::kInconsistent);
  CHECK(err(out)->field == 1);

  proto::JointConfig c = config_of(rig, kElbow);
  c.u_max = 300;
  c.i_max = 300;
  REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
  out = rig.send(drive(kElbow, {100, -100, 100, 301}, 100));
  REQUIRE(err(out) != nullptr);
  CHECK(err(out)->code == ErrorCode::kOutOfRange);
  CHECK(err(out)->field == 2);
  CHECK(err(out)->index == 3);
  // The bound itself is allowed, and applied from the next tick.
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, -300, 100}, 100)), MsgId::kMotorDrive));
  CHECK(rig.bus[10].pwm() == 0);
  rig.ticks(1);
  CHECK(rig.bus[10].pwm() == -300);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {0, 0, 0, 0}, 0)), MsgId::kMotorDrive));

  // Beyond the schema's bounds the board's decoder refuses the frame (out_of_range).
  for (int variant = 0; variant < 2; ++variant) {
    CAPTURE(variant);
    proto::MotorDrive d = drive(kElbow, {100, -100, 100, -100}, 100);
    if (variant == 0) d.pwm[1].pwm = -1001;  // beyond drive_pwm_limit (full duty)
    if (variant == 1) d.duration_ms = 2001;
    if (variant == 0) {
      c.u_max = 800;
      REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
    }
    out = rig.send(d);
    CHECK(fake::error_code(out) == ErrorCode::kOutOfRange);
    CHECK(Host::count(out, MsgId::kAck) == 0);
  }

  rig.ticks(2);
  check_all_limp(rig);
  CHECK((b.status_bits() & bs::kTorque) == 0);

  REQUIRE(fake::is_ack(rig.send(fake::torque(1u << kElbow, true)), MsgId::kSetTorque));
  out = rig.send(drive(kElbow, {100, -100, 100, -100}, 100));
  REQUIRE(err(out) != nullptr);
  CHECK(err(out)->code == ErrorCode::kTorqueOn);
  // Another joint, torque off, may still be driven.
  CHECK(fake::is_ack(rig.send(drive(2, {80}, 100)), MsgId::kMotorDrive));
  CHECK(fake::is_ack(rig.send(drive(2, {0}, 0)), MsgId::kMotorDrive));
  rig.send(fake::torque(0xFF, false));

  rig.send(proto::Estop{});
  out = rig.send(drive(kElbow, {100, -100, 100, -100}, 100));
  REQUIRE(err(out) != nullptr);
  CHECK(err(out)->code == ErrorCode::kEstopActive);
  rig.send(proto::ClearFault{0xFF});
  // Cleared: the drive is accepted again.
  CHECK(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 100)), MsgId::kMotorDrive));
  CHECK(fake::is_ack(rig.send(drive(kElbow, {0, 0, 0, 0}, 0)), MsgId::kMotorDrive));

  rig.bus[10].error = servo::err::kOverheat;
  rig.ticks(1);
  rig.bus[10].error = 0;
  rig.ticks(1);
  REQUIRE((b.joint_fault(kElbow) & jf::kOverheat) != 0);
  out = rig.send(drive(kElbow, {100, -100, 100, -100}, 100));
  REQUIRE(err(out) != nullptr);
  CHECK(err(out)->code == ErrorCode::kFaultActive);

  rig.ticks(2);
  check_all_limp(rig);
  // The servo is fine again and the fault cleared: the drive is accepted.
  rig.send(proto::ClearFault{1u << kElbow});
  CHECK(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 100)), MsgId::kMotorDrive));
}

TEST_CASE("drive: not supported on a servo-position joint or a lift board") {
  Rig rig;
  rig.make();
  rig.ticks(1);
  proto::JointConfig c = config_of(rig, 2);
  c.mode = proto::JointMode::kServoPosition;
  REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
  auto out = rig.send(drive(2, {100}, 100));
  CHECK(fake::error_code(out) == ErrorCode::kNotSupported);
  rig.ticks(1);
  CHECK(rig.bus[12].torque() == 0);

  Rig lift(proto::BoardRole::kLift);
  lift.make();
  out = lift.send(drive(0, {100}, 100));
  CHECK(fake::error_code(out) == ErrorCode::kNotSupported);
}

TEST_CASE("drive: a missing reading or a motor past drive_max_travel ends it") {
  Rig rig;
  rig.make();
  rig.ticks(1);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 2000)), MsgId::kMotorDrive));
  rig.ticks(1);
  rig.bus[9].mute = true;
  rig.ticks(1);
  check_elbow(rig, {0, 0, 0, 0}, 0);
  rig.bus[9].mute = false;
  rig.ticks(1);

  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 2000)), MsgId::kMotorDrive));
  rig.ticks(1);
  rig.bus[11].set_position(2048 - 512);  // exactly the bound: allowed
  rig.ticks(1);
  check_elbow(rig, {100, -100, 100, -100}, 1);
  rig.bus[11].set_position(2048 - 513);
  rig.host.take();
  rig.ticks(1);
  check_elbow(rig, {0, 0, 0, 0}, 0);
  CHECK(Host::has_log(rig.host.take(), "farther than the drive allows"));
}

TEST_CASE("drive: a JOINT_CONFIG that rewires a driving joint leaves no servo powered") {
  Rig rig;
  rig.make();
  rig.ticks(1);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 2000)), MsgId::kMotorDrive));
  rig.ticks(2);
  check_elbow(rig, {100, -100, 100, -100}, 1);
  proto::JointConfig c = config_of(rig, kElbow);
  c.motors_count = 2;  // servos 10 and 11 leave the table: nothing writes them again
  REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
  rig.ticks(2);
  check_elbow(rig, {0, 0, 0, 0}, 0);
}

TEST_CASE("drive: RESTORE_DEFAULTS is refused busy while a joint drives") {
  Rig rig;
  app::Board& b = rig.make();
  rig.ticks(1);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 2000)), MsgId::kMotorDrive));
  rig.ticks(2);
  // Accepted, it would forget the drive with its servos' torque still on.
  CHECK(fake::error_code(rig.send(proto::RestoreDefaults{})) == ErrorCode::kBusy);
  rig.ticks(2);
  check_elbow(rig, {100, -100, 100, -100}, 1);
  CHECK((b.status_bits() & bs::kTorque) != 0);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {0, 0, 0, 0}, 0)), MsgId::kMotorDrive));
  rig.ticks(2);
  check_all_limp(rig);
  CHECK(fake::is_ack(rig.send(proto::RestoreDefaults{}), MsgId::kRestoreDefaults));
}

TEST_CASE("mount sign: latched past 32 counts each way, kept by CLEAR_FAULT, cleared by new signs") {
  Rig rig;
  rig.options.telemetry_divider = 1;
  app::Board& b = rig.make();
  rig.ticks(1);
  REQUIRE(fake::is_ack(rig.send(fake::torque(1u << kElbow, true)), MsgId::kSetTorque));
  rig.ticks(2);
  // Servo 10 (configured +) turns the other way than servos 8, 9 and 11 in the joint
  // frame, as a wrongly mounted one would.
  auto move = [&](int d) {
    rig.bus[8].set_position(2048 + d);
    rig.bus[9].set_position(2048 - d);
    rig.bus[10].set_position(2048 - d);
    rig.bus[11].set_position(2048 - d);
  };
  move(32);
  rig.ticks(1);
  CHECK((b.joint_fault(kElbow) & jf::kMountSign) == 0);
  move(33);
  rig.host.take();
  rig.ticks(1);
  REQUIRE((b.joint_fault(kElbow) & jf::kMountSign) != 0);
  CHECK(!b.joint_torque(kElbow));
  check_elbow(rig, {0, 0, 0, 0}, 0);
  CHECK(Host::has_log(rig.host.take(), "a mount sign is wrong"));

  auto out = rig.send(fake::torque(1u << kElbow, true));
  CHECK(fake::error_code(out) == ErrorCode::kMountSign);
  rig.send(proto::ClearFault{0xFF});
  CHECK((b.joint_fault(kElbow) & jf::kMountSign) != 0);
  out = rig.send(fake::torque(1u << kElbow, true));
  CHECK(fake::error_code(out) == ErrorCode::kMountSign);

  proto::JointConfig c = config_of(rig, kElbow);
  c.kp = c.kp * 0.5f;  // same signs: stays latched
  REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
  CHECK((b.joint_fault(kElbow) & jf::kMountSign) != 0);
  c.motors[2].mount = proto::Sign::kNegative;  // the right sign for servo 10
  REQUIRE(fake::is_ack(rig.send(c), MsgId::kJointConfig));
  CHECK((b.joint_fault(kElbow) & jf::kMountSign) == 0);
  rig.send(proto::ClearFault{0xFF});
  out = rig.send(fake::torque(1u << kElbow, true));
  CHECK(fake::is_ack(out, MsgId::kSetTorque));
  rig.ticks(1);
  move(80);  // all four agree now
  rig.ticks(3);
  CHECK(b.joint_fault(kElbow) == 0);
  CHECK(b.joint_torque(kElbow));
}

TEST_CASE("mount sign: a drive goes on when it latches; single-motor joints are never judged") {
  Rig rig;
  app::Board& b = rig.make();
  rig.ticks(1);
  REQUIRE(fake::is_ack(rig.send(drive(kElbow, {100, -100, 100, -100}, 2000)), MsgId::kMotorDrive));
  REQUIRE(fake::is_ack(rig.send(drive(2, {100}, 2000)), MsgId::kMotorDrive));
  rig.ticks(1);
  rig.bus[8].set_position(2048 + 40);
  rig.bus[10].set_position(2048 - 40);
  rig.bus[12].set_position(2048 + 300);
  rig.ticks(1);
  CHECK((b.joint_fault(kElbow) & jf::kMountSign) != 0);
  check_elbow(rig, {100, -100, 100, -100}, 1);  // raw encoders only: calibration goes on
  CHECK(rig.bus[12].pwm() == 100);
  CHECK(b.joint_fault(2) == 0);
  // A new drive on the latched joint is allowed too.
  CHECK(fake::is_ack(rig.send(drive(kElbow, {50, -50, 50, -50}, 100)), MsgId::kMotorDrive));
}

TEST_CASE("drive before the first reading is refused busy, then accepted") {
  Rig rig;
  rig.make();
  auto out = rig.send(drive(kElbow, {50, 0, 0, 0}, 100));
  const proto::Error* e = err(out);
  REQUIRE(e != nullptr);
  CHECK(e->code == ErrorCode::kBusy);
  check_all_limp(rig);
  rig.ticks(1);
  out = rig.send(drive(kElbow, {50, 0, 0, 0}, 100));
  CHECK(fake::is_ack(out, MsgId::kMotorDrive));
}
