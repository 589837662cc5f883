// The servo bus pass-through: a host tool (`aha servo --board`) sends one Feetech
// instruction packet per BUS_EXCHANGE; the board checks it, sends it in the spare time at
// the end of a tick and answers BUS_REPLY with the bytes the bus gave back.
//
// What the board refuses (ERROR, nothing sent): a packet that is not one whole, correct
// PING, READ or WRITE; a second exchange while one is pending (`busy`); any WRITE while
// the e-stop is latched; a WRITE that sets the torque-enable register to anything but 0;
// a WRITE to a servo whose joint is powered (closed loop or drive) or still has a torque
// off awaiting read-back (`torque_on`); a broadcast WRITE or an ID change while any joint
// is powered; an ID change by broadcast, or to an id a present servo of the table has.
// A WRITE is checked again when it is sent (a joint may have been switched on meanwhile).
// After a WRITE reached a servo of the table (its id, its new id, or broadcast) the board
// probes that servo again (ping, model, mode, torque off) before it uses it; one that
// fails the probe is left out and its joint faults `servo_timeout` (CLEAR_FAULT probes).
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "app_interfaces.hpp"
#include "host_link.hpp"
#include "proto.hpp"
#include "servo_joints.hpp"
#include "sts_bus.hpp"

namespace aha {
namespace app {

class BusPassThrough {
 public:
  static constexpr size_t kMaxPacket = sizeof(proto::BusExchange::packet) / sizeof(proto::BusByte);
  static constexpr size_t kMaxReply = sizeof(proto::BusReply::reply) / sizeof(proto::BusByte);
  // Ticks a pending exchange waits for spare time before it is answered `no_time`.
  static constexpr uint8_t kMaxWaitTicks = 8;
  // The longest an exchange takes, from sending the packet to the end of its reply.
  static constexpr uint32_t kMaxWindowUs = 6000;
  // Tick time left unused at the end of a tick (the glue's share between ticks).
  static constexpr uint32_t kTickMarginUs = 1000;
  // Tick time a re-probe needs before it is started (a few checked transactions).
  static constexpr uint32_t kProbeReserveUs = 4000;

  // `enabled`: the board has servo joints (arm, head); a lift board refuses every packet.
  BusPassThrough(servo::Transport& link, const servo::BusConfig& bus, Clock& clock,
                 HostLink& host, ServoJoints& joints, bool enabled);

  // BUS_EXCHANGE: checked whole now; ERROR when refused, else kept for the next tick.
  void on_exchange(const proto::Header& h, const proto::BusExchange& m);
  // End of a tick (`tick_start_us` on the board clock): the due re-probes, then the
  // pending exchange, each only if the tick has the time left for it.
  void run(uint32_t tick_start_us, uint32_t period_us);

  bool pending() const { return pending_; }
  uint16_t reprobes_due() const { return reprobe_due_; }

 private:
  static constexpr uint8_t kNoByte = 0xFF;
  // A refusal: error code, and the packet byte it is about (kNoByte: the whole packet).
  struct Refusal {
    proto::ErrorCode code;
    uint8_t byte;
  };
  bool check_packet(const uint8_t* p, size_t n, Refusal& why) const;
  bool check_write(const uint8_t* p, size_t n, Refusal& why) const;
  void refuse_now(const proto::Header& h, const Refusal& why);
  bool servo_powered(uint8_t k) const;
  bool any_joint_powered() const;
  void mark_written(const uint8_t* p, size_t n);
  uint32_t time_left(uint32_t tick_start_us, uint32_t period_us);
  void exchange(uint32_t window_us);
  void reprobe(uint8_t k);
  void add_bus_time(uint32_t dt_us, size_t bytes);

  servo::Transport& link_;
  servo::BusConfig bus_;
  Clock& clock_;
  HostLink& host_;
  ServoJoints& joints_;
  bool enabled_;
  bool pending_;
  uint8_t waited_ticks_;
  proto::Header header_;  // of the pending BUS_EXCHANGE
  uint8_t packet_len_;
  bool listen_;           // a reply is expected (not a broadcast WRITE)
  uint8_t expected_;      // reply bytes of a unicast exchange; 0 = until the line is quiet
  uint16_t reprobe_due_;  // bit k: servo k of the ServoSet is probed before it is used
  uint8_t packet_[kMaxPacket];
};

}  // namespace app
}  // namespace aha
