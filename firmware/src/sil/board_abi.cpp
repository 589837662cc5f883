// C ABI over the board application (aha::app::Board) for the host build; loaded through
// ctypes by sim/sil_board.py. Every platform service is a callback into the caller:
// host bytes out, the servo byte link (write / read / flush, no echo), the clock and the
// two storage slots, all with one user context pointer. Handles are opaque heap objects.
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <new>
#include <vector>

#include "board.hpp"
#include "sil_export.hpp"
#include "sim_bus.hpp"

using namespace aha;

extern "C" {

typedef uint8_t (*aha_board_host_write_fn)(void* user, const uint8_t* data, size_t len);
typedef uint8_t (*aha_board_servo_write_fn)(void* user, const uint8_t* data, size_t len);
typedef size_t (*aha_board_servo_read_fn)(void* user, uint8_t* out, size_t max,
                                          uint32_t timeout_us);
typedef void (*aha_board_servo_flush_fn)(void* user);
typedef uint32_t (*aha_board_clock_fn)(void* user);
typedef size_t (*aha_board_storage_read_fn)(void* user, uint8_t slot, uint8_t* out, size_t max);
typedef uint8_t (*aha_board_storage_write_fn)(void* user, uint8_t slot, const uint8_t* data,
                                              size_t len);
// Lift role: one step/dir edge of the current tick (kind 0 step, 1 direction; level: the
// direction pin level; t_ns from the start of the tick), an e-stop cancel (returns the
// pulses of the current tick already output) and the raw switch pin level.
typedef void (*aha_board_lift_edge_fn)(void* user, uint8_t axis, uint8_t kind, uint8_t level,
                                       uint32_t t_ns);
typedef uint32_t (*aha_board_lift_cancel_fn)(void* user, uint8_t axis);
typedef uint8_t (*aha_board_lift_switch_fn)(void* user, uint8_t axis);

// All required except servo_flush.
struct aha_board_callbacks {
  void* user;
  aha_board_host_write_fn host_write;
  aha_board_servo_write_fn servo_write;
  aha_board_servo_read_fn servo_read;
  aha_board_servo_flush_fn servo_flush;
  aha_board_clock_fn clock_now;
  aha_board_storage_read_fn storage_read;
  aha_board_storage_write_fn storage_write;
  aha_board_lift_edge_fn lift_edge;      // the lift callbacks: all three or none
  aha_board_lift_cancel_fn lift_cancel;
  aha_board_lift_switch_fn lift_switch;
};

struct aha_board_options {
  uint8_t role;               // proto::BoardRole: 1 arm, 2 head, 3 lift
  uint8_t watchdog_action;    // 0 hold, 1 torque off
  uint8_t telemetry_divider;  // 0: off until SET_TELEMETRY
  uint8_t fault_ticks;
  uint16_t health_period_ms;
  uint8_t max_retries;        // servo bus
  uint8_t max_sync_silences;
  uint32_t boot_id;
  uint32_t tick_period_us;
  uint32_t watchdog_timeout_us;
  uint32_t reply_timeout_us;  // servo bus
  const char* name;           // NULL: role name
  uint8_t lift_axes;          // lift role: 1 or 2 (0: none)
  uint8_t lift_home_on_start;
};

}  // extern "C"

namespace {

// One adapter per interface: HostSink::write and Transport::write share a signature.
// On a simulated bus in C++ (sil::SimBus) the servo link and the clock are that bus's.
class ServoLink final : public servo::Transport {
 public:
  ServoLink(const aha_board_callbacks& cb, sil::SimBus* bus) : cb_(cb), bus_(bus) {}
  bool write(const uint8_t* data, size_t len) override {
    if (bus_ != nullptr) return bus_->write(data, len);
    return cb_.servo_write(cb_.user, data, len) != 0;
  }
  size_t read(uint8_t* out, size_t max, uint32_t timeout_us) override {
    if (bus_ != nullptr) return bus_->read(out, max, timeout_us);
    const size_t n = cb_.servo_read(cb_.user, out, max, timeout_us);
    return n > max ? max : n;
  }
  void flush_input() override {
    if (bus_ != nullptr) {
      bus_->flush();
    } else if (cb_.servo_flush != nullptr) {
      cb_.servo_flush(cb_.user);
    }
  }

 private:
  const aha_board_callbacks& cb_;
  sil::SimBus* bus_;
};

// Without a host_write callback the bytes wait here for aha_board_host_take() (one call
// per read instead of a callback per frame).
class HostLink final : public app::HostSink {
 public:
  explicit HostLink(const aha_board_callbacks& cb) : cb_(cb) {}
  bool write(const uint8_t* data, size_t len) override {
    if (cb_.host_write == nullptr) {
      pending_.insert(pending_.end(), data, data + len);
      return true;
    }
    return cb_.host_write(cb_.user, data, len) != 0;
  }
  size_t take(uint8_t* out, size_t max) {
    const size_t n = max < pending_.size() ? max : pending_.size();
    if (n == 0) return 0;
    memcpy(out, pending_.data(), n);
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }

 private:
  const aha_board_callbacks& cb_;
  std::vector<uint8_t> pending_;
};

class CallbackClock final : public app::Clock {
 public:
  CallbackClock(const aha_board_callbacks& cb, sil::SimBus* bus) : cb_(cb), bus_(bus) {}
  uint32_t now_us() override { return bus_ != nullptr ? bus_->clock_now() : cb_.clock_now(cb_.user); }

 private:
  const aha_board_callbacks& cb_;
  sil::SimBus* bus_;
};

class CallbackStorage final : public app::Storage {
 public:
  explicit CallbackStorage(const aha_board_callbacks& cb) : cb_(cb) {}
  size_t read(uint8_t slot, uint8_t* out, size_t max) override {
    const size_t n = cb_.storage_read(cb_.user, slot, out, max);
    return n > max ? max : n;
  }
  bool write(uint8_t slot, const uint8_t* data, size_t len) override {
    return cb_.storage_write(cb_.user, slot, data, len) != 0;
  }

 private:
  const aha_board_callbacks& cb_;
};

class CallbackStepDir final : public lift::StepDir {
 public:
  CallbackStepDir(const aha_board_callbacks& cb, uint8_t axis) : cb_(cb), axis_(axis) {}
  void set_direction(bool level, uint32_t at_ns) override {
    level_ = level;
    cb_.lift_edge(cb_.user, axis_, 1u, level ? 1u : 0u, at_ns);
  }
  void step(uint32_t at_ns) override { cb_.lift_edge(cb_.user, axis_, 0u, level_ ? 1u : 0u, at_ns); }
  uint32_t cancel() override { return cb_.lift_cancel(cb_.user, axis_); }

 private:
  const aha_board_callbacks& cb_;
  uint8_t axis_;
  bool level_ = false;
};

class CallbackLift final : public app::LiftIo {
 public:
  CallbackLift(const aha_board_callbacks& cb, uint8_t axes)
      : cb_(cb), n_(axes > 2 ? uint8_t{2} : axes), dirs_{{cb, 0}, {cb, 1}} {}
  uint8_t axis_count() const override { return n_; }
  lift::StepDir& step_dir(uint8_t axis) override { return dirs_[axis % 2]; }
  bool switch_level(uint8_t axis) override { return cb_.lift_switch(cb_.user, axis) != 0; }

 private:
  const aha_board_callbacks& cb_;
  uint8_t n_;
  CallbackStepDir dirs_[2];
};

app::BoardOptions to_options(const aha_board_options& o) {
  app::BoardOptions b;
  b.role = static_cast<proto::BoardRole>(o.role);
  b.name = o.name;
  b.boot_id = o.boot_id;
  b.tick_period_us = o.tick_period_us;
  b.watchdog_timeout_us = o.watchdog_timeout_us;
  b.watchdog_action = o.watchdog_action == 1 ? app::WatchdogAction::kTorqueOff
                                             : app::WatchdogAction::kHold;
  b.telemetry_divider = o.telemetry_divider;
  b.health_period_ms = o.health_period_ms;
  b.fault_ticks = o.fault_ticks;
  if (o.reply_timeout_us != 0) b.bus.reply_timeout_us = o.reply_timeout_us;
  b.bus.max_retries = o.max_retries;
  b.bus.max_sync_silences = o.max_sync_silences == 0 ? uint8_t{1} : o.max_sync_silences;
  b.lift_home_on_start = o.lift_home_on_start != 0;
  return b;
}

// Members in construction order: the board keeps references to the adapters, and they
// to the copy of the callbacks.
struct Handle {
  Handle(const aha_board_callbacks& callbacks, const aha_board_options& options,
         sil::SimBus* sim_bus)
      : cb(callbacks), bus(sim_bus), servo(cb, bus), host(cb), clock(cb, bus), storage(cb),
        lift(cb, cb.lift_edge != nullptr ? options.lift_axes : uint8_t{0}),
        board(servo, host, clock, storage, to_options(options), &lift) {}
  aha_board_callbacks cb;
  sil::SimBus* bus;  // not owned; NULL: the servo link and clock are callbacks
  ServoLink servo;
  HostLink host;
  CallbackClock clock;
  CallbackStorage storage;
  CallbackLift lift;
  app::Board board;
};

app::Board* board_of(void* h) { return h == nullptr ? nullptr : &static_cast<Handle*>(h)->board; }

// Order of aha_board_stats(); names from aha_board_stat_name().
constexpr const char* kStatNames[] = {
    "ticks", "overruns", "late_ticks", "last_tick_us", "max_tick_us", "last_bus_us",
    "max_bus_us", "sum_tick_us", "sum_bus_us", "last_wire_us", "command_bus_us",
    "frames_ok", "frames_rejected", "commands_refused", "frames_sent", "frames_dropped",
    "watchdog_trips", "faults_raised", "sync_read_failures",
};
constexpr size_t kStatCount = sizeof kStatNames / sizeof kStatNames[0];

}  // namespace

// Bumped on any change of a signature or struct below.
AHA_EXPORT uint32_t aha_board_abi_version(void) { return 2u; }
AHA_EXPORT size_t aha_board_callbacks_size(void) { return sizeof(aha_board_callbacks); }
AHA_EXPORT size_t aha_board_options_size(void) { return sizeof(aha_board_options); }
AHA_EXPORT const char* aha_board_firmware_version(void) { return AHA_FIRMWARE_VERSION; }

// NULL when a required callback is missing or the role is unknown. Nothing touches the
// bus until aha_board_start() (or the first tick).
// On `sim_bus` (an aha_simbus_new() object, not owned, outliving the board), the servo
// callbacks and clock_now are not used and may be NULL. host_write may be NULL: the
// board's bytes for the host are then kept for aha_board_host_take().
AHA_EXPORT void* aha_board_new_on_bus(const aha_board_callbacks* cb,
                                      const aha_board_options* options, void* sim_bus) {
  if (cb == nullptr || options == nullptr) return nullptr;
  const bool own_link =
      cb->servo_write != nullptr && cb->servo_read != nullptr && cb->clock_now != nullptr;
  if (cb->storage_read == nullptr || cb->storage_write == nullptr ||
      (sim_bus == nullptr && !own_link)) {
    return nullptr;
  }
  if (!proto::is_known(static_cast<proto::BoardRole>(options->role))) return nullptr;
  const bool some = cb->lift_edge != nullptr || cb->lift_cancel != nullptr || cb->lift_switch != nullptr;
  const bool all = cb->lift_edge != nullptr && cb->lift_cancel != nullptr && cb->lift_switch != nullptr;
  if (some != all) return nullptr;
  return new (std::nothrow) Handle(*cb, *options, static_cast<sil::SimBus*>(sim_bus));
}

AHA_EXPORT void* aha_board_new(const aha_board_callbacks* cb, const aha_board_options* options) {
  if (cb == nullptr || cb->host_write == nullptr) return nullptr;
  return aha_board_new_on_bus(cb, options, nullptr);
}

// The host bytes kept for the caller (no host_write callback): up to `max` of them, oldest
// first; returns how many were copied.
AHA_EXPORT size_t aha_board_host_take(void* h, uint8_t* out, size_t max) {
  if (h == nullptr || out == nullptr) return 0;
  return static_cast<Handle*>(h)->host.take(out, max);
}

AHA_EXPORT void aha_board_free(void* h) { delete static_cast<Handle*>(h); }

AHA_EXPORT void aha_board_start(void* h) {
  app::Board* b = board_of(h);
  if (b != nullptr) b->start();
}

AHA_EXPORT void aha_board_host_bytes(void* h, const uint8_t* data, size_t len) {
  app::Board* b = board_of(h);
  if (b != nullptr && data != nullptr) b->on_host_bytes(data, len);
}

AHA_EXPORT void aha_board_tick(void* h, uint32_t now_us) {
  app::Board* b = board_of(h);
  if (b != nullptr) b->tick(now_us);
}

// On a sim bus: the tick at simulation time t_us (the board clock starts there, or later
// if earlier bus work carried it past), then the tick, with the bus's compute time charged.
AHA_EXPORT void aha_board_tick_at(void* h, int64_t t_us) {
  app::Board* b = board_of(h);
  if (b == nullptr) return;
  sil::SimBus* bus = static_cast<Handle*>(h)->bus;
  if (bus != nullptr) bus->begin_tick(t_us);
  b->tick(static_cast<uint32_t>(t_us & 0xFFFFFFFF));
}

// Host bytes handled at simulation time t_us (on a sim bus, as aha_board_tick_at).
AHA_EXPORT void aha_board_host_bytes_at(void* h, int64_t t_us, const uint8_t* data, size_t len) {
  app::Board* b = board_of(h);
  if (b == nullptr || data == nullptr) return;
  sil::SimBus* bus = static_cast<Handle*>(h)->bus;
  if (bus != nullptr) bus->begin(t_us);
  b->on_host_bytes(data, len);
}

AHA_EXPORT uint32_t aha_board_tick_period_us(void* h) {
  app::Board* b = board_of(h);
  return b == nullptr ? 0u : b->tick_period_us();
}

AHA_EXPORT size_t aha_board_stat_count(void) { return kStatCount; }

AHA_EXPORT const char* aha_board_stat_name(size_t i) {
  return i < kStatCount ? kStatNames[i] : nullptr;
}

// Fills out[0 .. min(n, stat count)) in the order of aha_board_stat_name; returns the count.
AHA_EXPORT size_t aha_board_stats(void* h, uint64_t* out, size_t n) {
  app::Board* b = board_of(h);
  if (b == nullptr || out == nullptr) return 0;
  const app::BoardStats s = b->stats();
  const uint64_t v[kStatCount] = {
      s.ticks, s.overruns, s.late_ticks, s.last_tick_us, s.max_tick_us, s.last_bus_us,
      s.max_bus_us, s.sum_tick_us, s.sum_bus_us, s.last_wire_us, s.command_bus_us,
      s.frames_ok, s.frames_rejected, s.commands_refused, s.frames_sent, s.frames_dropped,
      s.watchdog_trips, s.faults_raised, s.sync_read_failures,
  };
  const size_t m = n < kStatCount ? n : kStatCount;
  for (size_t i = 0; i < m; ++i) out[i] = v[i];
  return m;
}

AHA_EXPORT uint16_t aha_board_status_bits(void* h) {
  app::Board* b = board_of(h);
  return b == nullptr ? uint16_t{0} : b->status_bits();
}

AHA_EXPORT uint8_t aha_board_joint_count(void* h) {
  app::Board* b = board_of(h);
  return b == nullptr ? uint8_t{0} : b->joint_count();
}

AHA_EXPORT uint8_t aha_board_servo_count(void* h) {
  app::Board* b = board_of(h);
  return b == nullptr ? uint8_t{0} : b->servo_count();
}

AHA_EXPORT uint16_t aha_board_joint_fault(void* h, uint8_t joint) {
  app::Board* b = board_of(h);
  return b == nullptr ? uint16_t{0} : b->joint_fault(joint);
}

AHA_EXPORT uint8_t aha_board_joint_torque(void* h, uint8_t joint) {
  app::Board* b = board_of(h);
  return b != nullptr && b->joint_torque(joint) ? 1u : 0u;
}

// 0 stored, 1 defaults (nothing stored), 2 defaults (no usable record), 3 defaults restored.
AHA_EXPORT uint8_t aha_board_config_source(void* h) {
  app::Board* b = board_of(h);
  return b == nullptr ? uint8_t{0xFF} : static_cast<uint8_t>(b->config_source());
}

// app::RecordStatus of each slot at boot: 0 ok, 1 empty, 2 corrupt, 3 old format,
// 4 other role, 5 invalid.
AHA_EXPORT uint8_t aha_board_slot_status(void* h, uint8_t slot) {
  app::Board* b = board_of(h);
  if (b == nullptr || slot >= app::Storage::kSlots) return 0xFF;
  return static_cast<uint8_t>(b->load_report().slot_status[slot]);
}

AHA_EXPORT size_t aha_board_sizeof(void) { return sizeof(app::Board); }

// Lift role: state, fault, emitted steps and the command position (mm) of one axis.
// Returns 0 when there is no such axis.
AHA_EXPORT uint8_t aha_board_lift_axis(void* h, uint8_t axis, uint8_t* state, uint8_t* fault,
                                       int32_t* emitted_steps, float* position_mm) {
  app::Board* b = board_of(h);
  if (b == nullptr || axis >= b->lift_axis_count()) return 0;
  const lift::LiftTelemetry t = b->lift_axis(axis).telemetry();
  if (state != nullptr) *state = t.state;
  if (fault != nullptr) *fault = t.fault;
  if (emitted_steps != nullptr) *emitted_steps = t.emitted_steps;
  if (position_mm != nullptr) *position_mm = t.position_mm;
  return 1;
}
