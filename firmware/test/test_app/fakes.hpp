// Test doubles for the board application: a fake Feetech bus of STS3215 control tables
// (answers PING, READ, WRITE, SYNC_READ, ignores nothing it should not), a clock that the
// bus advances by the wire time of every byte, a two-slot storage with fault hooks, and a
// host end that encodes requests and decodes the board's frames.
#pragma once

// The board fuzzer (firmware/fuzz) reuses these fakes without doctest: it defines
// FAKE_REQUIRE before including this header.
#ifndef FAKE_REQUIRE
#include <doctest.h>
#define FAKE_REQUIRE REQUIRE
#endif
#include <stdint.h>
#include <string.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "board.hpp"

namespace fake {

using Bytes = std::vector<uint8_t>;
using namespace aha;

struct Clock final : app::Clock {
  uint32_t t = 0;
  uint32_t now_us() override { return t; }
};

struct Servo {
  uint8_t table[128];
  bool present = true;    // answers at all
  bool mute = false;      // hears writes but never replies
  uint8_t error = 0;      // OR-ed into every status byte
  int32_t position_override = -1;  // raw value reported instead of the table's
  Servo() {
    memset(table, 0, sizeof table);
    table[3] = 777 & 0xFF;  // model
    table[4] = 777 >> 8;
    table[55] = 1;          // lock
    set_position(2048);
  }
  void set_position(int32_t raw) {
    table[56] = static_cast<uint8_t>(raw & 0xFF);
    table[57] = static_cast<uint8_t>((raw >> 8) & 0xFF);
  }
  // Torque and signed duty as a servo keeps them over a reset of the board.
  void set_output(bool torque, int duty) {
    const int mag = duty < 0 ? -duty : duty;
    const uint16_t r = static_cast<uint16_t>((mag & 0x3FF) | (duty < 0 ? 0x400 : 0));
    table[40] = torque ? 1 : 0;
    table[44] = static_cast<uint8_t>(r & 0xFF);
    table[45] = static_cast<uint8_t>(r >> 8);
  }
  uint16_t u16(uint8_t addr) const { return static_cast<uint16_t>(table[addr] | (table[addr + 1] << 8)); }
  uint8_t mode() const { return table[33]; }
  uint8_t torque() const { return table[40]; }
  // Signed duty of register 44 (bit 10 = negative).
  int pwm() const {
    const uint16_t r = u16(44);
    const int mag = r & 0x3FF;
    return (r & 0x400) ? -mag : mag;
  }
};

class Bus final : public servo::Transport {
 public:
  explicit Bus(Clock& clock) : clock_(clock) {}

  std::map<uint8_t, Servo> servos;
  std::vector<Bytes> requests;  // every packet written
  uint32_t broadcast_torque_off = 0;

  void add(std::initializer_list<int> ids) {
    for (int id : ids) servos[static_cast<uint8_t>(id)];
  }
  Servo& operator[](int id) { return servos.at(static_cast<uint8_t>(id)); }

  // Joint angle in counts applied to a joint's servos with their mount signs.
  void set_joint(std::initializer_list<int> ids, int counts, bool alternate) {
    int k = 0;
    for (int id : ids) {
      const int sign = (alternate && (k % 2) == 1) ? -1 : 1;
      (*this)[id].set_position(2048 + sign * counts);
      ++k;
    }
  }

  size_t count_instr(uint8_t instr) const {
    size_t n = 0;
    for (const Bytes& r : requests) n += (r.size() > 4 && r[4] == instr) ? 1 : 0;
    return n;
  }

  bool write(const uint8_t* data, size_t len) override {
    clock_.t += static_cast<uint32_t>(len) * 10u;
    pending_.clear();
    size_t i = 0;
    while (i + 6 <= len) {
      if (data[i] != 0xFF || data[i + 1] != 0xFF) {
        ++i;
        continue;
      }
      const size_t n = static_cast<size_t>(data[i + 3]) + 4;
      if (i + n > len) break;
      execute(Bytes(data + i, data + i + n));
      i += n;
    }
    return true;
  }

  size_t read(uint8_t* out, size_t max, uint32_t timeout_us) override {
    if (pending_.empty()) {
      clock_.t += timeout_us;
      return 0;
    }
    const size_t n = max < pending_.size() ? max : pending_.size();
    memcpy(out, pending_.data(), n);
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<long>(n));
    clock_.t += static_cast<uint32_t>(n) * 10u + 20u;
    return n;
  }

  void flush_input() override { pending_.clear(); }

 private:
  void reply(Servo& s, uint8_t id, const uint8_t* data, size_t n) {
    if (!s.present || s.mute) return;
    Bytes p = {0xFF, 0xFF, id, static_cast<uint8_t>(n + 2), s.error};
    p.insert(p.end(), data, data + n);
    unsigned sum = 0;
    for (size_t k = 2; k < p.size(); ++k) sum += p[k];
    p.push_back(static_cast<uint8_t>(~sum & 0xFFu));
    pending_.insert(pending_.end(), p.begin(), p.end());
  }

  void read_block(Servo& s, uint8_t addr, uint8_t len, uint8_t* out) {
    memcpy(out, s.table + addr, len);
    if (s.position_override >= 0 && addr <= 56 && addr + len >= 58) {
      out[56 - addr] = static_cast<uint8_t>(s.position_override & 0xFF);
      out[57 - addr] = static_cast<uint8_t>((s.position_override >> 8) & 0xFF);
    }
  }

  void write_reg(Servo& s, uint8_t addr, const uint8_t* data, size_t n) {
    for (size_t k = 0; k < n && addr + k < sizeof s.table; ++k) {
      const size_t a = addr + k;
      if (a < 40 && s.table[55] == 1 && a != 33) continue;  // EEPROM locked
      if (a == 33 && (s.table[40] != 0 || s.table[55] != 0)) continue;  // mode: torque off, unlocked
      s.table[a] = data[k];
    }
  }

  void execute(const Bytes& p) {
    requests.push_back(p);
    const uint8_t id = p[2];
    const uint8_t instr = p[4];
    const uint8_t* params = p.data() + 5;
    const size_t np = p.size() - 6;
    if (id == 0xFE) {
      if (instr == 0x83 && np >= 2) {  // SYNC_WRITE
        const uint8_t addr = params[0];
        const uint8_t len = params[1];
        for (size_t k = 2; k + 1 + len <= np; k += 1u + len) {
          auto it = servos.find(params[k]);
          if (it != servos.end() && it->second.present) write_reg(it->second, addr, params + k + 1, len);
        }
      } else if (instr == 0x82 && np >= 2) {  // SYNC_READ: replies in request order
        const uint8_t addr = params[0];
        const uint8_t len = params[1];
        for (size_t k = 2; k < np; ++k) {
          auto it = servos.find(params[k]);
          if (it == servos.end()) continue;
          uint8_t block[64];
          read_block(it->second, addr, len, block);
          reply(it->second, params[k], block, len);
        }
      } else if (instr == 0x01) {  // broadcast PING: every servo answers, in id order
        for (auto& kv : servos) reply(kv.second, kv.first, nullptr, 0);
      } else if (instr == 0x03 && np >= 2) {  // broadcast WRITE
        if (params[0] == 40 && params[1] == 0) ++broadcast_torque_off;
        for (auto& kv : servos) {
          if (kv.second.present) write_reg(kv.second, params[0], params + 1, np - 1);
        }
      }
      return;
    }
    auto it = servos.find(id);
    if (it == servos.end()) return;
    Servo& s = it->second;
    if (!s.present) return;
    switch (instr) {
      case 0x01:
        reply(s, id, nullptr, 0);
        break;
      case 0x02: {
        uint8_t block[64];
        read_block(s, params[0], params[1], block);
        reply(s, id, block, params[1]);
        break;
      }
      case 0x03:
        write_reg(s, params[0], params + 1, np - 1);
        reply(s, id, nullptr, 0);
        break;
      default:
        break;
    }
  }

  Clock& clock_;
  Bytes pending_;
};

struct Storage final : app::Storage {
  Bytes slot[2];
  int fail_writes = 0;
  int cut_next = -1;  // keep this many bytes of the next write, then fail
  int writes = 0;
  size_t read(uint8_t s, uint8_t* out, size_t max) override {
    if (s >= 2) return 0;
    const size_t n = slot[s].size() < max ? slot[s].size() : max;
    if (n) memcpy(out, slot[s].data(), n);
    return n;
  }
  bool write(uint8_t s, const uint8_t* data, size_t len) override {
    ++writes;
    if (s >= 2) return false;
    if (fail_writes > 0) {
      --fail_writes;
      return false;
    }
    if (cut_next >= 0) {
      slot[s].assign(data, data + (static_cast<size_t>(cut_next) < len ? static_cast<size_t>(cut_next) : len));
      cut_next = -1;
      return false;
    }
    slot[s].assign(data, data + len);
    return true;
  }
};

// The host end: encodes requests, decodes every frame the board sends.
class Host final : public app::HostSink {
 public:
  std::vector<proto::Message> received;
  Bytes raw;
  uint16_t seq = 0;

  bool write(const uint8_t* data, size_t len) override {
    raw.insert(raw.end(), data, data + len);
    for (size_t i = 0; i < len; ++i) {
      const auto r = decoder_.push(data[i]);
      FAKE_REQUIRE(r != proto::FrameDecoder::Result::kRejected);  // the board sends only valid frames
      if (r == proto::FrameDecoder::Result::kMessage) received.push_back(decoder_.message());
    }
    return true;
  }

  template <class M>
  Bytes frame(const M& msg) {
    uint8_t buf[proto::kMaxWireBytes];
    const size_t n = proto::encode_frame(msg, seq++, buf, sizeof buf);
    FAKE_REQUIRE(n > 0);
    return Bytes(buf, buf + n);
  }

  std::vector<proto::Message> take() {
    std::vector<proto::Message> out;
    out.swap(received);
    return out;
  }

  static size_t count(const std::vector<proto::Message>& v, proto::MsgId id) {
    size_t n = 0;
    for (const auto& m : v) n += m.id == id ? 1 : 0;
    return n;
  }
  static const proto::Message* find(const std::vector<proto::Message>& v, proto::MsgId id) {
    for (const auto& m : v) {
      if (m.id == id) return &m;
    }
    return nullptr;
  }
  static const proto::Message* last(const std::vector<proto::Message>& v, proto::MsgId id) {
    const proto::Message* p = nullptr;
    for (const auto& m : v) {
      if (m.id == id) p = &m;
    }
    return p;
  }
  // A pointer into a temporary would dangle.
  static const proto::Message* find(std::vector<proto::Message>&&, proto::MsgId) = delete;
  static const proto::Message* last(std::vector<proto::Message>&&, proto::MsgId) = delete;
  static bool has_log(const std::vector<proto::Message>& v, const char* needle) {
    for (const auto& m : v) {
      if (m.id == proto::MsgId::kLog && strstr(m.body.log.text, needle) != nullptr) return true;
    }
    return false;
  }

 private:
  proto::FrameDecoder decoder_{proto::Receiver::kHost};
};

// A board of a role on fake hardware, with the default servo ids present.
struct Rig {
  Clock clock;
  Bus bus{clock};
  Storage storage;
  Host host;
  app::BoardOptions options;
  // Heap-held so a test can "reboot" (a new object on the same fakes).
  std::unique_ptr<app::Board> board;

  explicit Rig(proto::BoardRole role = proto::BoardRole::kArm, bool add_servos = true) {
    options.role = role;
    options.boot_id = 0x1234;
    if (add_servos) {
      if (role == proto::BoardRole::kArm) {
        bus.add({4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15});
      } else if (role == proto::BoardRole::kHead) {
        bus.add({1, 2});
      }
    }
  }

  app::Board& make() {
    board.reset(new app::Board(bus, host, clock, storage, options));
    board->start();
    return *board;
  }

  template <class M>
  std::vector<proto::Message> send(const M& msg) {
    host.take();  // only what this message brings back
    const Bytes f = host.frame(msg);
    board->on_host_bytes(f.data(), f.size());
    return host.take();
  }

  // The fake servos hold still whatever they are told, so a joint told to move is a
  // blocked joint, which the stall and tracking watches fault. Tests of other logic make
  // their board with those watches off (as a JOINT_CONFIG would, not behind the board's
  // back); the watches have their own tests.
  app::Board& make_unwatched() {
    app::Board& b = make();
    for (uint8_t j = 0; j < b.table().count; ++j) {
      proto::JointConfig c = b.table().joints[j].cfg;
      c.stall_pwm = 0;
      c.tracking_limit = 0.0f;
      const Bytes f = host.frame(c);
      b.on_host_bytes(f.data(), f.size());
    }
    host.take();
    return b;
  }

  // n ticks at the tick period; the clock never runs backwards.
  void ticks(int n) {
    for (int i = 0; i < n; ++i) {
      next_tick_ += board->tick_period_us();
      if (clock.t < next_tick_) clock.t = next_tick_;
      board->tick(next_tick_);
    }
  }
  uint32_t next_tick_ = 0;
};

inline proto::JointTargets targets(std::initializer_list<std::pair<int, float>> list,
                                   proto::TargetKind kind = proto::TargetKind::kAuto) {
  proto::JointTargets t{};
  t.kind = kind;
  for (const auto& p : list) {
    t.targets[t.targets_count].joint = static_cast<uint8_t>(p.first);
    t.targets[t.targets_count].q_r = p.second;
    ++t.targets_count;
  }
  return t;
}

inline proto::SetTorque torque(uint8_t mask, bool on) {
  proto::SetTorque t{};
  t.joint_mask = mask;
  t.enable = on;
  return t;
}

inline bool is_ack(const std::vector<proto::Message>& v, proto::MsgId ref) {
  const proto::Message* a = Host::find(v, proto::MsgId::kAck);
  return a != nullptr && a->body.ack.ref_id == static_cast<uint8_t>(ref);
}

inline proto::ErrorCode error_code(const std::vector<proto::Message>& v) {
  const proto::Message* e = Host::find(v, proto::MsgId::kError);
  return e == nullptr ? proto::ErrorCode::kNone : e->body.error.code;
}

}  // namespace fake
