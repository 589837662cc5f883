// GENERATED from protocol/schema.toml by protocol/generate.py -- do not edit.
// Regenerate: python -m aharobot.protocol.generate
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "proto_types.hpp"

namespace aha {
namespace proto {

constexpr uint8_t kProtocolVersion = 1;
// First 4 bytes of SHA-256 over the parsed schema; reported in INFO.
constexpr uint32_t kSchemaHash = 0x73f99fdfu;
// Header: version u8, message id u8, sequence u16 LE.
constexpr size_t kHeaderBytes = 4;
constexpr size_t kCrcBytes = 4;     // CRC-32/ISO-HDLC of header + payload, LE
// Header + payload + CRC, before COBS.
constexpr size_t kMaxFrameBytes = 512;
constexpr size_t kMaxPayloadBytes = 504;
// COBS worst case plus the 0x00 delimiter.
constexpr size_t kMaxWireBytes = 516;

// Schema constants
constexpr size_t kMaxJoints = 8;
constexpr size_t kMaxMotorsPerJoint = 4;
constexpr size_t kMaxServos = 16;
constexpr size_t kMaxLiftAxes = 2;
constexpr size_t kMaxJointIndex = 7;
constexpr size_t kMaxAxisIndex = 1;
constexpr size_t kMaxNameLen = 16;
constexpr size_t kMaxVersionLen = 24;
constexpr size_t kMaxLogLen = 200;
constexpr float kPositionLimit = 16.0f;
constexpr float kVelocityLimit = 100.0f;
constexpr float kAccelLimit = 10000.0f;
constexpr size_t kPwmLimit = 1000;
constexpr size_t kDrivePwmLimit = 1000;
constexpr size_t kDriveMaxMs = 2000;
constexpr size_t kDriveMaxTravel = 512;

// Conventions: shared facts that change no byte on the wire (not in the hash)
// Encoder counts per turn of a motor shaft.
constexpr int32_t kCountsPerTurn = 4096;
// joint_status.at_target: |q_r - q| within this many motor-shaft counts, of a
// counter-driven joint, a pwm_pid joint without counter-drive, a servo_position joint.
constexpr int32_t kAtTargetCounts = 3;
constexpr int32_t kAtTargetCountsLonePwm = 8;
constexpr int32_t kAtTargetCountsLonePosition = 10;
// A MOTOR_DRIVE's stall time, in multiples of the joint's stall_ms.
constexpr int32_t kDriveStallFactor = 20;
// INFO joint name of each lift axis, by axis index.
constexpr const char* const kLiftAxisNames[kMaxLiftAxes] = {"lift_left", "lift_right"};

// Reason of an ERROR reply. 1-31 are found by the shared decoder and validator, 32 and up by the board's handlers.
// (open: unknown values pass)
enum class ErrorCode : uint8_t {
  kNone = 0,  // no error (never sent)
  kCrcMismatch = 1,  // CRC-32 of header and payload did not match; the reported sequence number is unverified
  kFrameOverrun = 2,  // decoded frame longer than max_frame_bytes
  kBadCobs = 3,  // a COBS block was cut short by the delimiter
  kShortFrame = 4,  // fewer bytes than header plus CRC
  kBadVersion = 5,  // header protocol version differs from the receiver's
  kUnknownMessage = 6,  // message id not in the schema
  kWrongDirection = 7,  // message id is not sent in this direction
  kBadLength = 8,  // payload ends inside a field or before a required field, or a count or text length exceeds its maximum
  kBadText = 9,  // text holds a byte outside printable ASCII (0x20-0x7E)
  kNotFinite = 10,  // a float field is NaN or infinite
  kOutOfRange = 11,  // a value, a bool byte or a record count is outside the schema's range
  kBadEnum = 12,  // value not defined for a closed enum
  kDuplicateKey = 13,  // two records of one array name the same joint, servo or axis
  kInconsistent = 14,  // fields break a rule between them (for example q_min >= q_max)
  kBadJoint = 32,  // joint or axis index not present on this board
  kEstopActive = 33,  // rejected while the e-stop is latched
  kFaultActive = 34,  // rejected while a joint fault is latched
  kBusy = 35,  // the board is busy (for example homing)
  kNotSupported = 36,  // message not meaningful for this board role
  kStorageFailed = 37,  // writing or reading non-volatile storage failed
  kNotHomed = 38,  // lift axis must be homed first
  kInternal = 39,  // unexpected firmware condition
  kTorqueOff = 40,  // the joint has torque off; enable it first
  kTorqueOn = 41,  // the joint is under closed-loop control; disable it first
  kMountSign = 42,  // the joint's motors moved against its configured mount signs; send a JOINT_CONFIG with the right signs first
};
template <>
struct EnumBase<ErrorCode> {
  using type = uint8_t;
};
constexpr bool is_known(ErrorCode v) {
  switch (v) {
    case ErrorCode::kNone:
    case ErrorCode::kCrcMismatch:
    case ErrorCode::kFrameOverrun:
    case ErrorCode::kBadCobs:
    case ErrorCode::kShortFrame:
    case ErrorCode::kBadVersion:
    case ErrorCode::kUnknownMessage:
    case ErrorCode::kWrongDirection:
    case ErrorCode::kBadLength:
    case ErrorCode::kBadText:
    case ErrorCode::kNotFinite:
    case ErrorCode::kOutOfRange:
    case ErrorCode::kBadEnum:
    case ErrorCode::kDuplicateKey:
    case ErrorCode::kInconsistent:
    case ErrorCode::kBadJoint:
    case ErrorCode::kEstopActive:
    case ErrorCode::kFaultActive:
    case ErrorCode::kBusy:
    case ErrorCode::kNotSupported:
    case ErrorCode::kStorageFailed:
    case ErrorCode::kNotHomed:
    case ErrorCode::kInternal:
    case ErrorCode::kTorqueOff:
    case ErrorCode::kTorqueOn:
    case ErrorCode::kMountSign:
      return true;
  }
  return false;
}
constexpr const char* name_of(ErrorCode v) {
  switch (v) {
    case ErrorCode::kNone:
      return "none";
    case ErrorCode::kCrcMismatch:
      return "crc_mismatch";
    case ErrorCode::kFrameOverrun:
      return "frame_overrun";
    case ErrorCode::kBadCobs:
      return "bad_cobs";
    case ErrorCode::kShortFrame:
      return "short_frame";
    case ErrorCode::kBadVersion:
      return "bad_version";
    case ErrorCode::kUnknownMessage:
      return "unknown_message";
    case ErrorCode::kWrongDirection:
      return "wrong_direction";
    case ErrorCode::kBadLength:
      return "bad_length";
    case ErrorCode::kBadText:
      return "bad_text";
    case ErrorCode::kNotFinite:
      return "not_finite";
    case ErrorCode::kOutOfRange:
      return "out_of_range";
    case ErrorCode::kBadEnum:
      return "bad_enum";
    case ErrorCode::kDuplicateKey:
      return "duplicate_key";
    case ErrorCode::kInconsistent:
      return "inconsistent";
    case ErrorCode::kBadJoint:
      return "bad_joint";
    case ErrorCode::kEstopActive:
      return "estop_active";
    case ErrorCode::kFaultActive:
      return "fault_active";
    case ErrorCode::kBusy:
      return "busy";
    case ErrorCode::kNotSupported:
      return "not_supported";
    case ErrorCode::kStorageFailed:
      return "storage_failed";
    case ErrorCode::kNotHomed:
      return "not_homed";
    case ErrorCode::kInternal:
      return "internal";
    case ErrorCode::kTorqueOff:
      return "torque_off";
    case ErrorCode::kTorqueOn:
      return "torque_on";
    case ErrorCode::kMountSign:
      return "mount_sign";
  }
  return "?";
}

// Severity of a LOG line.
// (open: unknown values pass)
enum class LogLevel : uint8_t {
  kDebug = 0,
  kInfo = 1,
  kWarning = 2,
  kError = 3,
};
template <>
struct EnumBase<LogLevel> {
  using type = uint8_t;
};
constexpr bool is_known(LogLevel v) {
  switch (v) {
    case LogLevel::kDebug:
    case LogLevel::kInfo:
    case LogLevel::kWarning:
    case LogLevel::kError:
      return true;
  }
  return false;
}
constexpr const char* name_of(LogLevel v) {
  switch (v) {
    case LogLevel::kDebug:
      return "debug";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarning:
      return "warning";
    case LogLevel::kError:
      return "error";
  }
  return "?";
}

// Whether JOINT_TARGETS belong to a stream the command watchdog guards, or are one-shot moves.
// (closed: unknown values are rejected)
enum class TargetKind : uint8_t {
  kAuto = 0,  // the board guesses per joint: within the watchdog time of the joint's previous target it is a stream, else a one-shot
  kStream = 1,  // part of a stream: the joints stop when the stream stops for the watchdog time
  kOneShot = 2,  // a move that runs to its end, never watched; ends a stream for the joints it names
};
template <>
struct EnumBase<TargetKind> {
  using type = uint8_t;
};
constexpr bool is_known(TargetKind v) {
  switch (v) {
    case TargetKind::kAuto:
    case TargetKind::kStream:
    case TargetKind::kOneShot:
      return true;
  }
  return false;
}
constexpr const char* name_of(TargetKind v) {
  switch (v) {
    case TargetKind::kAuto:
      return "auto";
    case TargetKind::kStream:
      return "stream";
    case TargetKind::kOneShot:
      return "one_shot";
  }
  return "?";
}

// What a board drives. Zero is left unused so a zeroed INFO is rejected.
// (closed: unknown values are rejected)
enum class BoardRole : uint8_t {
  kArm = 1,  // 6 joints: two counter-driven pairs, three wrist joints, a gripper
  kHead = 2,  // 2 joints (pan, tilt)
  kLift = 3,  // 1-2 stepper axes on the lift rails
};
template <>
struct EnumBase<BoardRole> {
  using type = uint8_t;
};
constexpr bool is_known(BoardRole v) {
  switch (v) {
    case BoardRole::kArm:
    case BoardRole::kHead:
    case BoardRole::kLift:
      return true;
  }
  return false;
}
constexpr const char* name_of(BoardRole v) {
  switch (v) {
    case BoardRole::kArm:
      return "arm";
    case BoardRole::kHead:
      return "head";
    case BoardRole::kLift:
      return "lift";
  }
  return "?";
}

// How a joint is driven.
// (closed: unknown values are rejected)
enum class JointMode : uint8_t {
  kPwmPid = 0,  // board PID on the joint position, servos in open-loop PWM mode
  kServoPosition = 1,  // the servo's own position loop (goal position register)
  kStepper = 2,  // stepper axis driven by step pulses (lift)
};
template <>
struct EnumBase<JointMode> {
  using type = uint8_t;
};
constexpr bool is_known(JointMode v) {
  switch (v) {
    case JointMode::kPwmPid:
    case JointMode::kServoPosition:
    case JointMode::kStepper:
      return true;
  }
  return false;
}
constexpr const char* name_of(JointMode v) {
  switch (v) {
    case JointMode::kPwmPid:
      return "pwm_pid";
    case JointMode::kServoPosition:
      return "servo_position";
    case JointMode::kStepper:
      return "stepper";
  }
  return "?";
}

// Unit of a joint's position: rad for revolute, m for prismatic.
// (closed: unknown values are rejected)
enum class JointKind : uint8_t {
  kRevolute = 0,
  kPrismatic = 1,
};
template <>
struct EnumBase<JointKind> {
  using type = uint8_t;
};
constexpr bool is_known(JointKind v) {
  switch (v) {
    case JointKind::kRevolute:
    case JointKind::kPrismatic:
      return true;
  }
  return false;
}
constexpr const char* name_of(JointKind v) {
  switch (v) {
    case JointKind::kRevolute:
      return "revolute";
    case JointKind::kPrismatic:
      return "prismatic";
  }
  return "?";
}

// A sign factor of +1 or -1 (mount sign m_i, bias sign b_i).
// (closed: unknown values are rejected)
enum class Sign : int8_t {
  kNegative = -1,
  kPositive = 1,
};
template <>
struct EnumBase<Sign> {
  using type = int8_t;
};
constexpr bool is_known(Sign v) {
  switch (v) {
    case Sign::kNegative:
    case Sign::kPositive:
      return true;
  }
  return false;
}
constexpr const char* name_of(Sign v) {
  switch (v) {
    case Sign::kNegative:
      return "negative";
    case Sign::kPositive:
      return "positive";
  }
  return "?";
}

// Homing state of a lift axis.
// (closed: unknown values are rejected)
enum class LiftState : uint8_t {
  kUnhomed = 0,  // position unknown; moves are refused
  kHoming = 1,  // moving toward the home switch
  kHomed = 2,  // position referenced to the home switch
  kFailed = 3,  // switch not found within the travel; needs clear_fault
};
template <>
struct EnumBase<LiftState> {
  using type = uint8_t;
};
constexpr bool is_known(LiftState v) {
  switch (v) {
    case LiftState::kUnhomed:
    case LiftState::kHoming:
    case LiftState::kHomed:
    case LiftState::kFailed:
      return true;
  }
  return false;
}
constexpr const char* name_of(LiftState v) {
  switch (v) {
    case LiftState::kUnhomed:
      return "unhomed";
    case LiftState::kHoming:
      return "homing";
    case LiftState::kHomed:
      return "homed";
    case LiftState::kFailed:
      return "failed";
  }
  return "?";
}

// Board-wide state bits in TELEMETRY.
namespace board_status {
// e-stop latched; torque off until clear_fault
constexpr uint16_t kEstop = 0x0001u;
// at least one joint fault latched
constexpr uint16_t kFault = 0x0002u;
// at least one joint has torque on
constexpr uint16_t kTorque = 0x0004u;
// no JOINT_TARGETS within the watchdog time; joints hold
constexpr uint16_t kCommandTimeout = 0x0008u;
// joint configuration differs from the stored one
constexpr uint16_t kConfigUnsaved = 0x0010u;
// a lift axis is homing
constexpr uint16_t kHoming = 0x0020u;
// the last HELLO carried another schema hash
constexpr uint16_t kHostMismatch = 0x0040u;
// the last servo bus transaction failed
constexpr uint16_t kServoBusError = 0x0080u;
// no usable stored record at start-up (missing, corrupt or of an old format): role defaults in use until SAVE_CONFIG stores a record
constexpr uint16_t kConfigDefaulted = 0x0100u;
constexpr uint16_t kKnownMask = 0x01ffu;
}  // namespace board_status

// Per-joint state bits in TELEMETRY.
namespace joint_status {
constexpr uint8_t kTorqueOn = 0x01u;
// the trapezoid generator has not reached q_r
constexpr uint8_t kMoving = 0x02u;
// |q_r - q| within the joint's tolerance
constexpr uint8_t kAtTarget = 0x04u;
// q_r was clamped to [q_min, q_max]
constexpr uint8_t kLimited = 0x08u;
// motor PWM clamped at u_max this tick
constexpr uint8_t kSaturated = 0x10u;
// position is referenced (always set for absolute encoders)
constexpr uint8_t kHomed = 0x20u;
// an open-loop MOTOR_DRIVE is running (torque on, no control law)
constexpr uint8_t kDriving = 0x40u;
constexpr uint8_t kKnownMask = 0x7fu;
}  // namespace joint_status

// Latched per-joint faults in TELEMETRY; cleared by CLEAR_FAULT.
namespace joint_fault {
// a servo of the joint did not answer
constexpr uint16_t kServoTimeout = 0x0001u;
// a servo reported error bits (see SERVO_HEALTH)
constexpr uint16_t kServoError = 0x0002u;
constexpr uint16_t kOverheat = 0x0004u;
constexpr uint16_t kOverload = 0x0008u;
// q left [q_min, q_max] by more than the margin
constexpr uint16_t kPositionLimit = 0x0010u;
// |q_s - q| exceeded the tracking bound
constexpr uint16_t kTracking = 0x0020u;
// coupled motors of one joint disagree on its position
constexpr uint16_t kEncoderDisagree = 0x0040u;
constexpr uint16_t kCommandTimeout = 0x0080u;
constexpr uint16_t kEstop = 0x0100u;
// the motors moved in opposite joint directions: a configured mount sign is wrong. Torque is refused until a JOINT_CONFIG changes the joint's signs (CLEAR_FAULT keeps it)
constexpr uint16_t kMountSign = 0x0200u;
// high effort without motion for stall_ms: the joint pushes against something, or its motors against each other (a mount sign wrong); PWM 0 and torque off
constexpr uint16_t kStall = 0x0400u;
constexpr uint16_t kKnownMask = 0x07ffu;
}  // namespace joint_fault

// Error bits of an STS3215 status packet, passed on unchanged.
namespace servo_error {
constexpr uint8_t kVoltage = 0x01u;
constexpr uint8_t kAngleSensor = 0x02u;
constexpr uint8_t kOverheat = 0x04u;
constexpr uint8_t kOvercurrent = 0x08u;
constexpr uint8_t kOverload = 0x20u;
constexpr uint8_t kKnownMask = 0x2fu;
}  // namespace servo_error

// Outcome of one BUS_EXCHANGE that the board accepted and ran.
// (open: unknown values pass)
enum class BusResult : uint8_t {
  kOk = 0,  // reply bytes arrived; `reply` holds them as they came off the bus
  kNoReply = 1,  // nothing arrived within the reply window (a broadcast WRITE expects nothing)
  kNoTime = 2,  // no tick had the spare time for the exchange within 8 ticks; nothing was sent
  kSendFailed = 3,  // the servo UART did not take the packet
};
template <>
struct EnumBase<BusResult> {
  using type = uint8_t;
};
constexpr bool is_known(BusResult v) {
  switch (v) {
    case BusResult::kOk:
    case BusResult::kNoReply:
    case BusResult::kNoTime:
    case BusResult::kSendFailed:
      return true;
  }
  return false;
}
constexpr const char* name_of(BusResult v) {
  switch (v) {
    case BusResult::kOk:
      return "ok";
    case BusResult::kNoReply:
      return "no_reply";
    case BusResult::kNoTime:
      return "no_time";
    case BusResult::kSendFailed:
      return "send_failed";
  }
  return "?";
}

enum class MsgId : uint8_t {
  kHello = 0x01,
  kInfo = 0x02,
  kPing = 0x03,
  kPong = 0x04,
  kAck = 0x05,
  kError = 0x06,
  kLog = 0x07,
  kJointTargets = 0x10,
  kSetTorque = 0x11,
  kEstop = 0x12,
  kClearFault = 0x13,
  kSetTelemetry = 0x14,
  kMotorDrive = 0x15,
  kGetJointConfig = 0x20,
  kJointConfig = 0x21,
  kSaveConfig = 0x22,
  kRestoreDefaults = 0x23,
  kTelemetry = 0x30,
  kServoHealth = 0x31,
  kGetLinkStats = 0x32,
  kLinkStats = 0x33,
  kLiftHome = 0x40,
  kGetLiftStatus = 0x41,
  kLiftStatus = 0x42,
  kBusExchange = 0x50,
  kBusReply = 0x51,
  kSetTickRate = 0x60,
};

// One joint as the board names it.
struct JointInfo {
  char name[17];  // NUL-terminated, at most 16 chars
  JointKind kind;
  uint8_t motor_count;

  static constexpr bool kHasKey = false;
  static constexpr uint8_t kKeyField = kNoField;
  static uint8_t key(const JointInfo&) { return 0; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.text(TextInfo{0, "name", 16u, false}, s.name)
        && v.enumeration(EnumInfo<JointKind>{1, "kind", false, false, JointKind::kRevolute}, s.kind)
        && v.number(NumInfo<uint8_t>{2, "motor_count", 1u, 4u, false, 0u}, s.motor_count);
  }
};

// Target of one joint.
struct JointTarget {
  // joint index, 0-based
  uint8_t joint;
  // [rad|m] reference position, the trapezoid's goal
  float q_r;

  // Records of one array must differ in this field.
  static constexpr bool kHasKey = true;
  static constexpr uint8_t kKeyField = 0;
  static uint8_t key(const JointTarget& r) { return r.joint; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "joint", 0u, 7u, false, 0u}, s.joint)
        && v.number(NumInfo<float>{1, "q_r", -16.0f, 16.0f, false, 0.0f}, s.q_r);
  }
};

// One servo of a joint.
struct MotorConfig {
  // STS bus id (254 is broadcast)
  uint8_t servo_id;
  // m_i: -1 when the servo is mounted mirrored
  Sign mount;
  // b_i: direction of the counter-drive bias u_b
  Sign bias;
  // [rad] servo shaft angle at joint zero
  float offset;

  // Records of one array must differ in this field.
  static constexpr bool kHasKey = true;
  static constexpr uint8_t kKeyField = 0;
  static uint8_t key(const MotorConfig& r) { return r.servo_id; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "servo_id", 0u, 253u, false, 0u}, s.servo_id)
        && v.enumeration(EnumInfo<Sign>{1, "mount", false, false, Sign::kNegative}, s.mount)
        && v.enumeration(EnumInfo<Sign>{2, "bias", false, false, Sign::kNegative}, s.bias)
        && v.number(NumInfo<float>{3, "offset", -7.0f, 7.0f, false, 0.0f}, s.offset);
  }
};

// State of one joint at a tick.
struct JointTelemetry {
  // [rad|m] measured position
  float q;
  // [rad|m] setpoint from the trapezoid
  float q_s;
  // [rad/s|m/s] setpoint velocity
  float v_s;
  // [rad|m] reference in use
  float q_r;
  // [pwm] PID output before dither, bias and clamp
  float u_o;
  // joint_status bits.
  uint8_t status;
  // joint_fault bits.
  uint16_t fault;

  static constexpr bool kHasKey = false;
  static constexpr uint8_t kKeyField = kNoField;
  static uint8_t key(const JointTelemetry&) { return 0; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<float>{0, "q", -16.0f, 16.0f, false, 0.0f}, s.q)
        && v.number(NumInfo<float>{1, "q_s", -16.0f, 16.0f, false, 0.0f}, s.q_s)
        && v.number(NumInfo<float>{2, "v_s", -100.0f, 100.0f, false, 0.0f}, s.v_s)
        && v.number(NumInfo<float>{3, "q_r", -16.0f, 16.0f, false, 0.0f}, s.q_r)
        && v.number(NumInfo<float>{4, "u_o", -1000000.0f, 1000000.0f, false, 0.0f}, s.u_o)
        && v.number(NumInfo<uint8_t>{5, "status", 0u, 255u, false, 0u}, s.status)
        && v.number(NumInfo<uint16_t>{6, "fault", 0u, 65535u, false, 0u}, s.fault);
  }
};

// PWM written to one servo this tick, in joint order then motor order.
struct MotorPwm {
  // [pwm]
  int16_t pwm;

  static constexpr bool kHasKey = false;
  static constexpr uint8_t kKeyField = kNoField;
  static uint8_t key(const MotorPwm&) { return 0; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<int16_t>{0, "pwm", -1000, 1000, false, 0}, s.pwm);
  }
};

// Open-loop PWM of one motor of a joint, in the servo's own direction (mount sign not applied).
struct DrivePwm {
  // [pwm]
  int16_t pwm;

  static constexpr bool kHasKey = false;
  static constexpr uint8_t kKeyField = kNoField;
  static uint8_t key(const DrivePwm&) { return 0; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<int16_t>{0, "pwm", -1000, 1000, false, 0}, s.pwm);
  }
};

// Raw encoder reading of one servo this tick, in the order of TELEMETRY.motors.
struct ServoPosition {
  // [counts] 0..4095 per output turn; -1: no valid reading this tick
  int16_t raw;

  static constexpr bool kHasKey = false;
  static constexpr uint8_t kKeyField = kNoField;
  static uint8_t key(const ServoPosition&) { return 0; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<int16_t>{0, "raw", -1, 4095, false, 0}, s.raw);
  }
};

// Slow-changing state of one servo.
struct ServoState {
  uint8_t servo_id;
  // [degC]
  float temperature;
  // [V]
  float voltage;
  // [pwm] present load, signed
  int16_t load;
  // servo_error bits.
  uint8_t error;
  // failed transactions since boot (saturates)
  uint16_t comm_errors;

  // Records of one array must differ in this field.
  static constexpr bool kHasKey = true;
  static constexpr uint8_t kKeyField = 0;
  static uint8_t key(const ServoState& r) { return r.servo_id; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "servo_id", 0u, 253u, false, 0u}, s.servo_id)
        && v.number(NumInfo<float>{1, "temperature", -40.0f, 200.0f, false, 0.0f}, s.temperature)
        && v.number(NumInfo<float>{2, "voltage", 0.0f, 30.0f, false, 0.0f}, s.voltage)
        && v.number(NumInfo<int16_t>{3, "load", -1000, 1000, false, 0}, s.load)
        && v.number(NumInfo<uint8_t>{4, "error", 0u, 255u, false, 0u}, s.error)
        && v.number(NumInfo<uint16_t>{5, "comm_errors", 0u, 65535u, false, 0u}, s.comm_errors);
  }
};

// Homing state of one lift axis.
struct LiftAxis {
  // index of the axis
  uint8_t axis;
  LiftState state;
  // [m]
  float position;
  // home switch reads active now
  bool switch_active;

  // Records of one array must differ in this field.
  static constexpr bool kHasKey = true;
  static constexpr uint8_t kKeyField = 0;
  static uint8_t key(const LiftAxis& r) { return r.axis; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "axis", 0u, 1u, false, 0u}, s.axis)
        && v.enumeration(EnumInfo<LiftState>{1, "state", false, false, LiftState::kUnhomed}, s.state)
        && v.number(NumInfo<float>{2, "position", -2.0f, 2.0f, false, 0.0f}, s.position)
        && v.boolean(BoolInfo{3, "switch_active", false, false}, s.switch_active);
  }
};

// Bus counters of one servo since boot (the bus driver's; they wrap).
struct ServoBusStats {
  uint8_t servo_id;
  // requests addressed to it, sync ones included
  uint32_t requests;
  // turns that passed with no reply
  uint32_t timeouts;
  // damaged replies
  uint32_t checksum_errors;
  // replies cut short, of an unexpected length or from another id while it was awaited
  uint32_t malformed;
  // intact replies with error bits set
  uint32_t error_replies;
  // servo_error bits. error byte of its last intact reply
  uint8_t error_bits;

  // Records of one array must differ in this field.
  static constexpr bool kHasKey = true;
  static constexpr uint8_t kKeyField = 0;
  static uint8_t key(const ServoBusStats& r) { return r.servo_id; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "servo_id", 0u, 253u, false, 0u}, s.servo_id)
        && v.number(NumInfo<uint32_t>{1, "requests", 0u, 4294967295u, false, 0u}, s.requests)
        && v.number(NumInfo<uint32_t>{2, "timeouts", 0u, 4294967295u, false, 0u}, s.timeouts)
        && v.number(NumInfo<uint32_t>{3, "checksum_errors", 0u, 4294967295u, false, 0u}, s.checksum_errors)
        && v.number(NumInfo<uint32_t>{4, "malformed", 0u, 4294967295u, false, 0u}, s.malformed)
        && v.number(NumInfo<uint32_t>{5, "error_replies", 0u, 4294967295u, false, 0u}, s.error_replies)
        && v.number(NumInfo<uint8_t>{6, "error_bits", 0u, 255u, false, 0u}, s.error_bits);
  }
};

// One byte of a servo bus packet.
struct BusByte {
  uint8_t value;

  static constexpr bool kHasKey = false;
  static constexpr uint8_t kKeyField = kNoField;
  static uint8_t key(const BusByte&) { return 0; }
  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "value", 0u, 255u, false, 0u}, s.value);
  }
};

// Host greets the board; the board answers INFO.
struct Hello {
  static constexpr MsgId kId = MsgId::kHello;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 5;
  static constexpr size_t kMaxPayload = 5;
  uint8_t protocol_version;
  uint32_t schema_hash;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "protocol_version", 0u, 255u, false, 0u}, s.protocol_version)
        && v.number(NumInfo<uint32_t>{1, "schema_hash", 0u, 4294967295u, false, 0u}, s.schema_hash);
  }
  static uint8_t broken_rule(const Hello&) { return kNoField; }
};

// Board identity, the answer to HELLO. boot_id changes on every reset.
struct Info {
  static constexpr MsgId kId = MsgId::kInfo;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 18;
  static constexpr size_t kMaxPayload = 210;
  uint8_t protocol_version;
  uint32_t schema_hash;
  char firmware_version[25];  // NUL-terminated, at most 24 chars
  BoardRole role;
  char board_name[17];  // NUL-terminated, at most 16 chars
  // random at every boot
  uint32_t boot_id;
  // [us]
  uint32_t tick_period_us;
  uint8_t servo_count;
  uint8_t joints_count;
  JointInfo joints[8];

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "protocol_version", 0u, 255u, false, 0u}, s.protocol_version)
        && v.number(NumInfo<uint32_t>{1, "schema_hash", 0u, 4294967295u, false, 0u}, s.schema_hash)
        && v.text(TextInfo{2, "firmware_version", 24u, false}, s.firmware_version)
        && v.enumeration(EnumInfo<BoardRole>{3, "role", false, false, BoardRole::kArm}, s.role)
        && v.text(TextInfo{4, "board_name", 16u, false}, s.board_name)
        && v.number(NumInfo<uint32_t>{5, "boot_id", 0u, 4294967295u, false, 0u}, s.boot_id)
        && v.number(NumInfo<uint32_t>{6, "tick_period_us", 1000u, 1000000u, false, 0u}, s.tick_period_us)
        && v.number(NumInfo<uint8_t>{7, "servo_count", 0u, 16u, false, 0u}, s.servo_count)
        && v.array(ArrayInfo{8, "joints", 0u, 8u, false}, s.joints, s.joints_count);
  }
  static uint8_t broken_rule(const Info&) { return kNoField; }
};

// Liveness and round-trip check; answered by PONG.
struct Ping {
  static constexpr MsgId kId = MsgId::kPing;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 4;
  static constexpr size_t kMaxPayload = 4;
  // echoed in PONG
  uint32_t token;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint32_t>{0, "token", 0u, 4294967295u, false, 0u}, s.token);
  }
  static uint8_t broken_rule(const Ping&) { return kNoField; }
};

struct Pong {
  static constexpr MsgId kId = MsgId::kPong;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 14;
  static constexpr size_t kMaxPayload = 18;
  // sequence number of the PING
  uint16_t ref_seq;
  uint32_t token;
  // [us] board clock, wraps every 71.6 min
  uint32_t board_time_us;
  uint32_t tick;
  // the boot id of INFO, so any PING shows a reset (appended: optional on the wire)
  uint32_t boot_id;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint16_t>{0, "ref_seq", 0u, 65535u, false, 0u}, s.ref_seq)
        && v.number(NumInfo<uint32_t>{1, "token", 0u, 4294967295u, false, 0u}, s.token)
        && v.number(NumInfo<uint32_t>{2, "board_time_us", 0u, 4294967295u, false, 0u}, s.board_time_us)
        && v.number(NumInfo<uint32_t>{3, "tick", 0u, 4294967295u, false, 0u}, s.tick)
        && v.number(NumInfo<uint32_t>{4, "boot_id", 0u, 4294967295u, true, 0u}, s.boot_id);
  }
  static uint8_t broken_rule(const Pong&) { return kNoField; }
};

// A command was applied in full.
struct Ack {
  static constexpr MsgId kId = MsgId::kAck;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 3;
  static constexpr size_t kMaxPayload = 3;
  uint16_t ref_seq;
  uint8_t ref_id;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint16_t>{0, "ref_seq", 0u, 65535u, false, 0u}, s.ref_seq)
        && v.number(NumInfo<uint8_t>{1, "ref_id", 0u, 255u, false, 0u}, s.ref_id);
  }
  static uint8_t broken_rule(const Ack&) { return kNoField; }
};

// A frame was rejected and nothing of it was applied.
struct Error {
  static constexpr MsgId kId = MsgId::kError;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 6;
  static constexpr size_t kMaxPayload = 6;
  // sequence number of the rejected frame (0xFFFF when unknown)
  uint16_t ref_seq;
  // its message id (0xFF when unknown)
  uint8_t ref_id;
  ErrorCode code;
  // index of the offending field in schema order, records flattened (0xFF: none)
  uint8_t field;
  // array element of the offending field (0xFF: none)
  uint8_t index;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint16_t>{0, "ref_seq", 0u, 65535u, false, 0u}, s.ref_seq)
        && v.number(NumInfo<uint8_t>{1, "ref_id", 0u, 255u, false, 0u}, s.ref_id)
        && v.enumeration(EnumInfo<ErrorCode>{2, "code", true, false, ErrorCode::kNone}, s.code)
        && v.number(NumInfo<uint8_t>{3, "field", 0u, 255u, false, 0u}, s.field)
        && v.number(NumInfo<uint8_t>{4, "index", 0u, 255u, false, 0u}, s.index);
  }
  static uint8_t broken_rule(const Error&) { return kNoField; }
};

// A line of debug text; all text on the wire is framed.
struct Log {
  static constexpr MsgId kId = MsgId::kLog;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 6;
  static constexpr size_t kMaxPayload = 206;
  LogLevel level;
  uint32_t tick;
  char text[201];  // NUL-terminated, at most 200 chars

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.enumeration(EnumInfo<LogLevel>{0, "level", true, false, LogLevel::kDebug}, s.level)
        && v.number(NumInfo<uint32_t>{1, "tick", 0u, 4294967295u, false, 0u}, s.tick)
        && v.text(TextInfo{2, "text", 200u, false}, s.text);
  }
  static uint8_t broken_rule(const Log&) { return kNoField; }
};

// Reference positions; not acknowledged (errors are). Streamed targets feed the command watchdog.
struct JointTargets {
  static constexpr MsgId kId = MsgId::kJointTargets;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 6;
  static constexpr size_t kMaxPayload = 42;
  uint8_t targets_count;
  JointTarget targets[8];
  // stream or one-shot (auto: guessed from timing) (appended: optional on the wire)
  TargetKind kind;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.array(ArrayInfo{0, "targets", 1u, 8u, false}, s.targets, s.targets_count)
        && v.enumeration(EnumInfo<TargetKind>{3, "kind", false, true, TargetKind::kAuto}, s.kind);
  }
  static uint8_t broken_rule(const JointTargets&) { return kNoField; }
};

// Torque on or off for the joints in the mask; answered by ACK.
struct SetTorque {
  static constexpr MsgId kId = MsgId::kSetTorque;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 2;
  static constexpr size_t kMaxPayload = 2;
  // bit i = joint i; 0xFF = all
  uint8_t joint_mask;
  bool enable;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "joint_mask", 1u, 255u, false, 0u}, s.joint_mask)
        && v.boolean(BoolInfo{1, "enable", false, false}, s.enable);
  }
  static uint8_t broken_rule(const SetTorque&) { return kNoField; }
};

// Latch the e-stop: torque off on every joint until CLEAR_FAULT.
struct Estop {
  static constexpr MsgId kId = MsgId::kEstop;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 0;
  static constexpr size_t kMaxPayload = 0;

  template <class V, class S>
  static bool visit(V&, S&) { return true; }
  static uint8_t broken_rule(const Estop&) { return kNoField; }
};

// Clear latched faults (and the e-stop) of the joints in the mask; torque stays off.
struct ClearFault {
  static constexpr MsgId kId = MsgId::kClearFault;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 1;
  static constexpr size_t kMaxPayload = 1;
  uint8_t joint_mask;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "joint_mask", 1u, 255u, false, 0u}, s.joint_mask);
  }
  static uint8_t broken_rule(const ClearFault&) { return kNoField; }
};

// Telemetry every divider-th tick (0 = off) and servo health every health_period_ms (0 = off).
struct SetTelemetry {
  static constexpr MsgId kId = MsgId::kSetTelemetry;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 3;
  static constexpr size_t kMaxPayload = 3;
  uint8_t divider;
  // [ms]
  uint16_t health_period_ms;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "divider", 0u, 255u, false, 0u}, s.divider)
        && v.number(NumInfo<uint16_t>{1, "health_period_ms", 0u, 60000u, false, 0u}, s.health_period_ms);
  }
  static uint8_t broken_rule(const SetTelemetry&) { return kNoField; }
};

// Open-loop PWM on the motors of one joint whose torque is off, for calibration; ACK. Each new MOTOR_DRIVE replaces the last; after duration_ms (0: at once) the board writes PWM 0 and turns torque off. The board stops it on its own on a servo fault, a missing reading, the e-stop, the joint leaving q_min..q_max or any motor turning more than drive_max_travel from where the drive began.
struct MotorDrive {
  static constexpr MsgId kId = MsgId::kMotorDrive;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 6;
  static constexpr size_t kMaxPayload = 12;
  uint8_t joint;
  // one per motor of the joint, in its motor order; each within the joint's u_max
  uint8_t pwm_count;
  DrivePwm pwm[4];
  // [ms]
  uint16_t duration_ms;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "joint", 0u, 7u, false, 0u}, s.joint)
        && v.array(ArrayInfo{1, "pwm", 1u, 4u, false}, s.pwm, s.pwm_count)
        && v.number(NumInfo<uint16_t>{3, "duration_ms", 0u, 2000u, false, 0u}, s.duration_ms);
  }
  static uint8_t broken_rule(const MotorDrive&) { return kNoField; }
};

// Ask for one joint's configuration; answered by JOINT_CONFIG.
struct GetJointConfig {
  static constexpr MsgId kId = MsgId::kGetJointConfig;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 1;
  static constexpr size_t kMaxPayload = 1;
  uint8_t joint;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "joint", 0u, 7u, false, 0u}, s.joint);
  }
  static uint8_t broken_rule(const GetJointConfig&) { return kNoField; }
};

// Configuration of one joint. To the board: apply (ACK); to the host: the answer to GET_JOINT_CONFIG.
struct JointConfig {
  static constexpr MsgId kId = MsgId::kJointConfig;
  static constexpr Direction kDirection = Direction::kBoth;
  static constexpr size_t kMinPayload = 53;
  static constexpr size_t kMaxPayload = 100;
  uint8_t joint;
  JointMode mode;
  uint8_t motors_count;
  MotorConfig motors[4];
  // motor shaft rad per joint rad (or per m)
  float ratio;
  // [rad|m]
  float q_min;
  // [rad|m]
  float q_max;
  // [pwm/rad]
  float kp;
  // [pwm/(rad*s)]
  float ki;
  // [pwm*s/rad]
  float kd;
  // [pwm] clamp of the integral term
  int16_t i_max;
  // [pwm] counter-drive bias
  int16_t u_b;
  // [pwm] dither amplitude
  int16_t u_s;
  // [ticks] dither period in 15 ms reference ticks, a time (period x 15 ms): the sign flips every period/2 of them, the board rounds it to its own ticks (at least 2)
  uint8_t dither_period;
  bool dither_enable;
  bool counter_drive_enable;
  // [rad/s|m/s] trapezoid velocity limit
  float v_r;
  // [rad/s^2|m/s^2] trapezoid acceleration limit
  float a_r;
  // [pwm] clamp of every motor's PWM
  int16_t u_max;
  // [pwm/rad] P slope within near_band of the command (appended: optional on the wire)
  float kp_near;
  // [rad|m] half-width of the near band (0: kp everywhere) (appended: optional on the wire)
  float near_band;
  // true: u = kp * e beyond the band (the upstream two-slope law, a step at the edge); false: the kp slope continues from the band edge (appended: optional on the wire)
  bool near_stepped;
  // the dither amplitude finds its own level: from u_s at enable, up while the joint is stuck off target, down while it moves near the target or reverses, within [20, u_s_max] (appended: optional on the wire)
  bool dither_adapt;
  // [pwm] ceiling of the adapting dither amplitude (at most u_max less the counter-drive bias) (appended: optional on the wire)
  int16_t u_s_max;
  // [pwm] |PID output| at or above which a joint that does not move counts as stalled (0: no stall watch) (appended: optional on the wire)
  int16_t stall_pwm;
  // [ms] stalled this long faults stall (PWM 0, torque off); 0: no stall watch (appended: optional on the wire)
  uint16_t stall_ms;
  // [rad|m] |q_s - q| above this for tracking_ms faults tracking (0: no tracking check) (appended: optional on the wire)
  float tracking_limit;
  // [ms] 0: no tracking check (appended: optional on the wire)
  uint16_t tracking_ms;
  // [rad|m] q beyond [q_min - margin, q_max + margin] with torque on faults position_limit; enabling there is refused (appended: optional on the wire)
  float limit_margin;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "joint", 0u, 7u, false, 0u}, s.joint)
        && v.enumeration(EnumInfo<JointMode>{1, "mode", false, false, JointMode::kPwmPid}, s.mode)
        && v.array(ArrayInfo{2, "motors", 1u, 4u, false}, s.motors, s.motors_count)
        && v.number(NumInfo<float>{7, "ratio", 0.001f, 10000.0f, false, 0.0f}, s.ratio)
        && v.number(NumInfo<float>{8, "q_min", -16.0f, 16.0f, false, 0.0f}, s.q_min)
        && v.number(NumInfo<float>{9, "q_max", -16.0f, 16.0f, false, 0.0f}, s.q_max)
        && v.number(NumInfo<float>{10, "kp", 0.0f, 100000.0f, false, 0.0f}, s.kp)
        && v.number(NumInfo<float>{11, "ki", 0.0f, 100000.0f, false, 0.0f}, s.ki)
        && v.number(NumInfo<float>{12, "kd", 0.0f, 10000.0f, false, 0.0f}, s.kd)
        && v.number(NumInfo<int16_t>{13, "i_max", 0, 1000, false, 0}, s.i_max)
        && v.number(NumInfo<int16_t>{14, "u_b", 0, 1000, false, 0}, s.u_b)
        && v.number(NumInfo<int16_t>{15, "u_s", 0, 1000, false, 0}, s.u_s)
        && v.number(NumInfo<uint8_t>{16, "dither_period", 2u, 254u, false, 0u}, s.dither_period)
        && v.boolean(BoolInfo{17, "dither_enable", false, false}, s.dither_enable)
        && v.boolean(BoolInfo{18, "counter_drive_enable", false, false}, s.counter_drive_enable)
        && v.number(NumInfo<float>{19, "v_r", 0.001f, 100.0f, false, 0.0f}, s.v_r)
        && v.number(NumInfo<float>{20, "a_r", 0.001f, 10000.0f, false, 0.0f}, s.a_r)
        && v.number(NumInfo<int16_t>{21, "u_max", 0, 1000, false, 0}, s.u_max)
        && v.number(NumInfo<float>{22, "kp_near", 0.0f, 100000.0f, true, 0.0f}, s.kp_near)
        && v.number(NumInfo<float>{23, "near_band", 0.0f, 1.0f, true, 0.0f}, s.near_band)
        && v.boolean(BoolInfo{24, "near_stepped", true, false}, s.near_stepped)
        && v.boolean(BoolInfo{25, "dither_adapt", true, false}, s.dither_adapt)
        && v.number(NumInfo<int16_t>{26, "u_s_max", 0, 1000, true, 0}, s.u_s_max)
        && v.number(NumInfo<int16_t>{27, "stall_pwm", 0, 1000, true, 300}, s.stall_pwm)
        && v.number(NumInfo<uint16_t>{28, "stall_ms", 0u, 60000u, true, 300u}, s.stall_ms)
        && v.number(NumInfo<float>{29, "tracking_limit", 0.0f, 16.0f, true, 0.0f}, s.tracking_limit)
        && v.number(NumInfo<uint16_t>{30, "tracking_ms", 0u, 60000u, true, 500u}, s.tracking_ms)
        && v.number(NumInfo<float>{31, "limit_margin", 0.0f, 16.0f, true, 0.05f}, s.limit_margin);
  }
  // Index of the lhs field of the first rule that fails, kNoField when all hold.
  static uint8_t broken_rule(const JointConfig& m) {
    if (!(m.q_min < m.q_max)) return 8;
    if (!(m.u_b <= m.u_max)) return 14;
    if (!(m.u_s <= m.u_max)) return 15;
    if (!(m.i_max <= m.u_max)) return 13;
    return kNoField;
  }
};

// Store every joint's configuration in non-volatile memory; ACK or storage_failed.
struct SaveConfig {
  static constexpr MsgId kId = MsgId::kSaveConfig;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 0;
  static constexpr size_t kMaxPayload = 0;

  template <class V, class S>
  static bool visit(V&, S&) { return true; }
  static uint8_t broken_rule(const SaveConfig&) { return kNoField; }
};

// Replace the configuration by the firmware defaults (not stored until SAVE_CONFIG).
struct RestoreDefaults {
  static constexpr MsgId kId = MsgId::kRestoreDefaults;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 0;
  static constexpr size_t kMaxPayload = 0;

  template <class V, class S>
  static bool visit(V&, S&) { return true; }
  static uint8_t broken_rule(const RestoreDefaults&) { return kNoField; }
};

// State at a control tick, sent every divider-th tick.
struct Telemetry {
  static constexpr MsgId kId = MsgId::kTelemetry;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 12;
  static constexpr size_t kMaxPayload = 269;
  uint32_t tick;
  // [us] board clock at the tick, wraps every 71.6 min
  uint32_t time_us;
  // board_status bits.
  uint16_t status;
  uint8_t joints_count;
  JointTelemetry joints[8];
  uint8_t motors_count;
  MotorPwm motors[16];
  // [us] duration of the previous tick's work (saturates) (appended: optional on the wire)
  uint16_t tick_time_us;
  // [us] servo bus time within the previous tick (saturates) (appended: optional on the wire)
  uint16_t bus_time_us;
  // ticks whose work took longer than the tick period, since boot (appended: optional on the wire)
  uint32_t overruns;
  // every servo's raw encoder count, for calibration and diagnostics (appended: optional on the wire)
  uint8_t positions_count;
  ServoPosition positions[16];

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint32_t>{0, "tick", 0u, 4294967295u, false, 0u}, s.tick)
        && v.number(NumInfo<uint32_t>{1, "time_us", 0u, 4294967295u, false, 0u}, s.time_us)
        && v.number(NumInfo<uint16_t>{2, "status", 0u, 65535u, false, 0u}, s.status)
        && v.array(ArrayInfo{3, "joints", 0u, 8u, false}, s.joints, s.joints_count)
        && v.array(ArrayInfo{11, "motors", 0u, 16u, false}, s.motors, s.motors_count)
        && v.number(NumInfo<uint16_t>{13, "tick_time_us", 0u, 65535u, true, 0u}, s.tick_time_us)
        && v.number(NumInfo<uint16_t>{14, "bus_time_us", 0u, 65535u, true, 0u}, s.bus_time_us)
        && v.number(NumInfo<uint32_t>{15, "overruns", 0u, 4294967295u, true, 0u}, s.overruns)
        && v.array(ArrayInfo{16, "positions", 0u, 16u, true}, s.positions, s.positions_count);
  }
  static uint8_t broken_rule(const Telemetry&) { return kNoField; }
};

// Servo temperatures, voltages, loads and error bits, at the health period.
struct ServoHealth {
  static constexpr MsgId kId = MsgId::kServoHealth;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 1;
  static constexpr size_t kMaxPayload = 225;
  uint8_t servos_count;
  ServoState servos[16];

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.array(ArrayInfo{0, "servos", 0u, 16u, false}, s.servos, s.servos_count);
  }
  static uint8_t broken_rule(const ServoHealth&) { return kNoField; }
};

// Ask for LINK_STATS.
struct GetLinkStats {
  static constexpr MsgId kId = MsgId::kGetLinkStats;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 0;
  static constexpr size_t kMaxPayload = 0;

  template <class V, class S>
  static bool visit(V&, S&) { return true; }
  static uint8_t broken_rule(const GetLinkStats&) { return kNoField; }
};

// The board's link and servo bus counters since boot, the answer to GET_LINK_STATS. Link counters saturate at 0xFFFFFFFF; servo counters are the bus driver's and wrap (take differences modulo 2^32; at most a few per servo per tick, so years apart). Host frames are counted as the board's decoder sees them, this request included.
struct LinkStats {
  static constexpr MsgId kId = MsgId::kLinkStats;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 61;
  static constexpr size_t kMaxPayload = 413;
  // host frames decoded and validated
  uint32_t frames_ok;
  uint32_t crc_mismatch;
  uint32_t frame_overrun;
  uint32_t bad_cobs;
  uint32_t short_frame;
  uint32_t bad_version;
  uint32_t unknown_message;
  uint32_t wrong_direction;
  uint32_t bad_length;
  // bad_text, not_finite, out_of_range, bad_enum, duplicate_key, inconsistent
  uint32_t bad_value;
  // accepted host frames whose sequence number did not follow the previous one's: lost or repeated frames (a HELLO starts the count afresh)
  uint32_t seq_gaps;
  // valid frames the board refused (ERROR 32 and up)
  uint32_t commands_refused;
  // frames to the host
  uint32_t frames_sent;
  // frames to the host the USB link did not take
  uint32_t frames_dropped;
  // command watchdog stops
  uint32_t watchdog_trips;
  uint8_t servos_count;
  ServoBusStats servos[16];

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint32_t>{0, "frames_ok", 0u, 4294967295u, false, 0u}, s.frames_ok)
        && v.number(NumInfo<uint32_t>{1, "crc_mismatch", 0u, 4294967295u, false, 0u}, s.crc_mismatch)
        && v.number(NumInfo<uint32_t>{2, "frame_overrun", 0u, 4294967295u, false, 0u}, s.frame_overrun)
        && v.number(NumInfo<uint32_t>{3, "bad_cobs", 0u, 4294967295u, false, 0u}, s.bad_cobs)
        && v.number(NumInfo<uint32_t>{4, "short_frame", 0u, 4294967295u, false, 0u}, s.short_frame)
        && v.number(NumInfo<uint32_t>{5, "bad_version", 0u, 4294967295u, false, 0u}, s.bad_version)
        && v.number(NumInfo<uint32_t>{6, "unknown_message", 0u, 4294967295u, false, 0u}, s.unknown_message)
        && v.number(NumInfo<uint32_t>{7, "wrong_direction", 0u, 4294967295u, false, 0u}, s.wrong_direction)
        && v.number(NumInfo<uint32_t>{8, "bad_length", 0u, 4294967295u, false, 0u}, s.bad_length)
        && v.number(NumInfo<uint32_t>{9, "bad_value", 0u, 4294967295u, false, 0u}, s.bad_value)
        && v.number(NumInfo<uint32_t>{10, "seq_gaps", 0u, 4294967295u, false, 0u}, s.seq_gaps)
        && v.number(NumInfo<uint32_t>{11, "commands_refused", 0u, 4294967295u, false, 0u}, s.commands_refused)
        && v.number(NumInfo<uint32_t>{12, "frames_sent", 0u, 4294967295u, false, 0u}, s.frames_sent)
        && v.number(NumInfo<uint32_t>{13, "frames_dropped", 0u, 4294967295u, false, 0u}, s.frames_dropped)
        && v.number(NumInfo<uint32_t>{14, "watchdog_trips", 0u, 4294967295u, false, 0u}, s.watchdog_trips)
        && v.array(ArrayInfo{15, "servos", 0u, 16u, false}, s.servos, s.servos_count);
  }
  static uint8_t broken_rule(const LinkStats&) { return kNoField; }
};

// Start homing the axes in the mask; ACK, then LIFT_STATUS on every state change.
struct LiftHome {
  static constexpr MsgId kId = MsgId::kLiftHome;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 1;
  static constexpr size_t kMaxPayload = 1;
  uint8_t axis_mask;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint8_t>{0, "axis_mask", 1u, 3u, false, 0u}, s.axis_mask);
  }
  static uint8_t broken_rule(const LiftHome&) { return kNoField; }
};

// Ask for LIFT_STATUS.
struct GetLiftStatus {
  static constexpr MsgId kId = MsgId::kGetLiftStatus;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 0;
  static constexpr size_t kMaxPayload = 0;

  template <class V, class S>
  static bool visit(V&, S&) { return true; }
  static uint8_t broken_rule(const GetLiftStatus&) { return kNoField; }
};

struct LiftStatus {
  static constexpr MsgId kId = MsgId::kLiftStatus;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 1;
  static constexpr size_t kMaxPayload = 15;
  uint8_t axes_count;
  LiftAxis axes[2];

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.array(ArrayInfo{0, "axes", 0u, 2u, false}, s.axes, s.axes_count);
  }
  static uint8_t broken_rule(const LiftStatus&) { return kNoField; }
};

// One Feetech instruction packet (PING, READ or WRITE) for the board's servo bus, sent in the spare time at the end of a tick; answered by BUS_REPLY, or ERROR when the board refuses it (bad packet, torque on, e-stop).
struct BusExchange {
  static constexpr MsgId kId = MsgId::kBusExchange;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 7;
  static constexpr size_t kMaxPayload = 65;
  // the whole packet: FF FF id length instruction parameters checksum
  uint8_t packet_count;
  BusByte packet[64];

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.array(ArrayInfo{0, "packet", 6u, 64u, false}, s.packet, s.packet_count);
  }
  static uint8_t broken_rule(const BusExchange&) { return kNoField; }
};

// What the servo bus answered to one BUS_EXCHANGE: the bytes that arrived until the line went quiet, the reply was complete or the reply window ended.
struct BusReply {
  static constexpr MsgId kId = MsgId::kBusReply;
  static constexpr Direction kDirection = Direction::kToHost;
  static constexpr size_t kMinPayload = 6;
  static constexpr size_t kMaxPayload = 134;
  // sequence number of the BUS_EXCHANGE
  uint16_t ref_seq;
  BusResult result;
  // [us] from sending the packet to the end of the reply (saturates)
  uint16_t bus_time_us;
  // the reply bytes: one status packet, several for a broadcast PING
  uint8_t reply_count;
  BusByte reply[128];

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint16_t>{0, "ref_seq", 0u, 65535u, false, 0u}, s.ref_seq)
        && v.enumeration(EnumInfo<BusResult>{1, "result", true, false, BusResult::kOk}, s.result)
        && v.number(NumInfo<uint16_t>{2, "bus_time_us", 0u, 65535u, false, 0u}, s.bus_time_us)
        && v.array(ArrayInfo{3, "reply", 0u, 128u, false}, s.reply, s.reply_count);
  }
  static uint8_t broken_rule(const BusReply&) { return kNoField; }
};

// A new tick period for the joint loop, applied between two ticks: every per-tick constant (controller period, dither, health reads) is derived again from it, and INFO reports it. ACK; ERROR busy while a joint is powered, not_supported on a lift board, out_of_range when the servo bus time of the last ticks exceeds 80 % of the new period, inconsistent when a joint's configuration is invalid at that period.
struct SetTickRate {
  static constexpr MsgId kId = MsgId::kSetTickRate;
  static constexpr Direction kDirection = Direction::kToBoard;
  static constexpr size_t kMinPayload = 4;
  static constexpr size_t kMaxPayload = 4;
  // [us]
  uint32_t tick_period_us;

  template <class V, class S>
  static bool visit(V& v, S& s) {
    return v.number(NumInfo<uint32_t>{0, "tick_period_us", 1000u, 1000000u, false, 0u}, s.tick_period_us);
  }
  static uint8_t broken_rule(const SetTickRate&) { return kNoField; }
};

// Any message, tagged by id.
struct Message {
  MsgId id;
  union Body {
    Hello hello;
    Info info;
    Ping ping;
    Pong pong;
    Ack ack;
    Error error;
    Log log;
    JointTargets joint_targets;
    SetTorque set_torque;
    Estop estop;
    ClearFault clear_fault;
    SetTelemetry set_telemetry;
    MotorDrive motor_drive;
    GetJointConfig get_joint_config;
    JointConfig joint_config;
    SaveConfig save_config;
    RestoreDefaults restore_defaults;
    Telemetry telemetry;
    ServoHealth servo_health;
    GetLinkStats get_link_stats;
    LinkStats link_stats;
    LiftHome lift_home;
    GetLiftStatus get_lift_status;
    LiftStatus lift_status;
    BusExchange bus_exchange;
    BusReply bus_reply;
    SetTickRate set_tick_rate;
  } body;
};

// Calls f(body) with the active member of msg (const or not); f.unknown() for other ids.
template <class M, class F>
auto with_body(M& msg, F& f) -> decltype(f.unknown()) {
  switch (msg.id) {
    case MsgId::kHello:
      return f(msg.body.hello);
    case MsgId::kInfo:
      return f(msg.body.info);
    case MsgId::kPing:
      return f(msg.body.ping);
    case MsgId::kPong:
      return f(msg.body.pong);
    case MsgId::kAck:
      return f(msg.body.ack);
    case MsgId::kError:
      return f(msg.body.error);
    case MsgId::kLog:
      return f(msg.body.log);
    case MsgId::kJointTargets:
      return f(msg.body.joint_targets);
    case MsgId::kSetTorque:
      return f(msg.body.set_torque);
    case MsgId::kEstop:
      return f(msg.body.estop);
    case MsgId::kClearFault:
      return f(msg.body.clear_fault);
    case MsgId::kSetTelemetry:
      return f(msg.body.set_telemetry);
    case MsgId::kMotorDrive:
      return f(msg.body.motor_drive);
    case MsgId::kGetJointConfig:
      return f(msg.body.get_joint_config);
    case MsgId::kJointConfig:
      return f(msg.body.joint_config);
    case MsgId::kSaveConfig:
      return f(msg.body.save_config);
    case MsgId::kRestoreDefaults:
      return f(msg.body.restore_defaults);
    case MsgId::kTelemetry:
      return f(msg.body.telemetry);
    case MsgId::kServoHealth:
      return f(msg.body.servo_health);
    case MsgId::kGetLinkStats:
      return f(msg.body.get_link_stats);
    case MsgId::kLinkStats:
      return f(msg.body.link_stats);
    case MsgId::kLiftHome:
      return f(msg.body.lift_home);
    case MsgId::kGetLiftStatus:
      return f(msg.body.get_lift_status);
    case MsgId::kLiftStatus:
      return f(msg.body.lift_status);
    case MsgId::kBusExchange:
      return f(msg.body.bus_exchange);
    case MsgId::kBusReply:
      return f(msg.body.bus_reply);
    case MsgId::kSetTickRate:
      return f(msg.body.set_tick_rate);
  }
  return f.unknown();
}

constexpr const char* const kHelloFieldNames[] = {"protocol_version", "schema_hash"};
constexpr const char* const kInfoFieldNames[] = {"protocol_version", "schema_hash", "firmware_version", "role", "board_name", "boot_id", "tick_period_us", "servo_count", "joints", "joints.name", "joints.kind", "joints.motor_count"};
constexpr const char* const kPingFieldNames[] = {"token"};
constexpr const char* const kPongFieldNames[] = {"ref_seq", "token", "board_time_us", "tick", "boot_id"};
constexpr const char* const kAckFieldNames[] = {"ref_seq", "ref_id"};
constexpr const char* const kErrorFieldNames[] = {"ref_seq", "ref_id", "code", "field", "index"};
constexpr const char* const kLogFieldNames[] = {"level", "tick", "text"};
constexpr const char* const kJointTargetsFieldNames[] = {"targets", "targets.joint", "targets.q_r", "kind"};
constexpr const char* const kSetTorqueFieldNames[] = {"joint_mask", "enable"};
constexpr const char* const kEstopFieldNames[] = {nullptr};
constexpr const char* const kClearFaultFieldNames[] = {"joint_mask"};
constexpr const char* const kSetTelemetryFieldNames[] = {"divider", "health_period_ms"};
constexpr const char* const kMotorDriveFieldNames[] = {"joint", "pwm", "pwm.pwm", "duration_ms"};
constexpr const char* const kGetJointConfigFieldNames[] = {"joint"};
constexpr const char* const kJointConfigFieldNames[] = {"joint", "mode", "motors", "motors.servo_id", "motors.mount", "motors.bias", "motors.offset", "ratio", "q_min", "q_max", "kp", "ki", "kd", "i_max", "u_b", "u_s", "dither_period", "dither_enable", "counter_drive_enable", "v_r", "a_r", "u_max", "kp_near", "near_band", "near_stepped", "dither_adapt", "u_s_max", "stall_pwm", "stall_ms", "tracking_limit", "tracking_ms", "limit_margin"};
constexpr const char* const kSaveConfigFieldNames[] = {nullptr};
constexpr const char* const kRestoreDefaultsFieldNames[] = {nullptr};
constexpr const char* const kTelemetryFieldNames[] = {"tick", "time_us", "status", "joints", "joints.q", "joints.q_s", "joints.v_s", "joints.q_r", "joints.u_o", "joints.status", "joints.fault", "motors", "motors.pwm", "tick_time_us", "bus_time_us", "overruns", "positions", "positions.raw"};
constexpr const char* const kServoHealthFieldNames[] = {"servos", "servos.servo_id", "servos.temperature", "servos.voltage", "servos.load", "servos.error", "servos.comm_errors"};
constexpr const char* const kGetLinkStatsFieldNames[] = {nullptr};
constexpr const char* const kLinkStatsFieldNames[] = {"frames_ok", "crc_mismatch", "frame_overrun", "bad_cobs", "short_frame", "bad_version", "unknown_message", "wrong_direction", "bad_length", "bad_value", "seq_gaps", "commands_refused", "frames_sent", "frames_dropped", "watchdog_trips", "servos", "servos.servo_id", "servos.requests", "servos.timeouts", "servos.checksum_errors", "servos.malformed", "servos.error_replies", "servos.error_bits"};
constexpr const char* const kLiftHomeFieldNames[] = {"axis_mask"};
constexpr const char* const kGetLiftStatusFieldNames[] = {nullptr};
constexpr const char* const kLiftStatusFieldNames[] = {"axes", "axes.axis", "axes.state", "axes.position", "axes.switch_active"};
constexpr const char* const kBusExchangeFieldNames[] = {"packet", "packet.value"};
constexpr const char* const kBusReplyFieldNames[] = {"ref_seq", "result", "bus_time_us", "reply", "reply.value"};
constexpr const char* const kSetTickRateFieldNames[] = {"tick_period_us"};

constexpr MessageMeta kMessages[] = {
    {0x01, "hello", Direction::kToBoard, 5, 5, 2, kHelloFieldNames},
    {0x02, "info", Direction::kToHost, 18, 210, 12, kInfoFieldNames},
    {0x03, "ping", Direction::kToBoard, 4, 4, 1, kPingFieldNames},
    {0x04, "pong", Direction::kToHost, 14, 18, 5, kPongFieldNames},
    {0x05, "ack", Direction::kToHost, 3, 3, 2, kAckFieldNames},
    {0x06, "error", Direction::kToHost, 6, 6, 5, kErrorFieldNames},
    {0x07, "log", Direction::kToHost, 6, 206, 3, kLogFieldNames},
    {0x10, "joint_targets", Direction::kToBoard, 6, 42, 4, kJointTargetsFieldNames},
    {0x11, "set_torque", Direction::kToBoard, 2, 2, 2, kSetTorqueFieldNames},
    {0x12, "estop", Direction::kToBoard, 0, 0, 0, kEstopFieldNames},
    {0x13, "clear_fault", Direction::kToBoard, 1, 1, 1, kClearFaultFieldNames},
    {0x14, "set_telemetry", Direction::kToBoard, 3, 3, 2, kSetTelemetryFieldNames},
    {0x15, "motor_drive", Direction::kToBoard, 6, 12, 4, kMotorDriveFieldNames},
    {0x20, "get_joint_config", Direction::kToBoard, 1, 1, 1, kGetJointConfigFieldNames},
    {0x21, "joint_config", Direction::kBoth, 53, 100, 32, kJointConfigFieldNames},
    {0x22, "save_config", Direction::kToBoard, 0, 0, 0, kSaveConfigFieldNames},
    {0x23, "restore_defaults", Direction::kToBoard, 0, 0, 0, kRestoreDefaultsFieldNames},
    {0x30, "telemetry", Direction::kToHost, 12, 269, 18, kTelemetryFieldNames},
    {0x31, "servo_health", Direction::kToHost, 1, 225, 7, kServoHealthFieldNames},
    {0x32, "get_link_stats", Direction::kToBoard, 0, 0, 0, kGetLinkStatsFieldNames},
    {0x33, "link_stats", Direction::kToHost, 61, 413, 23, kLinkStatsFieldNames},
    {0x40, "lift_home", Direction::kToBoard, 1, 1, 1, kLiftHomeFieldNames},
    {0x41, "get_lift_status", Direction::kToBoard, 0, 0, 0, kGetLiftStatusFieldNames},
    {0x42, "lift_status", Direction::kToHost, 1, 15, 5, kLiftStatusFieldNames},
    {0x50, "bus_exchange", Direction::kToBoard, 7, 65, 2, kBusExchangeFieldNames},
    {0x51, "bus_reply", Direction::kToHost, 6, 134, 5, kBusReplyFieldNames},
    {0x60, "set_tick_rate", Direction::kToBoard, 4, 4, 1, kSetTickRateFieldNames},
};
constexpr size_t kMessageCount = 27;

constexpr const MessageMeta* find_message(uint8_t id) {
  for (const MessageMeta& meta : kMessages) {
    if (meta.id == id) return &meta;
  }
  return nullptr;
}

}  // namespace proto
}  // namespace aha
