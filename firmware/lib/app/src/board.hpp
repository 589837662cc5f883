// The board application: host link, joint table, servo bus and joint controllers of one
// arm or head board, as one object the platform glue owns and calls.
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
#include "app_text.hpp"
#include "control.hpp"
#include "lift.hpp"
#include "proto.hpp"
#include "sts_bus.hpp"

#ifndef AHA_FIRMWARE_VERSION
#define AHA_FIRMWARE_VERSION "0.1.0"
#endif

namespace aha {
namespace app {

// What the command watchdog does with the joints that were following a target stream
// when the stream stops.
enum class WatchdogAction : uint8_t {
  kHold = 0,       // decelerate to a stop on the trapezoid and hold there (torque on)
  kTorqueOff = 1,  // PWM 0 and torque off
};

struct BoardOptions {
  proto::BoardRole role = proto::BoardRole::kArm;
  const char* name = nullptr;             // copied (at most 16 chars); default: role name
  uint32_t boot_id = 0;                   // random per boot, from the glue
  uint32_t tick_period_us = 15000;        // 1000 .. 1000000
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

class Board {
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
  const BoardStats& stats() const { return stats_; }
  uint16_t status_bits() const;
  // Joints: the servo joint table, or on a lift board its axes (prismatic, in m).
  uint8_t joint_count() const { return lift_role() ? n_axes_ : table_.count; }
  uint8_t lift_axis_count() const { return n_axes_; }
  const lift::LiftAxis& lift_axis(uint8_t axis) const { return axes_[axis % kMaxLiftAxes]; }
  uint8_t servo_count() const { return n_servos_; }
  uint16_t joint_fault(uint8_t joint) const;
  bool joint_torque(uint8_t joint) const;
  const JointTable& table() const { return table_; }
  const control::JointController& controller(uint8_t joint) const { return ctl_[joint % kMaxJoints]; }
  ConfigSource config_source() const { return config_source_; }
  const LoadReport& load_report() const { return load_report_; }
  bool estop_latched() const;
  const servo::StsBus& bus() const { return bus_; }
  const proto::Counters& host_counters() const { return decoder_.counters(); }

 private:
  static constexpr uint8_t kMaxLiftAxes = 2;
  struct JointRun {
    uint16_t fault;           // latched joint_fault bits
    uint8_t first_servo;      // index into servos_
    bool streaming;           // following a stream of targets (watchdog applies)
    // seen_target and last_target_us: the timing guess of TargetKind::kAuto
    bool seen_target;
    bool limited;             // the last target was clamped to the limits
    uint32_t last_target_us;
    // Open-loop MOTOR_DRIVE (servo frame PWM, no control law) and its deadline.
    bool driving;
    uint32_t drive_until_us;
    int16_t drive_pwm[control::kMaxMotors];
    int16_t drive_start[control::kMaxMotors];  // raw counts where the drive began
    // Mount-sign check: raw counts when the joint was last powered (drive or enable).
    bool sign_ref_valid;
    int16_t sign_ref[control::kMaxMotors];
  };
  struct ServoRun {
    uint8_t id;
    uint8_t joint;
    uint8_t motor;
    proto::JointMode mode;
    bool present;             // passed its probe (ping, model, mode)
    bool valid;               // its last position read was valid
    bool health_valid;
    bool torque_off_pending;  // fault or watchdog: torque off with this tick's writes
    uint8_t miss_run;         // consecutive failed reads (saturating)
    uint8_t error_bits;       // error byte of its last intact reply
    uint8_t probe_status;     // servo::BusStatus of its last probe
    int32_t raw;              // last position read, -1 when invalid
    int16_t pwm;              // signed duty written this tick
    servo::Health health;
  };

  // Start-up and configuration.
  void apply_table(bool probe_all);
  void rebuild_servos(bool probe_all);
  bool probe_servo(ServoRun& s);
  servo::BusStatus configure_position_mode(uint8_t id);
  void configure_joint_controller(uint8_t j);
  void update_unsaved();

  // Host link.
  void handle(const proto::Header& h, const proto::Message& m);
  void on_rejected(const proto::Rejection& r);
  void on_hello(const proto::Header& h, const proto::Hello& m);
  void on_joint_targets(const proto::Header& h, const proto::JointTargets& m);
  // Stream bookkeeping of one accepted target, and of the whole accepted frame.
  void note_target(JointRun& r, proto::TargetKind kind, uint32_t now);
  void end_targets_frame(proto::TargetKind kind, uint32_t now);
  void on_set_torque(const proto::Header& h, const proto::SetTorque& m);
  void on_estop(const proto::Header& h);
  void on_clear_fault(const proto::Header& h, const proto::ClearFault& m);
  void on_set_telemetry(const proto::Header& h, const proto::SetTelemetry& m);
  void on_get_joint_config(const proto::Header& h, const proto::GetJointConfig& m);
  void on_joint_config(const proto::Header& h, const proto::JointConfig& m);
  void on_save_config(const proto::Header& h);
  void on_restore_defaults(const proto::Header& h);
  void on_motor_drive(const proto::Header& h, const proto::MotorDrive& m);
  bool resolve_mask(uint8_t mask, uint8_t& joints) const;

  void send_ack(const proto::Header& h);
  void send_error(const proto::Header& h, proto::ErrorCode code, uint8_t field = proto::kNoField,
                  uint8_t index = proto::kNoField);
  template <class M>
  void send(const M& msg);
  void log(proto::LogLevel level, const Text& text);
  void send_info();
  void send_standing_notes();
  void send_config_note();

  // Joints and servos.
  bool enable_joint(uint8_t j);
  void torque_off_joint(uint8_t j);
  void raise_fault(uint8_t j, uint16_t bits, const char* why, uint8_t servo_id);
  void stop_on_trapezoid(uint8_t j);
  // PWM 0 and torque off for the joint's servos with this tick's writes.
  void torque_off_next_tick(uint8_t j);
  // Ends a MOTOR_DRIVE: PWM 0 with this tick's writes, then torque off.
  void stop_drive(uint8_t j, const char* why);
  void run_drive(uint8_t j, uint32_t now_us, const control::JointTelemetry& t);
  void check_mount_signs(uint8_t j);
  bool joint_enabled(uint8_t j) const;
  uint8_t joint_servo_count(uint8_t j) const { return table_.joints[j].cfg.motors_count; }
  float ratio(uint8_t j) const { return table_.joints[j].cfg.ratio; }

  // Lift role (board_lift.cpp). Axes are joints 0..n_axes_-1 of this board.
  bool lift_role() const { return role_ == proto::BoardRole::kLift; }
  void start_lift();
  bool handle_lift(const proto::Header& h, const proto::Message& m);
  void on_lift_targets(const proto::Header& h, const proto::JointTargets& m);
  void on_lift_home(const proto::Header& h, const proto::LiftHome& m);
  void on_lift_clear_fault(const proto::Header& h, const proto::ClearFault& m);
  void lift_joint_config(uint8_t axis, proto::JointConfig& out) const;
  void run_lift();
  void send_lift_status();
  void fill_lift_telemetry(proto::Telemetry& m) const;
  uint16_t lift_fault_bits(uint8_t axis) const;

  // Tick phases.
  void check_watchdog(uint32_t now_us);
  void read_positions();
  void run_joints();
  void write_outputs();
  void read_health();
  void send_telemetry(uint32_t now_us);
  void send_health(uint32_t now_us);
  uint32_t bus_begin();
  void bus_end(uint32_t t0);

  servo::StsBus bus_;
  HostSink& host_;
  LiftIo* lift_io_;
  uint8_t n_axes_;
  lift::LiftConfig lift_cfg_;
  bool lift_home_on_start_;
  lift::LiftAxis axes_[kMaxLiftAxes];
  uint8_t lift_seen_state_[kMaxLiftAxes];  // AxisState last reported in LIFT_STATUS
  uint8_t lift_seen_fault_[kMaxLiftAxes];  // Fault last logged
  Clock& clock_;
  ConfigStore store_;
  proto::FrameDecoder decoder_;

  proto::BoardRole role_;
  char name_[kNameBytes];
  uint32_t boot_id_;
  uint32_t period_us_;
  uint32_t watchdog_us_;
  WatchdogAction watchdog_action_;
  uint8_t fault_ticks_;
  uint8_t telemetry_divider_;
  uint16_t health_period_ms_;

  JointTable table_;
  control::JointController ctl_[kMaxJoints];
  JointRun jr_[kMaxJoints];
  ServoRun servos_[kMaxBoardServos];
  ServoRun old_servos_[kMaxBoardServos];  // scratch of rebuild_servos
  uint8_t n_servos_;

  ConfigSource config_source_;
  LoadReport load_report_;
  uint32_t stored_digest_;   // digest of the table as stored (or loaded)
  bool stored_valid_;
  bool config_defaulted_;    // start-up found no usable record; cleared by SAVE_CONFIG
  bool unsaved_;
  bool estop_;
  bool host_mismatch_;
  bool watchdog_tripped_;
  bool stream_armed_;        // a streaming target arrived since the last trip
  uint32_t last_stream_us_;
  bool bus_error_;
  bool started_;
  bool ticked_;
  bool in_tick_;
  uint32_t last_tick_us_;
  uint32_t tick_;
  uint32_t tick_bus_us_;
  uint32_t tick_wire_us_;
  uint32_t last_health_us_;
  uint32_t last_overrun_log_us_;
  bool overrun_logged_;
  uint8_t health_next_;
  uint16_t tx_seq_;
  BoardStats stats_;

  // Scratch, kept here rather than on the stack.
  uint8_t ids_[kMaxBoardServos];
  uint8_t map_[kMaxBoardServos];
  int16_t duty_[kMaxBoardServos];
  int16_t pos_[kMaxBoardServos];
  servo::ReadResult results_[kMaxBoardServos];
  uint8_t block_[kMaxBoardServos * 2];
  proto::Message out_;
  uint8_t tx_[proto::kMaxWireBytes];
};

}  // namespace app
}  // namespace aha
