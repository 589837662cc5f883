// The board application of one arm, head or lift board: the object the platform glue
// owns and calls. It wires the rooms together and owns the tick order:
//
//   HostLink        host frames in, every frame out (host_link.hpp)
//   ConfigKeeper    the stored joint table (config_keeper.hpp)
//   StreamWatchdog  streams of targets and the command watchdog (stream_watchdog.hpp)
//   joint groups    ServoJoints (servo_joints.hpp: servos, controllers, MOTOR_DRIVE) or
//                   LiftJoints (lift_joints.hpp: stepper axes), behind JointGroup
//   TelemetrySender TELEMETRY and SERVO_HEALTH (telemetry.hpp)
//   BusPassThrough  BUS_EXCHANGE in the tick's spare time (bus_passthrough.hpp)
//
//   glue:  Board board(transport, host_sink, clock, storage, options);
//          board.start();                        // config, servo probe; torque stays off
//          loop: board.on_host_bytes(rx, n);     // whatever arrived on the host link
//                board.tick(now_us);             // every tick_period_us
//
// Both calls must come from the same thread (they share the servo bus). Nothing here
// allocates; the object is a few kilobytes and may live in static storage.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "app_config.hpp"
#include "app_interfaces.hpp"
#include "bus_passthrough.hpp"
#include "config_keeper.hpp"
#include "host_link.hpp"
#include "joint_group.hpp"
#include "lift_joints.hpp"
#include "proto.hpp"
#include "servo_joints.hpp"
#include "stream_watchdog.hpp"
#include "telemetry.hpp"

#ifndef AHA_FIRMWARE_VERSION
#define AHA_FIRMWARE_VERSION "0.1.0"
#endif

namespace aha {
namespace app {

struct BoardOptions {
  proto::BoardRole role = proto::BoardRole::kArm;
  const char* name = nullptr;             // copied (at most 16 chars); default: role name
  uint32_t boot_id = 0;                   // random per boot, from the glue
  uint32_t tick_period_us = 15000;        // 1000 .. 1000000; SET_TICK_RATE changes it
  uint32_t watchdog_timeout_us = 300000;  // 0 turns the watchdog off
  WatchdogAction watchdog_action = WatchdogAction::kHold;
  uint8_t telemetry_divider = 0;          // until SET_TELEMETRY: quiet link
  uint16_t health_period_ms = 0;
  // Consecutive ticks without a valid measurement before a joint faults. Each such tick
  // already gives PWM 0; the count only decides when it is latched.
  uint8_t fault_ticks = 3;
  servo::BusConfig bus = servo::BusConfig();
  // Lift role only: every axis gets this configuration (mm, mm/s; see lib/lift) and,
  // unless told otherwise, starts homing at start-up. The tick period of a lift board is
  // at most 10 ms (the step generator's bound).
  lift::LiftConfig lift = lift::default_lift_config();
  bool lift_home_on_start = true;
};

// Timing and counters. Times are from the Clock; sums are 64-bit (no wrap in practice).
struct BoardStats {
  uint32_t ticks;
  uint32_t overruns;        // ticks whose work took longer than the tick period
  uint32_t late_ticks;      // tick() called more than 1.5 periods after the previous one
  uint32_t last_tick_us;    // duration of the last tick()
  uint32_t max_tick_us;
  uint32_t last_bus_us;     // time inside servo bus calls during the last tick
  uint32_t max_bus_us;
  uint64_t sum_tick_us;
  uint64_t sum_bus_us;
  uint32_t last_wire_us;    // bytes on the wire during the last tick x byte time
  uint32_t command_bus_us;  // bus time spent handling host commands (total)
  uint32_t frames_ok;       // host frames decoded and validated
  uint32_t frames_rejected; // host frames refused by the decoder
  uint32_t commands_refused;// valid frames refused by the board (ERROR 32+)
  uint32_t frames_sent;
  uint32_t frames_dropped;  // HostSink refused them
  uint32_t watchdog_trips;
  uint32_t faults_raised;   // joint fault events
  uint32_t sync_read_failures;  // ticks whose SYNC_READ had an invalid servo
};

class Board final : private HostLink::Handler {
 public:
  // `lift` is the lift role's step/dir outputs and switches (ignored by other roles);
  // a lift board without it has no axes.
  Board(servo::Transport& servo_link, HostSink& host, Clock& clock, Storage& storage,
        const BoardOptions& options, LiftIo* lift = nullptr);

  // Loads the configuration (role defaults when no valid record), pings and configures
  // every servo (PWM or position mode, torque off). A missing servo faults its joint.
  // Called by the first tick() if the glue does not call it.
  void start();
  void on_host_bytes(const uint8_t* data, size_t len);
  void tick(uint32_t now_us);

  uint32_t tick_period_us() const { return period_us_; }
  BoardStats stats() const;
  uint16_t status_bits() const;
  // Joints: every group's, in order (the servo joints, or on a lift board its axes,
  // prismatic, in m).
  uint8_t joint_count() const;
  uint8_t lift_axis_count() const { return lift_.joint_count(); }
  const lift::LiftAxis& lift_axis(uint8_t axis) const { return lift_.axis(axis); }
  uint8_t servo_count() const { return servo_.servos().count(); }
  // Servos out of the table still told torque off every tick (ServoSet::released_count).
  uint8_t released_servo_count() const { return servo_.servos().released_count(); }
  uint16_t joint_fault(uint8_t joint) const;
  bool joint_torque(uint8_t joint) const;
  const JointTable& table() const { return servo_.table(); }
  const control::JointController& controller(uint8_t joint) const { return servo_.controller(joint); }
  ConfigSource config_source() const { return config_.source(); }
  const LoadReport& load_report() const { return config_.load_report(); }
  bool estop_latched() const;
  const servo::StsBus& bus() const { return servo_.servos().bus(); }
  const proto::Counters& host_counters() const { return host_.decoder_counters(); }
  const BusPassThrough& pass_through() const { return pass_; }

 private:
  static constexpr uint8_t kMaxGroups = 2;

  // HostLink::Handler
  void on_message(const proto::Header& h, const proto::Message& m) override;
  void on_rejected(const proto::Rejection& r) override;

  // The board's own messages (those no joint group serves).
  void on_board_message(const proto::Header& h, const proto::Message& m);
  void on_hello(const proto::Hello& m);
  void on_ping(const proto::Header& h, const proto::Ping& m);
  // SET_TICK_RATE: a new period, every per-tick constant derived again from it.
  void on_set_tick_rate(const proto::Header& h, const proto::SetTickRate& m);
  // The largest servo bus time of a tick over the last one or two windows of ticks.
  uint32_t recent_bus_us() const;
  void send_info();
  void send_standing_notes();
  // The group holding board joint `joint`, and its index there.
  const JointGroup* group_of(uint8_t joint, uint8_t& local) const;
  void finish_tick(uint32_t now_us, uint32_t t0);

  HostLink host_;
  Clock& clock_;
  proto::BoardRole role_;
  uint32_t period_us_;
  uint32_t boot_id_;
  char name_[kNameBytes];
  StreamWatchdog watchdog_;
  ConfigKeeper config_;
  ServoJoints servo_;
  LiftJoints lift_;
  TelemetrySender telemetry_;
  BusPassThrough pass_;
  JointGroup* groups_[kMaxGroups];
  uint8_t n_groups_;

  bool host_mismatch_;  // the last HELLO had another schema hash or protocol version
  bool started_;
  bool ticked_;
  uint32_t last_tick_us_;
  uint32_t tick_;
  uint32_t last_overrun_log_us_;
  bool overrun_logged_;
  BoardStats stats_;    // the tick's share; stats() adds the rooms' counters
  static constexpr uint32_t kBusWindowTicks = 64;
  uint32_t bus_peak_us_;       // largest tick bus time in the current window
  uint32_t bus_peak_prev_us_;  // ... in the window before
};

}  // namespace app
}  // namespace aha
