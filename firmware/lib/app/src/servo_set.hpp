// The servos of the board's servo joints: probing, the per-tick reads and writes, torque
// on and off, health reads, and the time spent on the servo bus. Holds its own scratch
// buffers; the joint logic lives in ServoJoints.
#pragma once

#include <stdint.h>

#include "app_config.hpp"
#include "app_interfaces.hpp"
#include "host_link.hpp"
#include "sts_bus.hpp"

namespace aha {
namespace app {

struct ServoRun {
  uint8_t id;
  uint8_t joint;
  uint8_t motor;
  proto::JointMode mode;
  bool present;             // passed its probe (ping, model, mode)
  bool valid;               // its last position read was valid
  bool health_valid;
  bool torque_off_pending;  // torque off with each tick's writes until read back as off
  bool goal_due;            // a goal position goes out with this tick's writes
  uint8_t miss_run;         // consecutive failed reads (saturating)
  uint8_t error_bits;       // error byte of its last intact reply
  uint8_t probe_status;     // servo::BusStatus of its last probe
  int32_t raw;              // last position read, -1 when invalid
  int16_t pwm;              // signed duty written this tick
  uint16_t goal;            // goal position (counts) when goal_due
  servo::Health health;
};

// Bus time: inside a tick it adds to the tick's budget, outside (host commands) to
// command_us.
struct BusTime {
  bool in_tick;
  uint32_t tick_us;
  uint32_t tick_wire_us;
  uint32_t command_us;
};

class ServoSet {
 public:
  // `table` names the joints in LOG lines; `fault_ticks` is the miss run that is logged.
  ServoSet(servo::Transport& link, const servo::BusConfig& config, Clock& clock, HostLink& host,
           const JointTable& table, uint8_t fault_ticks);

  // One ServoRun per configured motor, in table order; first[j] = joint j's first servo.
  // Unless probe_all, a servo whose id and mode stay keeps its state without a probe.
  // probe_all is the start-up: a broadcast torque off first. A servo that fails its probe
  // is told PWM 0 and torque off (read back, a bounded number of rounds).
  void rebuild(bool probe_all, uint8_t (&first)[kMaxJoints]);
  bool probe(ServoRun& s);
  // CLEAR_FAULT's probe of a missing servo: on failure it is told PWM 0 and torque off
  // (read back, as at start-up), since it may hear the bus and is never written again.
  bool reprobe(ServoRun& s);
  void set_fault_ticks(uint8_t ticks) { fault_ticks_ = ticks; }

  // Servos a new table dropped while their torque-off was still unconfirmed (and that did
  // not confirm one more PWM 0 and torque off with read-back then): torque off goes out to
  // them with every tick's writes until a table takes them again or the board resets.
  uint8_t released_count() const { return released_n_; }

  // One SYNC_READ of every present servo's position; logs servos dropping out and back.
  void read_positions();
  // Goal PWM 0 (or goal = present position) then torque on, each write checked.
  bool enable(uint8_t first, uint8_t n);
  // PWM 0 and torque off now; a servo that does not confirm is written again with every
  // tick's writes until a read-back shows its torque off (or torque is switched on).
  // Returns how many did not confirm.
  uint8_t torque_off(uint8_t first, uint8_t n);
  void torque_off_next_tick(uint8_t first, uint8_t n);
  // Every PWM servo's `pwm`, the due goal positions and the pending torque-offs; while the
  // e-stop is latched, a broadcast torque off first.
  void write_outputs(bool estop);
  // At once: PWM 0 to every PWM servo, broadcast torque off; every servo's torque-off
  // pending until read back.
  void estop_now();
  // One servo's health block, round robin, skipping servos that missed this tick's read.
  void read_health();

  uint8_t count() const { return n_; }
  ServoRun& at(uint8_t k) { return servos_[k]; }
  const ServoRun& at(uint8_t k) const { return servos_[k]; }
  bool bus_error() const { return bus_error_; }
  uint32_t sync_read_failures() const { return sync_read_failures_; }
  BusTime& time() { return time_; }
  const BusTime& time() const { return time_; }
  const servo::StsBus& bus() const { return bus_; }

 private:
  servo::BusStatus configure_position_mode(uint8_t id);
  // PWM 0 and torque off, read back (kLimpRounds); true when the read-back confirmed it.
  bool make_limp(uint8_t id);
  void release_dropped(uint8_t n_old);
  bool in_table(uint8_t id) const;
  bool keep_state(ServoRun& s, uint8_t n_old);
  void note_reading(ServoRun& s, const servo::ReadResult& r, int16_t pos);
  void write_pwm();
  void write_goals();
  void write_torque_offs();
  uint32_t bus_begin();
  void bus_end(uint32_t t0);

  servo::StsBus bus_;
  Clock& clock_;
  HostLink& host_;
  const JointTable& table_;
  uint8_t fault_ticks_;
  ServoRun servos_[kMaxBoardServos];
  ServoRun old_[kMaxBoardServos];  // scratch of rebuild
  uint8_t n_;
  uint8_t released_[kMaxBoardServos];
  uint8_t released_n_;
  uint8_t health_next_;
  bool bus_error_;
  uint32_t sync_read_failures_;
  BusTime time_;

  // Scratch of the sync reads and writes.
  uint8_t ids_[2 * kMaxBoardServos];  // the table's servos, and the released ones
  uint8_t map_[kMaxBoardServos];
  int16_t duty_[kMaxBoardServos];
  int16_t pos_[kMaxBoardServos];
  servo::ReadResult results_[kMaxBoardServos];
  uint8_t block_[kMaxBoardServos * 2];
};

}  // namespace app
}  // namespace aha
