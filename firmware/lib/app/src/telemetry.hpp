// TELEMETRY every divider-th tick and SERVO_HEALTH every health period, built from the
// joint groups and the servos.
#pragma once

#include <stdint.h>

#include "host_link.hpp"
#include "joint_group.hpp"
#include "servo_set.hpp"

namespace aha {
namespace app {

// The previous tick's timing, carried by TELEMETRY (this tick is still running).
struct TickTiming {
  uint32_t tick_us;
  uint32_t bus_us;
  uint32_t overruns;
};

class TelemetrySender {
 public:
  // divider 0: no TELEMETRY; health_period_ms 0: no SERVO_HEALTH (at most 60 s).
  TelemetrySender(HostLink& host, uint8_t divider, uint16_t health_period_ms);

  // SET_TELEMETRY: the first SERVO_HEALTH goes out at the next tick.
  void configure(uint8_t divider, uint16_t health_period_ms, uint32_t now_us);
  // A new tick period: the divider changes so that TELEMETRY keeps its period in time
  // (the nearest whole number of ticks, 1-255), and with it the link load.
  void set_period(uint32_t old_period_us, uint32_t new_period_us);
  uint8_t divider() const { return divider_; }
  bool health_on() const { return health_period_ms_ != 0; }

  void send_telemetry(uint32_t tick, uint32_t now_us, uint16_t status, JointGroup* const* groups,
                      uint8_t n_groups, const ServoSet& servos, const TickTiming& timing);
  void send_health(uint32_t now_us, const ServoSet& servos);
  // LINK_STATS, the answer to GET_LINK_STATS: the host link's counters and each board
  // servo's bus counters, in the order of TELEMETRY.motors.
  void send_link_stats(uint32_t watchdog_trips, const ServoSet& servos);

 private:
  HostLink& host_;
  uint8_t divider_;
  uint16_t health_period_ms_;
  uint32_t last_health_us_;
};

}  // namespace app
}  // namespace aha
