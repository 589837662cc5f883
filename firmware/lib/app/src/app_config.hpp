// The board's joint table: the JOINT_CONFIG records as the host sends them, the role
// defaults, their translation to the control core's JointConfig, and the versioned,
// CRC-checked record that persists the table in two storage slots.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "app_interfaces.hpp"
#include "control.hpp"
#include "proto.hpp"

namespace aha {
namespace app {

constexpr size_t kMaxJoints = proto::kMaxJoints;
constexpr size_t kMaxBoardServos = proto::kMaxServos;
constexpr size_t kNameBytes = proto::kMaxNameLen + 1;

// Flattened field indices of JOINT_CONFIG (schema order, records flattened), for ERROR.
namespace jc_field {
constexpr uint8_t kJoint = 0;
constexpr uint8_t kMode = 1;
constexpr uint8_t kMotors = 2;
constexpr uint8_t kServoId = 3;
constexpr uint8_t kMount = 4;
constexpr uint8_t kBias = 5;
constexpr uint8_t kOffset = 6;
constexpr uint8_t kRatio = 7;
constexpr uint8_t kQMin = 8;
constexpr uint8_t kQMax = 9;
constexpr uint8_t kKp = 10;
constexpr uint8_t kKi = 11;
constexpr uint8_t kKd = 12;
constexpr uint8_t kIMax = 13;
constexpr uint8_t kUb = 14;
constexpr uint8_t kUs = 15;
constexpr uint8_t kDitherPeriod = 16;
constexpr uint8_t kDitherEnable = 17;
constexpr uint8_t kCounterDrive = 18;
constexpr uint8_t kVr = 19;
constexpr uint8_t kAr = 20;
constexpr uint8_t kUMax = 21;
constexpr uint8_t kKpNear = 22;
constexpr uint8_t kNearBand = 23;
constexpr uint8_t kNearStepped = 24;
constexpr uint8_t kDitherAdapt = 25;
constexpr uint8_t kUsMax = 26;
constexpr uint8_t kStallPwm = 27;
constexpr uint8_t kStallMs = 28;
constexpr uint8_t kTrackingLimit = 29;
constexpr uint8_t kTrackingMs = 30;
constexpr uint8_t kLimitMargin = 31;
}  // namespace jc_field

// The same for MOTOR_DRIVE.
namespace md_field {
constexpr uint8_t kJoint = 0;
constexpr uint8_t kPwm = 1;
constexpr uint8_t kPwmPwm = 2;
constexpr uint8_t kDurationMs = 3;
}  // namespace md_field

struct JointEntry {
  char name[kNameBytes];
  proto::JointConfig cfg;  // exactly what GET_JOINT_CONFIG reports
};

struct JointTable {
  uint8_t count;
  JointEntry joints[kMaxJoints];
  uint8_t servo_count() const;
};

// Default table of a role: the layout of protocol/boards.toml (generated into
// role_defaults.hpp), the one sim/spec.py reads. The lift has no servo joints.
void default_table(proto::BoardRole role, JointTable& out);

// Default joint name for an index beyond the role's table ("joint6").
void fallback_name(uint8_t index, char (&out)[kNameBytes]);

// The checks the schema validator cannot make for one joint on its own, and the
// translation to the control core (which works in the servo-shaft frame: q_servo =
// ratio * q_joint). Returns kAccepted and fills `out`, or the verdict for ERROR.
proto::Verdict to_control(const proto::JointConfig& c, uint32_t tick_period_us,
                          control::JointConfig& out);

// The whole number of ticks nearest to `interval_us` at this tick period, within
// [lo, hi]: how a time in the configuration becomes a count at configuration time.
uint32_t ticks_for(uint32_t interval_us, uint32_t tick_period_us, uint32_t lo, uint32_t hi);

// The dither period in this board's ticks. JOINT_CONFIG's dither_period counts ticks of
// the 15 ms reference tick (the wire stays as it was, and at 15 ms nothing changes), so a
// tick rate change keeps the dither's period in seconds (to the nearest even tick count,
// so the dither stays symmetric: 30 ms is 2 ticks at 15 ms, 4 at 10 ms, 6 at 5 ms).
uint32_t dither_ticks(const proto::JointConfig& c, uint32_t tick_period_us);
constexpr uint32_t kReferenceTickUs = 15000;

// Offset (servo shaft angle at joint zero, rad) as a raw encoder count 0..4095.
int16_t offset_counts(float offset_rad);

// The joint's at_target band, motor-shaft counts (the schema's conventions, which the
// host's default move tolerance uses too): counter-driven, a lone servo under the board's
// PID, or a servo in its own position loop. Counter-drive counts only in PWM mode.
int32_t at_target_counts(const proto::JointConfig& c);

// Whole-table checks: every joint valid (to_control), indices in order, no servo id used
// twice on the board, at most kMaxBoardServos servos. Field/index of the verdict refer to
// the JOINT_CONFIG of joint `*bad_joint`.
proto::Verdict check_table(const JointTable& t, uint32_t tick_period_us, uint8_t* bad_joint);

// ---- Persistent record ------------------------------------------------------------
//
//   0  u32 magic "AHAC"      4 u16 format (kRecordFormat)   6 u8 role   7 u8 joints
//   8  u32 sequence         12 u16 body length L
//  14  body: per joint: u8 name length, name, u8 payload length, JOINT_CONFIG payload
//  14+L u32 CRC-32/ISO-HDLC over bytes 0 .. 14+L-1
// The JOINT_CONFIG payload is the wire payload, so a newer firmware (whose schema can
// only append fields with defaults) still reads an older record.

constexpr uint32_t kRecordMagic = 0x43414841u;  // "AHAC" little-endian
constexpr uint16_t kRecordFormat = 1;
constexpr size_t kRecordHeaderBytes = 14;
constexpr size_t kRecordMaxBytes = 1024;

enum class RecordStatus : uint8_t {
  kOk = 0,
  kEmpty = 1,      // nothing stored
  kCorrupt = 2,    // bad magic, length or CRC
  kOldFormat = 3,  // another record format version
  kWrongRole = 4,  // written by a board of another role
  kInvalid = 5,    // intact, but a joint fails today's checks
};
const char* record_status_name(RecordStatus s);

size_t encode_record(const JointTable& t, proto::BoardRole role, uint32_t sequence,
                     uint8_t* out, size_t capacity);
RecordStatus decode_record(const uint8_t* data, size_t len, proto::BoardRole role,
                           uint32_t tick_period_us, JointTable& out, uint32_t& sequence);

// Where the running configuration came from.
enum class ConfigSource : uint8_t {
  kStored = 0,            // newest valid record
  kDefaultsNoRecord = 1,  // nothing stored yet (first boot)
  kDefaultsFallback = 2,  // a record exists but none is usable: defaults instead
  kDefaultsRestored = 3,  // RESTORE_DEFAULTS since boot
};

struct LoadReport {
  ConfigSource source;
  RecordStatus slot_status[Storage::kSlots];
  uint8_t slot;       // slot loaded (kStored)
  uint32_t sequence;  // its sequence number
};

// Two-slot store: load takes the valid record with the newest sequence number; save
// writes the other slot, reads it back and only then makes it current. An interrupted
// save therefore never damages the record that was current before.
class ConfigStore {
 public:
  explicit ConfigStore(Storage& storage);

  LoadReport load(proto::BoardRole role, uint32_t tick_period_us, JointTable& out);
  bool save(const JointTable& t, proto::BoardRole role);

  bool has_record() const { return has_current_; }
  uint8_t current_slot() const { return slot_; }
  uint32_t sequence() const { return seq_; }

 private:
  Storage& storage_;
  uint8_t buf_[kRecordMaxBytes];
  JointTable scratch_;
  uint32_t seq_;
  uint8_t slot_;
  bool has_current_;
};

// CRC-32 of the table's record body, to tell whether the running table is the stored one.
uint32_t table_digest(const JointTable& t);

}  // namespace app
}  // namespace aha
