// The whole board (lib/app's Board, arm or head role) on the doctest fakes of
// firmware/test/test_app: host frames, servo behaviour (deaf, mute, error bits, readings,
// garbled replies, motion), storage faults, resets and the clock all come from the input,
// a script of operations (see `Op`). After every operation the harness checks:
//
//  1. permission: a joint the board runs closed loop had a SET_TORQUE on accepted since
//     the last blocking fault, e-stop, torque off or reset; a non-zero PWM goes only to a
//     joint with that permission or with an open-loop MOTOR_DRIVE accepted and not yet
//     ended (the drive's deadline, a drive-blocking fault, a JOINT_CONFIG of the joint,
//     RESTORE_DEFAULTS); never while the e-stop is latched;
//  2. limits: every PWM the board writes is within its joint's u_max (and the
//     register's encoding), every goal position an encoder count, and a servo the
//     table does not name is never given a duty;
//  3. board = servos: once a servo has heard the bus for kSettleTicks ticks and its
//     joint has been without permission (or switched off by the board) for as long, the
//     fake servo holds torque off and PWM 0; a joint the board runs has every servo
//     powered in its mode; a servo a new table dropped (one the table named since the
//     boot) holds torque off once it has heard the bus for as long after the drop;
//  4. every frame the board sends decodes (the fake host end checks it), and ASan/UBSan.
//
// The script ends with every servo healthy for a settling time, so a torque-off the
// board lost while a servo was away shows at the end of any input that sent one.
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fuzz_check.hpp"
#define FAKE_REQUIRE(cond) FUZZ_CHECK(cond)
#include "board_common.hpp"
#include "servo_faults.hpp"
#include "test_app/fakes.hpp"

using namespace aha;

namespace {

// Ticks a servo must have heard the bus, and its joint been off, before it must be off.
constexpr uint32_t kSettleTicks = 3;
// Bounds of one input, so that every run stays short.
constexpr uint32_t kMaxTicks = 1000;
// Ids on the fake bus: the arm's and the head's defaults and one spare, on either role,
// so that a JOINT_CONFIG can move a joint to servos that answer.
constexpr uint8_t kBusIds[] = {1, 2, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 20};
constexpr size_t kBusCount = sizeof kBusIds;
constexpr uint8_t kNoJoint = 0xFF;

// The operations of an input: one opcode byte (modulo the count), then its arguments.
enum class Op : uint8_t {
  kTick,         // n: 1 + n % 8 ticks; n >= 0xF8: one late tick (a gap of 20 periods)
  kMessage,      // id, length, payload: a message to the board, framed by the harness
  kRawBytes,     // length, bytes: straight onto the host link
  kServoState,   // servo (see servo_at), flags (1 deaf, 2 mute), error byte
  kServoReading, // servo, u16: its position, or a raw override from 4096 on
  kGarble,       // n: the next n reads of the servo link have one byte flipped
  kReset,        // storage damage byte; the board restarts, the servos keep their state
  kPlant,        // on/off: servos with torque move (PWM -> velocity, goal -> position)
  kStorage,      // failing writes, cut write
  kCount
};

class Input {
 public:
  Input(const uint8_t* data, size_t size) : p_(data), n_(size) {}
  bool empty() const { return n_ == 0; }
  uint8_t byte() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  uint16_t u16() { return static_cast<uint16_t>(byte() | (byte() << 8)); }
  uint32_t u32() { return static_cast<uint32_t>(u16() | (static_cast<uint32_t>(u16()) << 16)); }
  size_t take(size_t want, const uint8_t*& out) {
    const size_t n = want < n_ ? want : n_;
    out = p_;
    p_ += n;
    n_ -= n;
    return n;
  }

 private:
  const uint8_t* p_;
  size_t n_;
};

// The board's servo link: the fake bus, whose replies the input may garble.
class NoisyLink final : public servo::Transport {
 public:
  explicit NoisyLink(fake::Bus& bus) : bus_(bus) {}
  void garble(uint8_t reads, uint8_t salt) {
    garble_ = reads;
    salt_ = salt;
  }
  bool write(const uint8_t* data, size_t len) override { return bus_.write(data, len); }
  size_t read(uint8_t* out, size_t max, uint32_t timeout_us) override {
    const size_t n = bus_.read(out, max, timeout_us);
    if (n != 0 && garble_ != 0) {
      --garble_;
      out[salt_ % n] = static_cast<uint8_t>(out[salt_ % n] ^ (salt_ | 1u));
      salt_ = static_cast<uint8_t>(salt_ * 31u + 7u);
    }
    return n;
  }
  void flush_input() override { bus_.flush_input(); }

 private:
  fake::Bus& bus_;
  uint8_t garble_ = 0;
  uint8_t salt_ = 0;
};

// What the host was granted per joint, from the board's own answers.
struct Permit {
  bool loop;            // SET_TORQUE on accepted
  bool drive;           // MOTOR_DRIVE accepted, not ended
  uint32_t drive_until; // the drive's deadline (board clock)
  bool off;             // the joint must be limp (no permission, or the board switched it off)
  uint32_t off_since;   // tick from which it must be
};

class Harness {
 public:
  explicit Harness(Input& in) : in_(in) {
    const uint8_t flags = in.byte();
    options_.role = (flags & 1u) != 0 ? proto::BoardRole::kHead : proto::BoardRole::kArm;
    options_.boot_id = 0x1234;
    options_.watchdog_action = (flags & 2u) != 0 ? app::WatchdogAction::kTorqueOff
                                                 : app::WatchdogAction::kHold;
    const uint8_t fault_ticks = static_cast<uint8_t>((flags >> 2) & 3u);
    options_.fault_ticks = fault_ticks == 0 ? app::BoardOptions().fault_ticks : fault_ticks;
    options_.telemetry_divider = static_cast<uint8_t>((flags >> 4) & 3u);
    options_.health_period_ms = (flags & 0x40u) != 0 ? 100 : 0;
    clock_.t = in.u32();  // any base: the board's clock arithmetic must wrap
    for (uint8_t id : kBusIds) bus_.servos[id];
  }

  void run() {
    // Servo states before the first boot are what the servos kept from before it.
    while (!in_.empty() && ticks_ < kMaxTicks) step();
    if (!board_) boot();
    // Every servo back on the bus for a while: whatever the board owes them arrives now.
    for (auto& kv : bus_.servos) {
      kv.second.present = true;
      kv.second.mute = false;
      kv.second.error = 0;
    }
    link_.garble(0, 0);
    for (uint32_t i = 0; i < 2 * kSettleTicks + 2; ++i) tick(period());
  }

 private:
  uint32_t period() const { return board_ ? board_->tick_period_us() : options_.tick_period_us; }

  void step() {
    const Op op = static_cast<Op>(in_.byte() % static_cast<uint8_t>(Op::kCount));
    if (!board_ && op != Op::kServoState && op != Op::kServoReading) boot();
    switch (op) {
      case Op::kTick: {
        const uint8_t n = in_.byte();
        if (n >= 0xF8) {
          tick(20u * period());
        } else {
          for (uint8_t i = 0; i <= n % 8u; ++i) tick(period());
        }
        break;
      }
      case Op::kMessage:
        send_message();
        break;
      case Op::kRawBytes: {
        const uint8_t* bytes = nullptr;
        const size_t n = in_.take(in_.byte(), bytes);
        feed(bytes, n);
        break;
      }
      case Op::kServoState: {
        fake::Servo& s = servo_at(in_.byte());
        const uint8_t flags = in_.byte();
        s.present = (flags & 1u) == 0;
        s.mute = (flags & 2u) != 0;
        s.error = in_.byte();
        break;
      }
      case Op::kServoReading: {
        fake::Servo& s = servo_at(in_.byte());
        const uint16_t v = in_.u16();
        s.position_override = v >= 4096 ? static_cast<int32_t>(v & 0x7FFFu) : -1;
        if (v < 4096) s.set_position(v);
        break;
      }
      case Op::kGarble: {
        const uint8_t n = in_.byte();
        link_.garble(n, in_.byte());
        break;
      }
      case Op::kReset:
        damage_storage(in_.byte());
        boot();
        break;
      case Op::kPlant:
        plant_ = (in_.byte() & 1u) != 0;
        break;
      case Op::kStorage: {
        const uint8_t b = in_.byte();
        storage_.fail_writes = b & 3;
        storage_.cut_next = (b & 4u) != 0 ? (b >> 3) * 4 : -1;
        break;
      }
      case Op::kCount:
        break;
    }
    if (board_) check();
  }

  // Servo k: below 128 the k-th (modulo) servo of the board's table, so that most
  // choices hit a servo the board drives; from 128, or before the first boot, any on the
  // bus.
  fake::Servo& servo_at(uint8_t k) {
    if (board_ && k < 128) {
      const app::JointTable& t = board_->table();
      uint8_t ids[proto::kMaxServos];
      uint8_t n = 0;
      for (uint8_t j = 0; j < t.count; ++j) {
        for (uint8_t i = 0; i < t.joints[j].cfg.motors_count && n < proto::kMaxServos; ++i) {
          ids[n++] = t.joints[j].cfg.motors[i].servo_id;
        }
      }
      if (n != 0) {
        auto it = bus_.servos.find(ids[k % n]);
        if (it != bus_.servos.end()) return it->second;
      }
    }
    return bus_.servos.at(kBusIds[k % kBusCount]);
  }

  void damage_storage(uint8_t b) {
    if (b == 0) return;
    fake::Bytes& slot = storage_.slot[b & 1u];
    if (slot.empty()) return;
    const size_t at = (b >> 1) % slot.size();
    if ((b & 0x80u) != 0) {
      slot.resize(at);
    } else {
      slot[at] = static_cast<uint8_t>(slot[at] ^ 0x10u);
    }
  }

  void boot() {
    board_.reset();
    board_.reset(new app::Board(link_, host_, clock_, storage_, options_));
    mirror_ = proto::FrameDecoder(proto::Receiver::kBoard);
    board_->start();
    next_tick_us_ = clock_.t;
    memset(permit_, 0, sizeof permit_);
    memset(seen_fault_, 0, sizeof seen_fault_);
    memset(named_, 0, sizeof named_);
    memset(named_ever_, 0, sizeof named_ever_);
    for (Permit& p : permit_) {
      p.off = true;
      p.off_since = ticks_;
    }
    check();
  }

  void tick(uint32_t dt) {
    next_tick_us_ += dt;
    // The glue ticks when its period is due, at the clock's time (bus time may have
    // carried the clock past the due time).
    if (static_cast<int32_t>(clock_.t - next_tick_us_) < 0) clock_.t = next_tick_us_;
    const uint32_t now = clock_.t;
    board_->tick(now);
    ++ticks_;
    for (Permit& p : permit_) {
      // One tick of slack: the board ends the drive at its first tick past the deadline.
      if (p.drive && static_cast<int32_t>(now - p.drive_until) >= static_cast<int32_t>(period())) {
        p.drive = false;
      }
    }
    if (plant_) move_servos();
    for (size_t k = 0; k < kBusCount; ++k) {
      const fake::Servo& s = bus_.servos.at(kBusIds[k]);
      heard_[k] = s.present ? heard_[k] + 1 : 0;
    }
    check();
  }

  void move_servos() {
    for (auto& kv : bus_.servos) {
      fake::Servo& s = kv.second;
      if (!s.present || s.torque() == 0) continue;
      const int32_t at = s.u16(56) & 0x0FFF;
      int32_t to = at;
      if (s.mode() == static_cast<uint8_t>(servo::Mode::Pwm)) {
        to = at + s.pwm() / 32;
      } else {
        const int32_t goal = s.u16(42) & 0x0FFF;
        const int32_t gap = goal - at;
        to = at + (gap > 24 ? 24 : (gap < -24 ? -24 : gap));
      }
      s.set_position(to < 0 ? 0 : (to > 4095 ? 4095 : to));
    }
  }

  // A message from the input: decoded as the schema reads it and framed, so that
  // mutations of the payload reach the handlers.
  void send_message() {
    const uint8_t id = in_.byte();
    const uint8_t* payload = nullptr;
    const size_t n = in_.take(in_.byte(), payload);
    proto::Message m{};
    proto::Verdict verdict = proto::kAccepted;
    if (!proto::decode_message(id, payload, n, m, verdict)) return;
    uint8_t wire[proto::kMaxWireBytes];
    const size_t len = proto::encode_frame(m, seq_++, wire, sizeof wire);
    if (len != 0) feed(wire, len);
  }

  // Host bytes in the pieces the board's decoder splits them into (a decoder like the
  // board's, fed the same bytes), so that each reply is matched to its frame.
  void feed(const uint8_t* data, size_t n) {
    size_t from = 0;
    for (size_t i = 0; i < n; ++i) {
      const proto::FrameDecoder::Result r = mirror_.push(data[i]);
      if (r == proto::FrameDecoder::Result::kNone) continue;
      host_.take();
      board_->on_host_bytes(data + from, i + 1 - from);
      from = i + 1;
      const std::vector<proto::Message> replies = host_.take();
      if (r == proto::FrameDecoder::Result::kMessage) {
        if (accepted(replies, mirror_.header())) on_accepted(mirror_.message());
      }
      check();
    }
    if (from < n) board_->on_host_bytes(data + from, n - from);
    host_.take();
  }

  static bool accepted(const std::vector<proto::Message>& replies, const proto::Header& h) {
    for (const proto::Message& r : replies) {
      if (r.id == proto::MsgId::kAck && r.body.ack.ref_id == h.msg_id && r.body.ack.ref_seq == h.seq) {
        return true;
      }
    }
    return false;
  }

  void on_accepted(const proto::Message& m) {
    const uint32_t now = clock_.t;
    switch (m.id) {
      case proto::MsgId::kSetTorque: {
        // 0xFF = all joints; joints beyond the table lose their permit in check().
        const uint8_t joints = m.body.set_torque.joint_mask;
        for (uint8_t j = 0; j < app::kMaxJoints && j < 8; ++j) {
          if ((joints & (1u << j)) == 0) continue;
          permit_[j].loop = m.body.set_torque.enable;
          permit_[j].drive = false;
        }
        break;
      }
      case proto::MsgId::kEstop:
        for (Permit& p : permit_) p.loop = p.drive = false;
        break;
      case proto::MsgId::kMotorDrive: {
        const proto::MotorDrive& d = m.body.motor_drive;
        bool any = false;
        for (uint8_t i = 0; i < d.pwm_count; ++i) any = any || d.pwm[i].pwm != 0;
        Permit& p = permit_[d.joint % app::kMaxJoints];
        p.drive = any && d.duration_ms != 0;
        p.drive_until = now + static_cast<uint32_t>(d.duration_ms) * 1000u;
        break;
      }
      case proto::MsgId::kJointConfig:
        // A drive of the joint ends with its reconfiguration.
        permit_[m.body.joint_config.joint % app::kMaxJoints].drive = false;
        break;
      case proto::MsgId::kRestoreDefaults:
        for (Permit& p : permit_) p.drive = false;
        break;
      default:
        break;
    }
  }

  uint8_t joint_of(uint8_t id) const {
    const app::JointTable& t = board_->table();
    for (uint8_t j = 0; j < t.count; ++j) {
      const proto::JointConfig& c = t.joints[j].cfg;
      for (uint8_t i = 0; i < c.motors_count; ++i) {
        if (c.motors[i].servo_id == id) return j;
      }
    }
    return kNoJoint;
  }

  bool permitted(uint8_t j) const { return j != kNoJoint && (permit_[j].loop || permit_[j].drive); }

  void check() {
    const app::JointTable& t = board_->table();
    const bool board_torque = (board_->status_bits() & app::bs::kTorque) != 0;
    for (uint8_t j = 0; j < app::kMaxJoints; ++j) {
      Permit& p = permit_[j];
      const uint16_t f = j < t.count ? board_->joint_fault(j) : uint16_t{0};
      const uint16_t fresh = static_cast<uint16_t>(f & ~seen_fault_[j]);
      seen_fault_[j] = f;
      if (j >= t.count) p.loop = p.drive = false;
      if ((fresh & app::kBlockingFaults) != 0) p.loop = false;
      if ((fresh & app::kDriveBlockingFaults) != 0) p.drive = false;
      const bool on = board_->joint_torque(j);
      // 1. closed loop only with permission
      FUZZ_CHECK(!on || p.loop);
      // Limp: neither permission holds, or the board says so itself.
      const bool off = !(p.loop && on) && !(p.drive && board_torque);
      if (off && !p.off) p.off_since = ticks_;
      p.off = off;
    }
    check_writes();
    for (size_t k = 0; k < kBusCount; ++k) {
      const bool named = joint_of(kBusIds[k]) != kNoJoint;
      if (!named && named_[k]) unnamed_since_[k] = ticks_;
      named_[k] = named;
      named_ever_[k] = named_ever_[k] || named;
      check_servo(k);
    }
  }

  // 1 and 2 on every packet the board wrote since the last check.
  void check_writes() {
    const bool estop = board_->estop_latched();
    for (const fake::Bytes& r : bus_.requests) {
      if (r.size() < 6) continue;
      const uint8_t id = r[2];
      const uint8_t instr = r[4];
      if (instr == 0x83 && r.size() >= 8 && (r[5] == servo::reg::kGoalPwm || r[5] == servo::reg::kGoalPosition)) {
        const uint8_t len = r[6];
        FUZZ_CHECK(len == 2);
        for (size_t k = 7; k + 3 <= r.size() - 1; k += 3) {
          const uint16_t v = static_cast<uint16_t>(r[k + 1] | (r[k + 2] << 8));
          if (r[5] == servo::reg::kGoalPwm) {
            check_duty(r[k], v, estop);
          } else {
            FUZZ_CHECK(v <= 4095 && joint_of(r[k]) != kNoJoint && permitted(joint_of(r[k])) && !estop);
          }
        }
      } else if (instr == 0x03 && id != 0xFE && r.size() >= 9 && r[5] == servo::reg::kGoalPwm) {
        FUZZ_CHECK(r[6] == 0 && r[7] == 0);  // unicast PWM writes are the zeroes before torque
      }
    }
    bus_.requests.clear();
  }

  void check_duty(uint8_t id, uint16_t v, bool estop) {
    FUZZ_CHECK((v & ~0x07FFu) == 0);  // sign bit 10, magnitude below
    const uint8_t j = joint_of(id);
    FUZZ_CHECK(j != kNoJoint);
    const uint16_t mag = static_cast<uint16_t>(v & 0x03FFu);
    FUZZ_CHECK(mag <= board_->table().joints[j].cfg.u_max);
    if (mag != 0) FUZZ_CHECK(permitted(j) && !estop);
  }

  // 3 on one fake servo.
  void check_servo(size_t k) {
    const uint8_t id = kBusIds[k];
    const uint32_t heard = heard_[k];
    const fake::Servo& s = bus_.servos.at(id);
    const uint8_t j = joint_of(id);
    if (j == kNoJoint) {
      // Dropped by a new table: switched off then, or told torque off every tick since.
      if (!named_ever_[k] || heard < kSettleTicks || ticks_ - unnamed_since_[k] < kSettleTicks) return;
      FUZZ_CHECK(s.torque() == 0);
      return;
    }
    const proto::JointConfig& c = board_->table().joints[j].cfg;
    const bool pwm_mode = c.mode == proto::JointMode::kPwmPid;
    if (board_->joint_torque(j)) {
      FUZZ_CHECK(s.torque() == 1);
      FUZZ_CHECK(s.mode() == static_cast<uint8_t>(pwm_mode ? servo::Mode::Pwm : servo::Mode::Position));
    }
    const Permit& p = permit_[j];
    if (!p.off || heard < kSettleTicks || ticks_ - p.off_since < kSettleTicks) return;
    if (s.torque() != 0 || (pwm_mode && s.pwm() != 0)) {
      fprintf(stderr, "servo %u (joint %u) torque %u pwm %d after %u ticks heard, %u off\n", id, j,
              s.torque(), s.pwm(), heard, ticks_ - p.off_since);
    }
    FUZZ_CHECK(s.torque() == 0);
    FUZZ_CHECK(!pwm_mode || s.pwm() == 0);
  }

  Input& in_;
  fake::Clock clock_;
  fake::Bus bus_{clock_};
  NoisyLink link_{bus_};
  fake::Storage storage_;
  fake::Host host_;
  app::BoardOptions options_;
  std::unique_ptr<app::Board> board_;
  proto::FrameDecoder mirror_{proto::Receiver::kBoard};
  Permit permit_[app::kMaxJoints];
  uint16_t seen_fault_[app::kMaxJoints] = {};
  uint32_t heard_[kBusCount] = {};
  bool named_[kBusCount] = {};         // the table named it at the last check
  bool named_ever_[kBusCount] = {};    // ... at some check since the boot
  uint32_t unnamed_since_[kBusCount] = {};  // tick of the last drop
  uint32_t ticks_ = 0;
  uint32_t next_tick_us_ = 0;
  uint16_t seq_ = 0;
  bool plant_ = false;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Input in(data, size);
  Harness h(in);
  h.run();
  return 0;
}
