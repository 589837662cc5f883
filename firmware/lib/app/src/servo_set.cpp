#include "servo_set.hpp"

#include <string.h>

namespace aha {
namespace app {

namespace {

using proto::JointMode;
using proto::LogLevel;
using servo::BusStatus;

// Rounds of PWM 0, torque off and read-back for a servo that fails its start-up probe.
// Each unicast call is itself retried by the bus, so a servo that hears but never
// answers gets 2 x (1 + max_retries) torque-off packets and costs that many timeouts.
constexpr uint8_t kLimpRounds = 2;

}  // namespace

ServoSet::ServoSet(servo::Transport& link, const servo::BusConfig& config, Clock& clock,
                   HostLink& host, const JointTable& table, uint8_t fault_ticks)
    : bus_(link, config),
      clock_(clock),
      host_(host),
      table_(table),
      fault_ticks_(fault_ticks),
      n_(0),
      released_n_(0),
      health_next_(0),
      bus_error_(false),
      sync_read_failures_(0),
      time_() {
  memset(servos_, 0, sizeof servos_);
  memset(old_, 0, sizeof old_);
  memset(released_, 0, sizeof released_);
  memset(ids_, 0, sizeof ids_);
  memset(map_, 0, sizeof map_);
  memset(duty_, 0, sizeof duty_);
  memset(pos_, 0, sizeof pos_);
  memset(results_, 0, sizeof results_);
  memset(block_, 0, sizeof block_);
}

// ---- start-up -------------------------------------------------------------------------

void ServoSet::rebuild(bool probe_all, uint8_t (&first)[kMaxJoints]) {
  const uint8_t n_old = n_;
  memcpy(old_, servos_, sizeof servos_);
  memset(servos_, 0, sizeof servos_);
  // At start-up, before any probe: a reset board does not know what its servos were
  // told before, and a broadcast reaches the ones no probe will find.
  if (probe_all && table_.count != 0) {
    const uint32_t t0 = bus_begin();
    (void)bus_.write_u8(servo::kBroadcastId, servo::reg::kTorqueEnable, 0);
    bus_end(t0);
  }
  uint8_t n = 0;
  for (uint8_t j = 0; j < table_.count; ++j) {
    const proto::JointConfig& c = table_.joints[j].cfg;
    first[j] = n;
    for (uint8_t i = 0; i < c.motors_count && n < kMaxBoardServos; ++i, ++n) {
      ServoRun& s = servos_[n];
      s.id = c.motors[i].servo_id;
      s.joint = j;
      s.motor = i;
      s.mode = c.mode;
      s.raw = -1;
      if (!probe_all && keep_state(s, n_old)) continue;
      s.present = reprobe(s);
    }
  }
  n_ = n;
  health_next_ = 0;
  release_dropped(n_old);
}

bool ServoSet::in_table(uint8_t id) const {
  for (uint8_t k = 0; k < n_; ++k) {
    if (servos_[k].id == id) return true;
  }
  return false;
}

void ServoSet::release_dropped(uint8_t n_old) {
  // A servo the table takes again is the table's (probed, or kept with its pending state).
  uint8_t kept = 0;
  for (uint8_t r = 0; r < released_n_; ++r) {
    if (!in_table(released_[r])) released_[kept++] = released_[r];
  }
  released_n_ = kept;
  // A dropped servo is never read or written by the table again, so a torque-off it has
  // not confirmed (a fault's, an unconfirmed SET_TORQUE off's, the e-stop's, or a missing
  // servo's) must not end with it: once more now, with read-back, and if that does not
  // confirm it, with every tick's writes from now on.
  for (uint8_t k = 0; k < n_old; ++k) {
    const ServoRun& o = old_[k];
    if (!o.torque_off_pending || in_table(o.id) || make_limp(o.id)) continue;
    bool known = false;
    for (uint8_t r = 0; r < released_n_; ++r) known = known || released_[r] == o.id;
    if (known) continue;
    if (released_n_ == kMaxBoardServos) {
      // Bounded: the oldest is given up, and said so.
      Text t;
      t.s("servo ").u(released_[0]).s(": no longer told torque off (too many released servos)");
      host_.log(LogLevel::kWarning, t);
      memmove(released_, released_ + 1, kMaxBoardServos - 1u);
      --released_n_;
    }
    released_[released_n_++] = o.id;
    Text t;
    t.s("servo ").u(o.id).s(" left the table with its torque off unconfirmed: told torque off every tick");
    host_.log(LogLevel::kWarning, t);
  }
}

bool ServoSet::keep_state(ServoRun& s, uint8_t n_old) {
  for (uint8_t k = 0; k < n_old; ++k) {
    const ServoRun& o = old_[k];
    if (o.id != s.id || o.mode != s.mode || !o.present) continue;
    // Its readings, health and pending torque-off carry over; its place is the new one
    // and it has no output yet.
    const uint8_t joint = s.joint;
    const uint8_t motor = s.motor;
    s = o;
    s.joint = joint;
    s.motor = motor;
    s.pwm = 0;
    s.goal_due = false;
    s.goal = 0;
    return true;
  }
  return false;
}

bool ServoSet::probe(ServoRun& s) {
  const uint32_t t0 = bus_begin();
  BusStatus st = bus_.check_model(s.id, servo::kModelSts3215);
  if (st == BusStatus::Ok) {
    // Torque off first in both modes: the board starts with every joint limp.
    st = s.mode == JointMode::kPwmPid ? bus_.configure_pwm_mode(s.id, false)
                                      : configure_position_mode(s.id);
  }
  bus_end(t0);
  s.probe_status = static_cast<uint8_t>(st);
  // The mode set-up's torque-off write was acknowledged: nothing left to read back.
  if (st == BusStatus::Ok) s.torque_off_pending = false;
  return st == BusStatus::Ok;
}

bool ServoSet::reprobe(ServoRun& s) {
  s.present = probe(s);
  // A servo that fails its probe may still hear the bus and hold the torque and duty it
  // had: it goes limp now, and PWM 0 and torque off go out to it with every tick's writes
  // until a probe finds it (no reply awaited), in case it was away.
  if (!s.present) {
    (void)make_limp(s.id);
    s.torque_off_pending = true;
  }
  return s.present;
}

bool ServoSet::make_limp(uint8_t id) {
  using servo::reg::kGoalPwm;
  using servo::reg::kTorqueEnable;
  const uint32_t t0 = bus_begin();
  bool limp = false;
  for (uint8_t round = 0; round < kLimpRounds && !limp; ++round) {
    const bool pwm = bus_.write_u16(id, kGoalPwm, 0) == BusStatus::Ok;
    const bool off = bus_.set_torque(id, false) == BusStatus::Ok;
    if (!pwm || !off) continue;
    // Read back torque enable through goal PWM in one read.
    uint8_t r[kGoalPwm + 2 - kTorqueEnable];
    if (bus_.read(id, kTorqueEnable, sizeof r, r) != BusStatus::Ok) continue;
    limp = r[0] == 0 && r[kGoalPwm - kTorqueEnable] == 0 && r[kGoalPwm + 1 - kTorqueEnable] == 0;
  }
  bus_end(t0);
  return limp;
}

BusStatus ServoSet::configure_position_mode(uint8_t id) {
  BusStatus st = bus_.set_torque(id, false);
  if (st != BusStatus::Ok) return st;
  uint8_t mode = 0xFF;
  st = bus_.read_u8(id, servo::reg::kMode, mode);
  if (st != BusStatus::Ok) return st;
  if (mode == static_cast<uint8_t>(servo::Mode::Position)) return BusStatus::Ok;
  // EEPROM write only when needed (a reboot does not wear it), always re-locked.
  st = bus_.write_u8(id, servo::reg::kLock, 0);
  if (st != BusStatus::Ok) return st;
  st = bus_.write_u8(id, servo::reg::kMode, static_cast<uint8_t>(servo::Mode::Position));
  const BusStatus lock = bus_.write_u8(id, servo::reg::kLock, 1);
  if (st != BusStatus::Ok) return st;
  if (lock != BusStatus::Ok) return lock;
  st = bus_.read_u8(id, servo::reg::kMode, mode);
  if (st != BusStatus::Ok) return st;
  return mode == static_cast<uint8_t>(servo::Mode::Position) ? BusStatus::Ok
                                                              : BusStatus::VerifyFailed;
}

// ---- per tick -------------------------------------------------------------------------

void ServoSet::read_positions() {
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_; ++k) {
    ServoRun& s = servos_[k];
    s.raw = -1;
    s.valid = false;
    if (!s.present) continue;
    ids_[n] = s.id;
    map_[n] = k;
    ++n;
  }
  bus_error_ = false;
  if (n == 0) return;
  const uint32_t t0 = bus_begin();
  const BusStatus st = bus_.sync_read_positions(ids_, n, pos_, results_);
  bus_end(t0);
  if (st != BusStatus::Ok) {
    bus_error_ = true;
    ++sync_read_failures_;
  }
  for (uint8_t m = 0; m < n; ++m) note_reading(servos_[map_[m]], results_[m], pos_[m]);
}

void ServoSet::note_reading(ServoRun& s, const servo::ReadResult& r, int16_t pos) {
  s.error_bits = r.error_bits;
  // Only a reply that parsed, carried no invalidating error and holds an encoder count
  // can reach the joint sensor.
  if (r.valid() && pos >= 0 && pos <= 4095) {
    if (s.miss_run >= fault_ticks_) {
      Text t;
      t.s("servo ").u(s.id).s(" answering again");
      host_.log(LogLevel::kInfo, t);
    }
    s.raw = pos;
    s.valid = true;
    s.miss_run = 0;
    return;
  }
  if (s.miss_run < 0xFF) ++s.miss_run;
  if (s.miss_run == fault_ticks_) {
    Text t;
    t.s("servo ").u(s.id).s(" (").s(table_.joints[s.joint].name)
        .s(") dropped from the measurement: ").s(servo::bus_status_name(r.status));
    host_.log(LogLevel::kWarning, t);
  }
}

bool ServoSet::enable(uint8_t first, uint8_t n) {
  const uint32_t t0 = bus_begin();
  bool ok = true;
  for (uint8_t k = 0; k < n && ok; ++k) {
    ServoRun& s = servos_[first + k];
    // Torque on is wanted now: a torque-off still awaiting confirmation is dropped.
    s.torque_off_pending = false;
    if (!s.present) {
      ok = false;
      break;
    }
    if (s.mode == JointMode::kPwmPid) {
      // Duty 0 (direction bit clear) before torque: nothing moves until the PID runs.
      ok = bus_.write_u16(s.id, servo::reg::kGoalPwm, 0) == BusStatus::Ok;
    } else {
      // The servo's own loop starts from where it is, not from a stale goal.
      uint16_t present = 0;
      ok = bus_.read_u16(s.id, servo::reg::kPresentPosition, present) == BusStatus::Ok &&
           present <= 4095u &&
           bus_.write_u16(s.id, servo::reg::kGoalPosition, present) == BusStatus::Ok;
    }
    ok = ok && bus_.set_torque(s.id, true) == BusStatus::Ok;
  }
  bus_end(t0);
  return ok;
}

uint8_t ServoSet::torque_off(uint8_t first, uint8_t n) {
  const uint32_t t0 = bus_begin();
  uint8_t unconfirmed = 0;
  for (uint8_t k = 0; k < n; ++k) {
    ServoRun& s = servos_[first + k];
    if (!s.present) continue;
    bool ok = true;
    if (s.mode == JointMode::kPwmPid) {
      ok = bus_.write_u16(s.id, servo::reg::kGoalPwm, 0) == BusStatus::Ok;
    }
    ok = bus_.set_torque(s.id, false) == BusStatus::Ok && ok;
    if (!ok) {
      // PWM 0 goes out every tick anyway; retry the torque write with the next one.
      s.torque_off_pending = true;
      ++unconfirmed;
    }
  }
  bus_end(t0);
  return unconfirmed;
}

void ServoSet::torque_off_next_tick(uint8_t first, uint8_t n) {
  for (uint8_t k = 0; k < n; ++k) servos_[first + k].torque_off_pending = true;
}

void ServoSet::write_outputs(bool estop) {
  const uint32_t t0 = bus_begin();
  write_pwm();
  write_goals();
  // Repeated while latched: one broadcast packet, in case a servo missed the first.
  if (estop) (void)bus_.write_u8(servo::kBroadcastId, servo::reg::kTorqueEnable, 0);
  // The e-stop left every servo pending too: a servo that heard no broadcast is
  // switched off when it returns, also after the latch is cleared.
  write_torque_offs();
  bus_end(t0);
}

void ServoSet::write_pwm() {
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_; ++k) {
    const ServoRun& s = servos_[k];
    if (s.mode != JointMode::kPwmPid) continue;
    ids_[n] = s.id;
    duty_[n] = s.present ? s.pwm : int16_t{0};
    ++n;
  }
  // Every PWM servo gets its duty every tick, disabled and missing ones 0.
  if (n != 0) (void)bus_.sync_write_pwm(ids_, duty_, n);
}

void ServoSet::write_goals() {
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_; ++k) {
    const ServoRun& s = servos_[k];
    if (!s.goal_due) continue;
    ids_[n] = s.id;
    block_[2 * n] = static_cast<uint8_t>(s.goal & 0xFFu);
    block_[2 * n + 1] = static_cast<uint8_t>(s.goal >> 8);
    ++n;
  }
  if (n != 0) (void)bus_.sync_write(servo::reg::kGoalPosition, 2, ids_, n, block_);
}

void ServoSet::write_torque_offs() {
  uint8_t n = 0;
  int16_t check = -1;  // the servo whose torque is read back this tick
  for (uint8_t k = 0; k < n_; ++k) {
    ServoRun& s = servos_[k];
    if (!s.torque_off_pending) continue;
    ids_[n] = s.id;
    block_[n] = 0;
    ++n;
    // Only a servo that answered this tick's read: a silent one (or a missing one, which
    // is not read) would cost timeouts.
    if (check < 0 && s.valid) check = static_cast<int16_t>(k);
  }
  for (uint8_t r = 0; r < released_n_; ++r) {
    ids_[n] = released_[r];
    block_[n] = 0;
    ++n;
  }
  if (n == 0) return;
  (void)bus_.sync_write(servo::reg::kTorqueEnable, 1, ids_, n, block_);
  // A SYNC_WRITE has no reply, so the torque-off stays pending, written every tick, until
  // a read shows it took; one read per tick keeps the tick's bus budget.
  if (check < 0) return;
  ServoRun& s = servos_[check];
  uint8_t torque = 0xFF;
  if (bus_.read_u8(s.id, servo::reg::kTorqueEnable, torque) == BusStatus::Ok && torque == 0) {
    s.torque_off_pending = false;
  }
}

void ServoSet::estop_now() {
  const uint32_t t0 = bus_begin();
  uint8_t n = 0;
  for (uint8_t k = 0; k < n_; ++k) {
    servos_[k].pwm = 0;
    servos_[k].goal_due = false;
    // A broadcast has no reply: each servo's torque-off is read back on later ticks.
    servos_[k].torque_off_pending = true;
    if (servos_[k].present && servos_[k].mode == JointMode::kPwmPid) {
      ids_[n] = servos_[k].id;
      duty_[n] = 0;
      ++n;
    }
  }
  if (n != 0) (void)bus_.sync_write_pwm(ids_, duty_, n);
  (void)bus_.write_u8(servo::kBroadcastId, servo::reg::kTorqueEnable, 0);
  bus_end(t0);
}

void ServoSet::read_health() {
  if (n_ == 0) return;
  for (uint8_t tries = 0; tries < n_; ++tries) {
    ServoRun& s = servos_[health_next_ % n_];
    health_next_ = static_cast<uint8_t>((health_next_ + 1u) % n_);
    // A unicast read of a silent servo would cost its retries in timeouts.
    if (!s.present || !s.valid) continue;
    servo::Health hl;
    const uint32_t t0 = bus_begin();
    const BusStatus st = bus_.read_health(s.id, hl);
    bus_end(t0);
    if (st == BusStatus::Ok) {
      s.health = hl;
      s.health_valid = true;
    }
    return;
  }
}

uint32_t ServoSet::bus_begin() { return clock_.now_us(); }

void ServoSet::bus_end(uint32_t t0) {
  const uint32_t dt = clock_.now_us() - t0;
  if (time_.in_tick) {
    time_.tick_us += dt;
    time_.tick_wire_us += bus_.last_cost().wire_us;
  } else {
    time_.command_us += dt;
  }
}

}  // namespace app
}  // namespace aha
