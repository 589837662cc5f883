// The simulated servo bus's per-tick exchanges in C++ (see sim_bus.hpp) and its C ABI.
#include "sim_bus.hpp"

#include <math.h>
#include <string.h>

#include <algorithm>
#include <new>

#include "sil_export.hpp"

namespace aha::sil {
namespace {

// sim/control_table.py and sim/feetech.py (checked against them through
// aha_simbus_constants by the tests).
constexpr unsigned kTableSize = 87;
constexpr unsigned kPresentFirst = 56;  // present position
constexpr unsigned kRegWriteFlag = 64;  // first register after the sensor block
constexpr unsigned kGoalTime = 44;      // the PWM register in mode 2
constexpr uint8_t kSyncRead = 0x82;
constexpr uint8_t kSyncWrite = 0x83;
constexpr uint8_t kBroadcast = 0xFE;
constexpr int16_t kNobody = -1;
constexpr int16_t kPython = -2;
constexpr size_t kMaxFastReplies = 256;

uint8_t checksum(const uint8_t* body, size_t n) {
  unsigned sum = 0;
  for (size_t i = 0; i < n; ++i) sum += body[i];
  return static_cast<uint8_t>(~sum & 0xFFu);
}

}  // namespace

SimBus::SimBus(const aha_simbus_mirror& mirror, aha_simbus_transact_fn transact,
               aha_simbus_refresh_fn refresh, void* user, double link_byte_us, int64_t start_us,
               bool fast)
    : m_(mirror), transact_(transact), refresh_(refresh), user_(user), fast_(fast),
      link_byte_us_(link_byte_us), epoch_us_(start_us), clock_us_(start_us) {
  reply_.reserve(1024);
  timeline_.reserve(3 * kMaxFastReplies);
  arrivals_.reserve(kMaxFastReplies);
}

// The same operations, in the same order, as the Python link's write().
bool SimBus::write(const uint8_t* data, size_t len) {
  closed_ += t_;
  transact(data, len);
  const double byte_us = link_byte_us_;
  t_ = static_cast<double>(len) * byte_us;
  arrivals_.clear();
  head_ = 0;
  size_t offset = 0;
  const size_t total = reply_.size();
  for (size_t k = 0; k + 2 < timeline_.size(); k += 3) {
    const double start = timeline_[k + 1];
    const double end = timeline_[k + 2];
    const size_t n = static_cast<size_t>(nearbyint((end - start) / byte_us));
    const size_t begin = std::min(offset, total);
    arrivals_.push_back({start, begin, std::min(offset + n, total) - begin, 0});
    offset += n;
  }
  if (offset < total) arrivals_.push_back({t_, offset, total - offset, 0});
  return true;
}

size_t SimBus::read(uint8_t* out, size_t max, uint32_t timeout_us) {
  size_t got = 0;
  const double byte_us = link_byte_us_;
  const double timeout = static_cast<double>(timeout_us);
  double t = t_;
  while (head_ < arrivals_.size() && got < max) {
    Arrival& a = arrivals_[head_];
    const double due = a.start + static_cast<double>(a.pos) * byte_us;
    const double begin = t >= due ? t : due;
    if (begin - t > timeout) break;
    const size_t take = std::min(max - got, a.size - a.pos);
    if (take > 0) memcpy(out + got, reply_.data() + a.offset + a.pos, take);
    got += take;
    t = begin + static_cast<double>(take) * byte_us;
    if (a.pos + take >= a.size) {
      ++head_;
    } else {
      a.pos += take;
    }
  }
  t_ = got != 0 ? t : t + timeout;
  return got;
}

void SimBus::begin(int64_t t_us) {
  epoch_us_ = std::max(t_us, clock_us_);
  epoch_elapsed_ = elapsed_us();
  compute_due_ = 0;
}

void SimBus::begin_tick(int64_t t_us) {
  begin(t_us);
  compute_due_ = compute_us_;
  start_read_ = true;
}

uint32_t SimBus::clock_now() {
  if (compute_due_ != 0) {
    if (start_read_) {
      start_read_ = false;
    } else {
      epoch_us_ += compute_due_;
      compute_due_ = 0;
    }
  }
  const int64_t now = epoch_us_ + static_cast<int64_t>(elapsed_us() - epoch_elapsed_);
  if (now > clock_us_) clock_us_ = now;
  return static_cast<uint32_t>(clock_us_ & 0xFFFFFFFF);
}

void SimBus::transact(const uint8_t* data, size_t len) {
  reply_.clear();
  timeline_.clear();
  if (fast_ && fast_transact(data, len)) {
    ++fast_count_;
    return;
  }
  transact_(user_, data, len);
}

void SimBus::set_reply(const uint8_t* data, size_t len, const double* timeline, size_t replies) {
  reply_.clear();
  timeline_.clear();
  if (data != nullptr) reply_.assign(data, data + len);
  if (timeline != nullptr) timeline_.assign(timeline, timeline + 3 * replies);
}

// A request that is exactly one well-formed broadcast SYNC_READ of sensor registers or
// SYNC_WRITE of PWM, on a bus where the Python model would take its own inline paths for
// it. Anything else (or any doubt) returns false before touching any state.
bool SimBus::fast_transact(const uint8_t* data, size_t len) {
  if (*m_.supply != *m_.supply_seen) return false;  // the bus samples it first
  if (len < 6 || data[0] != 0xFF || data[1] != 0xFF || data[2] != kBroadcast) return false;
  const size_t length = data[3];
  if (length < 2 || 4 + length != len || checksum(data + 2, len - 3) != data[len - 1]) {
    return false;
  }
  double now = static_cast<double>(len) * *m_.byte_us;  // the request's end
  const uint8_t* params = data + 5;
  const size_t n = length - 2;
  const bool done = data[4] == kSyncRead    ? sync_read(params, n, now)
                    : data[4] == kSyncWrite ? sync_write(params, n)
                                            : false;
  if (done) finish(len, now);
  return done;
}

bool SimBus::sync_read(const uint8_t* params, size_t n, double& now) {
  if (n < 3 || n - 2 > kMaxFastReplies) return false;
  const unsigned address = params[0];
  const unsigned length = params[1];
  const unsigned end = address + length;
  if (length == 0 || address < kPresentFirst || end > kRegWriteFlag) return false;
  bool answered = false;
  for (size_t k = 2; k < n; ++k) {
    const int16_t route = m_.read_route[params[k]];
    if (route == kPython) return false;
    answered = answered || route >= 0;
  }
  // The Python bus encodes the present values first, except on a bus with a fault, where
  // only a servo that answers makes it encode them.
  if ((*m_.any_fault == 0 || answered) && *m_.present_version != *m_.plant_version) {
    refresh_(user_);
    if (*m_.present_version != *m_.plant_version) return false;
  }
  const double byte_us = *m_.byte_us;
  const uint8_t size = static_cast<uint8_t>(length + 2);
  for (size_t k = 2; k < n; ++k) {
    const uint8_t id = params[k];
    const int16_t i = m_.read_route[id];
    if (i < 0) continue;
    const size_t index = static_cast<size_t>(i);
    const uint8_t error = m_.error_bits[index];
    const uint8_t* row = m_.present_rows + index * m_.present_size + (address - kPresentFirst);
    const size_t at = reply_.size();
    reply_.insert(reply_.end(), {0xFF, 0xFF, id, size, error});
    reply_.insert(reply_.end(), row, row + length);
    reply_.push_back(checksum(reply_.data() + at + 2, length + 3));
    const double start = now + m_.delay_us[index];
    const double stop = start + static_cast<double>(length + 6) * byte_us;
    timeline_.insert(timeline_.end(), {static_cast<double>(id), start, stop});
    now = stop;
  }
  return true;
}

bool SimBus::sync_write(const uint8_t* params, size_t n) {
  if (n < 2 || params[0] != kGoalTime || params[1] != 2 || (n - 2) % 3 != 0) return false;
  for (size_t k = 2; k < n; k += 3) {
    if (m_.write_route[params[k]] == kPython) return false;
  }
  for (size_t k = 2; k < n; k += 3) {
    const int16_t i = m_.write_route[params[k]];
    if (i < 0) continue;
    const uint8_t lo = params[k + 1];
    const uint8_t hi = params[k + 2];
    uint8_t* table = m_.tables[i];
    table[kGoalTime] = lo;
    table[kGoalTime + 1] = hi;
    const int pwm = std::min(lo | ((hi & 0x03) << 8), 1000);
    m_.duty[i * m_.duty_stride] = (hi & 0x04) != 0 ? -pwm * 0.001 : pwm * 0.001;
  }
  return true;
}

// The bookkeeping of ServoBus.transact's end: total bus time and the last transaction.
void SimBus::finish(size_t request_bytes, double now) {
  const double total = now + 0.0 * *m_.byte_us;  // now += (len(request) - consumed) * byte_us
  *m_.bus_time_us += total;
  double* tx = m_.last_tx;
  tx[0] = static_cast<double>(request_bytes);
  tx[1] = static_cast<double>(reply_.size());
  tx[2] = total;
  tx[3] = static_cast<double>(timeline_.size() / 3);
  std::copy(timeline_.begin(), timeline_.end(), tx + 4);
  ++*m_.fast_serial;
}

}  // namespace aha::sil

using aha::sil::SimBus;

// Bumped on any change of a signature or struct below.
AHA_EXPORT uint32_t aha_simbus_abi_version(void) { return 2u; }
AHA_EXPORT size_t aha_simbus_mirror_size(void) { return sizeof(aha_simbus_mirror); }

// The register map and instruction codes this file assumes, for the tests:
// table size, first sensor register, end of the sensor block, PWM register, SYNC_READ,
// SYNC_WRITE, broadcast ID, "nobody" route, "Python" route.
AHA_EXPORT size_t aha_simbus_constants(int32_t* out, size_t n) {
  using namespace aha::sil;
  const int32_t v[] = {kTableSize, kPresentFirst, kRegWriteFlag, kGoalTime, kSyncRead,
                       kSyncWrite, kBroadcast,   kNobody,       kPython};
  const size_t m = std::min(n, sizeof v / sizeof v[0]);
  for (size_t i = 0; i < m; ++i) out[i] = v[i];
  return m;
}

// NULL on a missing callback or array. `fast` 0 sends every request to Python (the
// reference path, for the tests).
AHA_EXPORT void* aha_simbus_new(const aha_simbus_mirror* mirror, aha_simbus_transact_fn transact,
                                aha_simbus_refresh_fn refresh, void* user, double link_byte_us,
                                int64_t start_us, uint8_t fast) {
  if (mirror == nullptr || transact == nullptr || refresh == nullptr) return nullptr;
  const aha_simbus_mirror& m = *mirror;
  if (m.read_route == nullptr || m.write_route == nullptr || m.error_bits == nullptr ||
      m.delay_us == nullptr || m.present_rows == nullptr || m.present_version == nullptr ||
      m.plant_version == nullptr || m.supply == nullptr || m.supply_seen == nullptr ||
      m.any_fault == nullptr || m.byte_us == nullptr || m.bus_time_us == nullptr ||
      m.fast_serial == nullptr || m.last_tx == nullptr || m.tables == nullptr ||
      m.duty == nullptr) {
    return nullptr;
  }
  return new (std::nothrow)
      SimBus(m, transact, refresh, user, link_byte_us, start_us, fast != 0);
}

AHA_EXPORT void aha_simbus_free(void* h) { delete static_cast<SimBus*>(h); }

AHA_EXPORT void aha_simbus_set_reply(void* h, const uint8_t* data, size_t len,
                                     const double* timeline, size_t replies) {
  if (h != nullptr) static_cast<SimBus*>(h)->set_reply(data, len, timeline, replies);
}

// One request through the bus (fast path or Python); copies up to `max` reply bytes and
// up to `max_replies` (id, start, end) triples; returns the reply length, and the number
// of replies in *replies.
AHA_EXPORT size_t aha_simbus_transact(void* h, const uint8_t* data, size_t len, uint8_t* out,
                                      size_t max, double* timeline, size_t max_replies,
                                      size_t* replies) {
  if (h == nullptr) return 0;
  SimBus& bus = *static_cast<SimBus*>(h);
  bus.transact(data, len);
  const std::vector<uint8_t>& r = bus.reply();
  const std::vector<double>& t = bus.timeline();
  const size_t count = t.size() / 3;
  if (!r.empty() && out != nullptr) memcpy(out, r.data(), std::min(max, r.size()));
  if (count != 0 && timeline != nullptr) {
    memcpy(timeline, t.data(), std::min(count, max_replies) * 3 * sizeof(double));
  }
  if (replies != nullptr) *replies = count;
  return r.size();
}

AHA_EXPORT uint8_t aha_simbus_write(void* h, const uint8_t* data, size_t len) {
  return h != nullptr && static_cast<SimBus*>(h)->write(data, len) ? 1u : 0u;
}

AHA_EXPORT size_t aha_simbus_read(void* h, uint8_t* out, size_t max, uint32_t timeout_us) {
  return h == nullptr ? 0 : static_cast<SimBus*>(h)->read(out, max, timeout_us);
}

AHA_EXPORT void aha_simbus_flush(void* h) {
  if (h != nullptr) static_cast<SimBus*>(h)->flush();
}

AHA_EXPORT void aha_simbus_begin(void* h, int64_t t_us) {
  if (h != nullptr) static_cast<SimBus*>(h)->begin(t_us);
}

AHA_EXPORT void aha_simbus_begin_tick(void* h, int64_t t_us) {
  if (h != nullptr) static_cast<SimBus*>(h)->begin_tick(t_us);
}

// The firmware's estimated compute time per tick, charged by begin_tick (0: none).
AHA_EXPORT void aha_simbus_set_compute_us(void* h, uint32_t us) {
  if (h != nullptr) static_cast<SimBus*>(h)->set_compute_us(us);
}

AHA_EXPORT uint32_t aha_simbus_clock_now(void* h) {
  return h == nullptr ? 0u : static_cast<SimBus*>(h)->clock_now();
}

AHA_EXPORT double aha_simbus_elapsed_us(void* h) {
  return h == nullptr ? 0.0 : static_cast<SimBus*>(h)->elapsed_us();
}

AHA_EXPORT uint64_t aha_simbus_fast_count(void* h) {
  return h == nullptr ? 0u : static_cast<SimBus*>(h)->fast_count();
}
