#include "telemetry.hpp"

#include "app_config.hpp"
#include "board_common.hpp"

namespace aha {
namespace app {

TelemetrySender::TelemetrySender(HostLink& host, uint8_t divider, uint16_t health_period_ms)
    : host_(host),
      divider_(divider),
      health_period_ms_(health_period_ms > 60000 ? uint16_t{60000} : health_period_ms),
      last_health_us_(0) {}

void TelemetrySender::configure(uint8_t divider, uint16_t health_period_ms, uint32_t now_us) {
  divider_ = divider;
  health_period_ms_ = health_period_ms;
  last_health_us_ = now_us - static_cast<uint32_t>(health_period_ms) * 1000u;
}

void TelemetrySender::set_period(uint32_t old_period_us, uint32_t new_period_us) {
  if (divider_ == 0) return;
  const uint32_t every_us = static_cast<uint32_t>(divider_) * old_period_us;
  divider_ = static_cast<uint8_t>(ticks_for(every_us, new_period_us, 1u, 0xFFu));
}

void TelemetrySender::send_telemetry(uint32_t tick, uint32_t now_us, uint16_t status,
                                     JointGroup* const* groups, uint8_t n_groups,
                                     const ServoSet& servos, const TickTiming& timing) {
  if (divider_ == 0 || tick % divider_ != 0) return;
  proto::Telemetry m;
  m.tick = tick;
  m.time_us = now_us;
  m.status = status;
  m.joints_count = 0;
  for (uint8_t g = 0; g < n_groups; ++g) groups[g]->report(m);
  m.motors_count = servos.count();
  m.positions_count = servos.count();
  for (uint8_t k = 0; k < servos.count(); ++k) {
    m.motors[k].pwm = servos.at(k).pwm;
    m.positions[k].raw = static_cast<int16_t>(servos.at(k).raw);
  }
  m.tick_time_us = saturate16(timing.tick_us);
  m.bus_time_us = saturate16(timing.bus_us);
  m.overruns = timing.overruns;
  host_.send(m);
}

void TelemetrySender::send_health(uint32_t now_us, const ServoSet& servos) {
  if (health_period_ms_ == 0) return;
  const uint32_t period = static_cast<uint32_t>(health_period_ms_) * 1000u;
  if (now_us - last_health_us_ < period) return;
  last_health_us_ = now_us;
  proto::ServoHealth m;
  uint8_t n = 0;
  for (uint8_t k = 0; k < servos.count(); ++k) {
    const ServoRun& s = servos.at(k);
    if (!s.health_valid) continue;
    proto::ServoState& o = m.servos[n++];
    o.servo_id = s.id;
    o.temperature = clampf(static_cast<float>(s.health.temperature_c), -40.0f, 200.0f);
    o.voltage = clampf(static_cast<float>(s.health.voltage_dv) * 0.1f, 0.0f, 30.0f);
    const int16_t load = s.health.load;
    o.load = load > 1000 ? int16_t{1000} : (load < -1000 ? int16_t{-1000} : load);
    o.error = s.error_bits;
    const servo::ServoCounters* c = servos.bus().counters(s.id);
    uint32_t errors = 0;
    if (c != nullptr) {
      errors = c->timeouts + c->truncated + c->checksum_errors + c->length_errors + c->wrong_id;
    }
    o.comm_errors = saturate16(errors);
  }
  m.servos_count = n;
  host_.send(m);
}

void TelemetrySender::send_link_stats(uint32_t watchdog_trips, const ServoSet& servos) {
  const HostLink::Counters& c = host_.counters();
  const proto::Counters& r = c.rejected;
  proto::LinkStats m;
  m.frames_ok = c.frames_ok;
  m.crc_mismatch = r.crc_mismatch;
  m.frame_overrun = r.frame_overrun;
  m.bad_cobs = r.bad_cobs;
  m.short_frame = r.short_frame;
  m.bad_version = r.bad_version;
  m.unknown_message = r.unknown_message;
  m.wrong_direction = r.wrong_direction;
  m.bad_length = r.bad_length;
  m.bad_value = r.bad_value;
  m.seq_gaps = c.seq_gaps;
  m.commands_refused = c.commands_refused;
  // This frame is not counted yet: the host sees what was sent before it.
  m.frames_sent = c.frames_sent;
  m.frames_dropped = c.frames_dropped;
  m.watchdog_trips = watchdog_trips;
  m.servos_count = servos.count();
  for (uint8_t k = 0; k < servos.count(); ++k) {
    proto::ServoBusStats& o = m.servos[k];
    const uint8_t id = servos.at(k).id;
    const servo::ServoCounters* s = servos.bus().counters(id);
    o.servo_id = id;
    o.requests = s != nullptr ? s->requests : 0u;
    o.timeouts = s != nullptr ? s->timeouts : 0u;
    o.checksum_errors = s != nullptr ? s->checksum_errors : 0u;
    o.malformed = s != nullptr ? s->truncated + s->length_errors + s->wrong_id : 0u;
    o.error_replies = s != nullptr ? s->error_replies : 0u;
    o.error_bits = s != nullptr ? s->last_error_bits : uint8_t{0};
  }
  host_.send(m);
}

}  // namespace app
}  // namespace aha
