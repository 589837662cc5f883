#include "app_config.hpp"

#include <math.h>
#include <string.h>

#include "fmath.hpp"
#include "role_defaults.hpp"

namespace aha {
namespace app {

namespace {

using proto::ErrorCode;
using proto::JointMode;
using proto::Verdict;

using control::kPi;

static_assert(control::kCountsPerTurn == proto::kCountsPerTurn,
              "the control core and the schema agree on the encoder");
using role_defaults::kCountsPerRad;

Verdict reject(ErrorCode code, uint8_t field, uint8_t index = proto::kNoField) {
  return Verdict{code, field, index};
}

void set_name(char (&out)[kNameBytes], const char* name) {
  size_t n = strlen(name);
  if (n > kNameBytes - 1) n = kNameBytes - 1;
  memcpy(out, name, n);
  out[n] = '\0';
}

void make_joint(const role_defaults::JointDefaults& d, JointEntry& e) {
  memset(&e, 0, sizeof e);
  set_name(e.name, d.name);
  e.cfg = d.cfg;
}

template <size_t N>
void fill(const role_defaults::JointDefaults (&defs)[N], JointTable& out) {
  out.count = static_cast<uint8_t>(N);
  for (size_t i = 0; i < N; ++i) make_joint(defs[i], out.joints[i]);
}

bool in_range(float x, float lo, float hi) { return x >= lo && x <= hi; }

// ---- record helpers ---------------------------------------------------------------

void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v & 0xFFu);
  p[1] = static_cast<uint8_t>(v >> 8);
}
void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>((v >> (8 * i)) & 0xFFu);
}
uint16_t get_u16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (p[1] << 8));
}
uint32_t get_u32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}

size_t bounded_len(const char* s, size_t max) {
  size_t n = 0;
  while (n < max && s[n] != '\0') ++n;
  return n;
}

// Writes the body (per joint: name, payload) to any byte sink.
template <class Sink>
bool write_body(const JointTable& t, Sink& sink) {
  for (uint8_t j = 0; j < t.count && j < kMaxJoints; ++j) {
    const JointEntry& e = t.joints[j];
    const size_t n = bounded_len(e.name, kNameBytes - 1);
    if (!sink.put(static_cast<uint8_t>(n))) return false;
    for (size_t i = 0; i < n; ++i) {
      if (!sink.put(static_cast<uint8_t>(e.name[i]))) return false;
    }
    uint8_t payload[proto::JointConfig::kMaxPayload];
    size_t size = 0;
    if (!proto::encode_payload(e.cfg, payload, sizeof payload, size)) return false;
    if (!sink.put(static_cast<uint8_t>(size))) return false;
    for (size_t i = 0; i < size; ++i) {
      if (!sink.put(payload[i])) return false;
    }
  }
  return true;
}

class CrcSink {
 public:
  bool put(uint8_t b) {
    state_ = proto::crc32_update(state_, b);
    return true;
  }
  uint32_t value() const { return proto::crc32_final(state_); }

 private:
  uint32_t state_ = proto::kCrc32Init;
};

bool printable_name(const uint8_t* p, size_t n) {
  if (n == 0) return false;
  for (size_t i = 0; i < n; ++i) {
    if (p[i] < 0x20 || p[i] > 0x7E) return false;
  }
  return true;
}

// Newer than, with wrap-around (serial number arithmetic).
bool newer(uint32_t a, uint32_t b) { return static_cast<int32_t>(a - b) > 0; }

}  // namespace

uint8_t JointTable::servo_count() const {
  unsigned n = 0;
  for (uint8_t j = 0; j < count && j < kMaxJoints; ++j) n += joints[j].cfg.motors_count;
  return static_cast<uint8_t>(n);
}

void default_table(proto::BoardRole role, JointTable& out) {
  memset(&out, 0, sizeof out);
  switch (role) {
    case proto::BoardRole::kArm:
      fill(role_defaults::kArmJoints, out);
      break;
    case proto::BoardRole::kHead:
      fill(role_defaults::kHeadJoints, out);
      break;
    case proto::BoardRole::kLift:
      static_assert(role_defaults::kLiftJointsCount == 0, "the lift has no servo joints");
      out.count = 0;  // its stepper axes are not servo joints
      break;
  }
}

void fallback_name(uint8_t index, char (&out)[kNameBytes]) {
  set_name(out, "joint");
  const size_t n = strlen(out);
  out[n] = static_cast<char>('0' + (index % 10u));
  out[n + 1] = '\0';
}

int16_t offset_counts(float offset_rad) {
  const float c = floorf(offset_rad * kCountsPerRad + 0.5f);
  int32_t k = static_cast<int32_t>(c) % proto::kCountsPerTurn;
  if (k < 0) k += proto::kCountsPerTurn;
  return static_cast<int16_t>(k);
}

int32_t at_target_counts(const proto::JointConfig& c) {
  if (c.mode == JointMode::kServoPosition) return proto::kAtTargetCountsLonePosition;
  return c.counter_drive_enable ? proto::kAtTargetCounts : proto::kAtTargetCountsLonePwm;
}

uint32_t ticks_for(uint32_t interval_us, uint32_t tick_period_us, uint32_t lo, uint32_t hi) {
  const uint32_t p = tick_period_us == 0 ? 1u : tick_period_us;
  const uint32_t n = static_cast<uint32_t>((static_cast<uint64_t>(interval_us) + p / 2u) / p);
  return n < lo ? lo : (n > hi ? hi : n);
}

uint32_t dither_ticks(const proto::JointConfig& c, uint32_t tick_period_us) {
  // An even count of ticks: an odd one holds one sign a tick longer (a bias, not a dither).
  const uint32_t us = static_cast<uint32_t>(c.dither_period) * kReferenceTickUs;
  const uint32_t half = control::Dither::kMaxPeriod / 2u;
  return 2u * ticks_for(us, 2u * tick_period_us, 1u, half);
}

Verdict to_control(const proto::JointConfig& c, uint32_t tick_period_us,
                   control::JointConfig& out) {
  namespace f = jc_field;
  if (c.mode == JointMode::kStepper) return reject(ErrorCode::kNotSupported, f::kMode);
  if (c.motors_count < 1 || c.motors_count > control::kMaxMotors) {
    return reject(ErrorCode::kOutOfRange, f::kMotors);
  }
  if (c.u_max <= 0) return reject(ErrorCode::kOutOfRange, f::kUMax);

  const bool pwm = c.mode == JointMode::kPwmPid;
  // Compensation only exists in PWM mode; in position mode the servo closes the loop.
  const bool counter_drive = pwm && c.counter_drive_enable;
  const bool dither = pwm && c.dither_enable;
  if (counter_drive) {
    if (c.motors_count < 2) return reject(ErrorCode::kInconsistent, f::kCounterDrive);
    int sum = 0;
    for (uint8_t i = 0; i < c.motors_count; ++i) sum += static_cast<int>(c.motors[i].bias);
    if (sum != 0) return reject(ErrorCode::kInconsistent, f::kBias);
  }
  const int rest = (counter_drive ? c.u_b : 0) + (dither ? c.u_s : 0);
  if (rest > c.u_max) return reject(ErrorCode::kInconsistent, f::kUMax);
  // An adapting dither climbs from u_s to at most u_s_max, and never so far that a motor
  // at rest saturates (the preload and the dither would be lost).
  const bool adapt = dither && c.dither_adapt;
  const int headroom = c.u_max - (counter_drive ? c.u_b : 0);
  const int wanted = c.u_s_max > c.u_s ? c.u_s_max : c.u_s;
  const int ceiling = wanted < headroom ? wanted : headroom;

  // Everything below works in the servo-shaft frame.
  const float r = c.ratio;
  if (!(r > 0.0f)) return reject(ErrorCode::kOutOfRange, f::kRatio);
  const float q_min = c.q_min * r;
  const float q_max = c.q_max * r;
  if (!in_range(q_min, -kPi, kPi)) return reject(ErrorCode::kOutOfRange, f::kQMin);
  if (!in_range(q_max, -kPi, kPi)) return reject(ErrorCode::kOutOfRange, f::kQMax);
  if (!(q_min < q_max)) return reject(ErrorCode::kInconsistent, f::kQMin);
  const float v_max = c.v_r * r;
  const float a_max = c.a_r * r;
  if (!in_range(v_max, control::Trapezoid::kMinVelocity, control::Trapezoid::kMaxVelocity)) {
    return reject(ErrorCode::kOutOfRange, f::kVr);
  }
  if (!in_range(a_max, control::Trapezoid::kMinAccel, control::Trapezoid::kMaxAccel)) {
    return reject(ErrorCode::kOutOfRange, f::kAr);
  }
  const float kp = c.kp / r;
  const float ki = c.ki / r;
  const float kd = c.kd / r;
  const float kp_near = c.kp_near / r;
  const float near_band = c.near_band * r;
  if (near_band > control::Pid::kMaxBand) return reject(ErrorCode::kOutOfRange, f::kNearBand);
  if (kp > control::Pid::kMaxGain) return reject(ErrorCode::kOutOfRange, f::kKp);
  if (ki > control::Pid::kMaxGain) return reject(ErrorCode::kOutOfRange, f::kKi);
  if (kd > control::Pid::kMaxGain) return reject(ErrorCode::kOutOfRange, f::kKd);

  const float period_s = static_cast<float>(tick_period_us) * 1.0e-6f;
  control::JointConfig k = control::JointController::default_config();
  k.period_s = period_s;
  k.q_min = q_min;
  k.q_max = q_max;
  k.v_max = v_max;
  k.a_max = a_max;
  k.gains = control::PidGains{kp, ki, kd, 2.0f * period_s, near_band, kp_near, c.near_stepped};
  k.i_max = static_cast<float>(c.i_max);
  k.u_max = static_cast<float>(c.u_max);
  k.u_bias = static_cast<float>(c.u_b);
  k.u_dither = static_cast<float>(c.u_s);
  k.dither_period = static_cast<uint8_t>(dither_ticks(c, tick_period_us));
  k.n_motors = c.motors_count;
  for (uint8_t i = 0; i < control::kMaxMotors; ++i) {
    const bool used = i < c.motors_count;
    k.mount[i] = used ? static_cast<int8_t>(c.motors[i].mount) : int8_t{0};
    k.bias[i] = used && counter_drive ? static_cast<int8_t>(c.motors[i].bias) : int8_t{0};
    k.offset_counts[i] = used ? offset_counts(c.motors[i].offset) : int16_t{0};
  }
  k.spread_limit_counts = control::JointSensor::kDefaultSpreadLimit;
  k.dither_on = dither;
  k.counter_drive_on = counter_drive;
  k.stiction_adapt = adapt;
  k.stiction.ceiling = static_cast<float>(ceiling);
  if (k.stiction.floor > k.stiction.ceiling) k.stiction.floor = k.stiction.ceiling;
  // The stall watch sees the PID output in PWM and the position in encoder counts.
  // stall_pwm 0 or stall_ms 0 turns the watch off.
  if (c.stall_ms > 0) {
    k.stall.effort_pwm = static_cast<float>(c.stall_pwm);
    k.stall.time_s = static_cast<float>(c.stall_ms) * 1.0e-3f;
  } else {
    k.stall.effort_pwm = 0.0f;
  }
  if (control::JointController::validate(k) != control::Status::Ok) {
    return reject(ErrorCode::kInconsistent, proto::kNoField);
  }
  out = k;
  return proto::kAccepted;
}

Verdict check_table(const JointTable& t, uint32_t tick_period_us, uint8_t* bad_joint) {
  if (t.count > kMaxJoints) {
    if (bad_joint != nullptr) *bad_joint = 0;
    return reject(ErrorCode::kBadJoint, jc_field::kJoint);
  }
  unsigned servos = 0;
  for (uint8_t j = 0; j < t.count; ++j) {
    if (bad_joint != nullptr) *bad_joint = j;
    const proto::JointConfig& c = t.joints[j].cfg;
    if (c.joint != j) return reject(ErrorCode::kBadJoint, jc_field::kJoint);
    Verdict v = proto::validate(c);
    if (!v.ok()) return v;
    control::JointConfig scratch;
    v = to_control(c, tick_period_us, scratch);
    if (!v.ok()) return v;
    servos += c.motors_count;
    if (servos > kMaxBoardServos) return reject(ErrorCode::kOutOfRange, jc_field::kMotors);
    for (uint8_t i = 0; i < c.motors_count; ++i) {
      const uint8_t id = c.motors[i].servo_id;
      for (uint8_t k = 0; k < j; ++k) {
        const proto::JointConfig& o = t.joints[k].cfg;
        for (uint8_t m = 0; m < o.motors_count; ++m) {
          if (o.motors[m].servo_id == id) {
            return reject(ErrorCode::kInconsistent, jc_field::kServoId, i);
          }
        }
      }
    }
  }
  return proto::kAccepted;
}

const char* record_status_name(RecordStatus s) {
  switch (s) {
    case RecordStatus::kOk: return "ok";
    case RecordStatus::kEmpty: return "empty";
    case RecordStatus::kCorrupt: return "corrupt";
    case RecordStatus::kOldFormat: return "old format";
    case RecordStatus::kWrongRole: return "other role";
    case RecordStatus::kInvalid: return "invalid";
  }
  return "?";
}

size_t encode_record(const JointTable& t, proto::BoardRole role, uint32_t sequence,
                     uint8_t* out, size_t capacity) {
  if (out == nullptr || capacity < kRecordHeaderBytes + 4 || t.count > kMaxJoints) return 0;
  proto::BufferSink body(out + kRecordHeaderBytes, capacity - kRecordHeaderBytes - 4);
  if (!write_body(t, body)) return 0;
  const size_t len = body.size();
  if (len > 0xFFFFu) return 0;
  put_u32(out, kRecordMagic);
  put_u16(out + 4, kRecordFormat);
  out[6] = static_cast<uint8_t>(role);
  out[7] = t.count;
  put_u32(out + 8, sequence);
  put_u16(out + 12, static_cast<uint16_t>(len));
  const size_t n = kRecordHeaderBytes + len;
  put_u32(out + n, proto::crc32(out, n));
  return n + 4;
}

RecordStatus decode_record(const uint8_t* data, size_t len, proto::BoardRole role,
                           uint32_t tick_period_us, JointTable& out, uint32_t& sequence) {
  if (data == nullptr || len == 0) return RecordStatus::kEmpty;
  if (len < kRecordHeaderBytes + 4 || get_u32(data) != kRecordMagic) return RecordStatus::kCorrupt;
  if (get_u16(data + 4) != kRecordFormat) return RecordStatus::kOldFormat;
  const size_t body = get_u16(data + 12);
  if (kRecordHeaderBytes + body + 4 > len) return RecordStatus::kCorrupt;
  const size_t n = kRecordHeaderBytes + body;
  if (proto::crc32(data, n) != get_u32(data + n)) return RecordStatus::kCorrupt;
  if (data[6] != static_cast<uint8_t>(role)) return RecordStatus::kWrongRole;
  const uint8_t count = data[7];
  if (count > kMaxJoints) return RecordStatus::kInvalid;

  memset(&out, 0, sizeof out);
  size_t pos = kRecordHeaderBytes;
  for (uint8_t j = 0; j < count; ++j) {
    JointEntry& e = out.joints[j];
    if (pos >= n) return RecordStatus::kInvalid;
    const size_t name_len = data[pos++];
    if (name_len > kNameBytes - 1 || n - pos < name_len) return RecordStatus::kInvalid;
    if (!printable_name(data + pos, name_len)) return RecordStatus::kInvalid;
    memcpy(e.name, data + pos, name_len);
    e.name[name_len] = '\0';
    pos += name_len;
    if (pos >= n) return RecordStatus::kInvalid;
    const size_t size = data[pos++];
    if (n - pos < size) return RecordStatus::kInvalid;
    Verdict v;
    if (!proto::decode_payload(data + pos, size, e.cfg, v)) return RecordStatus::kInvalid;
    pos += size;
  }
  if (pos != n) return RecordStatus::kInvalid;
  out.count = count;
  if (!check_table(out, tick_period_us, nullptr).ok()) return RecordStatus::kInvalid;
  sequence = get_u32(data + 8);
  return RecordStatus::kOk;
}

uint32_t table_digest(const JointTable& t) {
  CrcSink sink;
  (void)sink.put(t.count);
  (void)write_body(t, sink);
  return sink.value();
}

ConfigStore::ConfigStore(Storage& storage)
    : storage_(storage), seq_(0), slot_(0), has_current_(false) {
  memset(buf_, 0, sizeof buf_);
  memset(&scratch_, 0, sizeof scratch_);
}

LoadReport ConfigStore::load(proto::BoardRole role, uint32_t tick_period_us, JointTable& out) {
  LoadReport rep;
  rep.source = ConfigSource::kDefaultsNoRecord;
  rep.slot = 0;
  rep.sequence = 0;
  has_current_ = false;
  bool any_record = false;
  for (uint8_t s = 0; s < Storage::kSlots; ++s) {
    const size_t len = storage_.read(s, buf_, sizeof buf_);
    uint32_t seq = 0;
    const RecordStatus st =
        decode_record(buf_, len > sizeof buf_ ? sizeof buf_ : len, role, tick_period_us,
                      scratch_, seq);
    rep.slot_status[s] = st;
    if (st != RecordStatus::kEmpty) any_record = true;
    if (st == RecordStatus::kOk && (!has_current_ || newer(seq, seq_))) {
      has_current_ = true;
      seq_ = seq;
      slot_ = s;
      out = scratch_;
    }
  }
  if (has_current_) {
    rep.source = ConfigSource::kStored;
    rep.slot = slot_;
    rep.sequence = seq_;
  } else {
    rep.source = any_record ? ConfigSource::kDefaultsFallback : ConfigSource::kDefaultsNoRecord;
    default_table(role, out);
  }
  return rep;
}

bool ConfigStore::save(const JointTable& t, proto::BoardRole role) {
  const uint32_t seq = has_current_ ? seq_ + 1u : 1u;
  // Never the slot holding the current record: a cut write only damages the other one.
  const uint8_t target = has_current_ ? static_cast<uint8_t>((slot_ + 1u) % Storage::kSlots) : 0u;
  const size_t n = encode_record(t, role, seq, buf_, sizeof buf_);
  if (n == 0) return false;
  const uint32_t crc = proto::crc32(buf_, n);
  if (!storage_.write(target, buf_, n)) return false;
  // Read back: the slot becomes current only when it holds exactly what was written.
  memset(buf_, 0, sizeof buf_);
  const size_t got = storage_.read(target, buf_, sizeof buf_);
  if (got != n || proto::crc32(buf_, n) != crc) return false;
  has_current_ = true;
  seq_ = seq;
  slot_ = target;
  return true;
}

}  // namespace app
}  // namespace aha
