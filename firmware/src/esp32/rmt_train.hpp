// Step pulses as RMT trains: the arithmetic of the lift board's STEP/DIR playback, kept
// free of Arduino so that it runs in a host test (firmware/test/test_rmt_train).
//
// Hardware model (Arduino-ESP32 2.x, cores/esp32/esp32-hal-rmt.{h,c} over the ESP-IDF 4.4 legacy
// driver/rmt.c; see main.cpp for the calls and why they are safe):
//   - one RMT TX channel per STEP pin, idle level low, a tick of 100 ns (APB 80 MHz / 8);
//   - an item is {duration0:15, level0:1, duration1:15, level1:1}; a duration of 0 ends
//     the train, so no half of a real item may be 0;
//   - a train of fewer items than the channel memory (RMT_MEM_128: 128 items) is copied
//     into the RMT RAM by rmtWrite and ended by the driver's own 0 item: the caller's
//     buffer is free again when rmtWrite returns and no refill interrupt is involved;
//   - rmtWrite on a channel that is still sending cuts that train and then *blocks* until
//     the item in progress ends, so a train is only started once the last one is over;
//   - rmtEnd (TX) calls rmt_tx_stop, which on the ESP32 (no asynchronous TX stop in
//     hardware) writes the end marker over item 0 and rewinds the read pointer: nothing
//     after the item in progress is sent. Every rising edge opens an item ({high pulse,
//     low gap}; long gaps go on as {low, low} items), so no rising edge can follow a stop.
//     Whether the item in progress finishes or the output drops to idle at once is not
//     documented: a pulse in progress is either finished or cut short (it counts as output).
//
// StepPlayer (a lift::StepDir) queues one tick's edges with their absolute times (the
// tick's scheduled start + a fixed lead) and plays them as trains, one segment at a time:
// a segment is a run of steps without a direction change. Inside a segment every time is
// hardware time (exact to the 100 ns grid, rounded up). Between segments the player knows
// the start of the previous train only between two clock readings (before and after the
// start call), and keeps the timing rules against those bounds:
//   - DIR is written only when the previous train is over and its last falling edge is at
//     least dir_hold_ns old (upper bound), always before the next train is started, and
//     that train opens with at least dir_setup_ns of low (strict: setup and hold can only
//     grow);
//   - the first rising edge of a train is at its planned time, or later: never earlier
//     than min_period_ns after the previous rising edge's *lower* bound, so at a segment
//     boundary the period can come out short of the rule by the previous train's start
//     uncertainty (the length of the rmtWrite call, estimated at some 10 us and not
//     measured, plus 1 us of clock resolution), never more. The min period is a rate
//     rule, not an electrical one; pulse width and low time are exact in any case;
//   - a late start (the loop did not come round in time) delays the whole segment; the
//     delay is absorbed at the next boundary with slack above the min period.
// No heap, fixed capacities; a queue overflow refuses the edge and is counted.
#pragma once
#include <stdint.h>

#include "step_dir.hpp"
#include "step_generator.hpp"

namespace aha::esp32 {

// ---- RMT items (the 2.x rmt_data_t layout, as its `val` word) ---------------------------

constexpr uint32_t kRmtTickNs = 100;           // APB 80 MHz / divider 8
constexpr uint32_t kRmtMaxDuration = 0x7fffu;  // 15-bit duration field
constexpr uint32_t kRmtTrainCapacity = 120;    // items per train; RMT_MEM_128 holds 128
                                               // (the driver adds its end item): margin 7

constexpr uint32_t rmt_item(uint32_t d0, bool l0, uint32_t d1, bool l1) {
  return (d0 & kRmtMaxDuration) | (l0 ? 1u << 15 : 0u) | ((d1 & kRmtMaxDuration) << 16) |
         (l1 ? 1u << 31 : 0u);
}
constexpr uint32_t item_duration0(uint32_t v) { return v & kRmtMaxDuration; }
constexpr bool item_level0(uint32_t v) { return (v >> 15) & 1u; }
constexpr uint32_t item_duration1(uint32_t v) { return (v >> 16) & kRmtMaxDuration; }
constexpr bool item_level1(uint32_t v) { return (v >> 31) & 1u; }

// ns to RMT ticks, rounded up (a duration never comes out shorter than asked).
constexpr uint32_t ns_to_ticks(uint64_t ns) {
  return static_cast<uint32_t>((ns + kRmtTickNs - 1u) / kRmtTickNs);
}

// Appends `ticks` (>= 2, or 0 for nothing) of low as whole {low, low} items, so that
// the item after them starts on an item boundary. False when out of capacity.
inline bool append_low_items(uint32_t ticks, uint32_t* items, uint32_t capacity, uint32_t& n) {
  if (ticks == 1u) return false;  // a single tick fits no item (no half may be 0)
  while (ticks > 0u) {
    uint32_t chunk = ticks < 2u * kRmtMaxDuration ? ticks : 2u * kRmtMaxDuration;
    if (ticks - chunk == 1u) --chunk;  // never leave a single tick: it fits no item
    if (n >= capacity) return false;
    const uint32_t a = chunk / 2u;
    items[n++] = rmt_item(a, false, chunk - a, false);
    ticks -= chunk;
  }
  return true;
}

// One train of step pulses: rising edges at rise_ticks[i] (ticks from the train start,
// increasing, each at least 2 * pulse_ticks after the last: the generator's equal high
// and minimum low time), high for pulse_ticks (1..32767), then low for tail_ticks (>= 1)
// after the last pulse. rise_ticks[0] is 0 or >= 2 (the lead must fill whole items).
// Every rising edge opens an item {high pulse, low}; the rest of a long gap follows as
// {low, low} items. Returns the item count (the train lasts *total_ticks), 0 when it does
// not fit in `capacity` items or the input breaks a rule above (nothing may be sent).
inline uint32_t build_train(const uint32_t* rise_ticks, uint32_t n, uint32_t pulse_ticks,
                            uint32_t tail_ticks, uint32_t* items, uint32_t capacity,
                            uint64_t* total_ticks = nullptr) {
  if (n == 0u || pulse_ticks == 0u || pulse_ticks > kRmtMaxDuration || tail_ticks == 0u ||
      rise_ticks[0] == 1u)
    return 0;
  uint32_t count = 0;
  if (!append_low_items(rise_ticks[0], items, capacity, count)) return 0;
  for (uint32_t i = 0; i < n; ++i) {
    uint32_t gap = tail_ticks;
    if (i + 1u < n) {
      if (rise_ticks[i + 1u] < rise_ticks[i] || rise_ticks[i + 1u] - rise_ticks[i] < 2u * pulse_ticks)
        return 0;
      gap = rise_ticks[i + 1u] - rise_ticks[i] - pulse_ticks;
    }
    uint32_t first = gap < kRmtMaxDuration ? gap : kRmtMaxDuration;
    if (gap - first == 1u) --first;  // the remainder must fill whole items (>= 2 ticks)
    if (count >= capacity) return 0;
    items[count++] = rmt_item(pulse_ticks, true, first, false);
    if (!append_low_items(gap - first, items, capacity, count)) return 0;
  }
  if (total_ticks != nullptr)
    *total_ticks = static_cast<uint64_t>(rise_ticks[n - 1u]) + pulse_ticks + tail_ticks;
  return count;
}

// Sum of every duration of a train, ticks (what the hardware will take to send it).
inline uint64_t train_ticks(const uint32_t* items, uint32_t n) {
  uint64_t t = 0;
  for (uint32_t i = 0; i < n; ++i) t += item_duration0(items[i]) + item_duration1(items[i]);
  return t;
}

// Rising edges of a train (ticks from its start) that began at or before `elapsed_ticks`.
inline uint32_t rises_by(const uint32_t* rise_ticks, uint32_t n, uint64_t elapsed_ticks) {
  uint32_t k = 0;
  while (k < n && rise_ticks[k] <= elapsed_ticks) ++k;
  return k;
}

// ---- the playback --------------------------------------------------------------------

// What the player drives: the RMT channel and DIR GPIO of one axis, and the clock.
class StepPort {
 public:
  // The clock in us: the true time lies in [now_us(), now_us() + 1).
  virtual uint64_t now_us() = 0;
  virtual void write_dir(bool level) = 0;
  // Starts a train now (the player never does so while the last one can still run).
  virtual bool start_train(const uint32_t* items, uint32_t n) = 0;
  // Stops the train at the end of the item in progress.
  virtual void stop_train() = 0;

 protected:
  ~StepPort() = default;
};

class StepPlayer final : public lift::StepDir {
 public:
  static constexpr uint32_t kQueue = 256;        // edges: 4 ticks of 64 steps
  static constexpr uint32_t kSegmentSteps = 64;  // steps per train at most
  static constexpr uint64_t kEndMarginNs = 10000;  // after a train's end, before the next
                                                   // (the driver's end ISR must have run)

  explicit StepPlayer(StepPort& port) : port_(port) {}

  // A new plan: its edges are at (origin_us + lead_us) us + at_ns. origin_us is the
  // tick's *scheduled* start, so that consecutive plans sit exactly one tick apart.
  void begin_plan(uint64_t origin_us, uint32_t lead_us, const lift::StepTiming& timing) {
    origin_ns_ = (origin_us + lead_us) * 1000u;
    timing_ = timing;
    ++seq_;
    output_current_ = 0;
  }

  void set_direction(bool level, uint32_t at_ns) override {
    push(Edge{origin_ns_ + at_ns, seq_, level ? kDirHigh : kDirLow});
  }
  void step(uint32_t at_ns) override { push(Edge{origin_ns_ + at_ns, seq_, kStep}); }

  // Stops the pulses now and drops every queued edge. Returns how many steps of the
  // current plan were output: exact for finished trains; for the train in progress the
  // rising edges whose lower-bound time is not after the moment of the stop (off by one
  // only when an edge falls within that train's start uncertainty of the stop, counted in
  // ambiguous_cancels()). Steps of an earlier plan still queued (the playback runs up to
  // the lead behind the plan) are dropped as well and only counted in dropped_earlier():
  // the StepDir interface cannot report them.
  uint32_t cancel() override {
    const uint64_t t0 = now_ns();
    port_.stop_train();
    const uint64_t t1 = now_ns() + 1000u;
    uint32_t n = output_current_;
    if (active_) {
      for (uint32_t i = 0; i < seg_n_; ++i) {
        const uint64_t lo = seg_start_lo_ + seg_rise_ns_[i];
        const uint64_t hi = seg_start_hi_ + seg_rise_ns_[i];
        const bool out = lo <= t0;               // the estimate
        if (hi > t0 && lo <= t1) ++ambiguous_;   // neither surely out nor surely not
        if (seg_seq_[i] == seq_) {
          if (out) ++n;
        } else if (!out) {
          ++dropped_earlier_;
        }
      }
      seg_n_ = 0;  // counted: the train stays "busy" until its planned end (conservative)
    }
    while (head_ != tail_) {
      const Edge& e = queue_[head_++ % kQueue];
      if (e.kind == kStep && e.seq != seq_) ++dropped_earlier_;
    }
    output_current_ = n;
    return n;
  }

  // Starts what can be started: call right after planning and from every loop pass.
  void service() {
    const uint64_t now = now_ns();
    if (active_) {
      if (now < busy_until_) return;
      finish_segment();
    }
    while (head_ != tail_ && queue_[head_ % kQueue].kind != kStep) {
      // Hold: after the last falling edge (upper bound); the train is over (above).
      if (now < last_fall_hi_ + timing_.dir_hold_ns) return;
      const Edge& e = queue_[head_++ % kQueue];
      port_.write_dir(e.kind == kDirHigh);
      dir_written_hi_ = now_ns() + 1000u;
      dir_pending_setup_ = true;
      ++dir_writes_;
    }
    if (head_ != tail_) start_segment();
  }

  bool busy() const { return active_ || head_ != tail_; }
  uint32_t queued() const { return tail_ - head_; }
  uint32_t overflows() const { return overflows_; }
  uint32_t dropped_earlier() const { return dropped_earlier_; }
  uint32_t ambiguous_cancels() const { return ambiguous_; }
  uint32_t failed_starts() const { return failed_starts_; }
  uint32_t dir_writes() const { return dir_writes_; }

 private:
  enum Kind : uint8_t { kStep, kDirLow, kDirHigh };
  struct Edge {
    uint64_t at_ns;
    uint32_t seq;
    Kind kind;
  };

  uint64_t now_ns() { return port_.now_us() * 1000u; }

  void push(const Edge& e) {
    if (tail_ - head_ >= kQueue) {
      ++overflows_;
      return;
    }
    queue_[tail_++ % kQueue] = e;
  }

  void finish_segment() {
    for (uint32_t i = 0; i < seg_n_; ++i)
      if (seg_seq_[i] == seq_) ++output_current_;
    seg_n_ = 0;
    active_ = false;
  }

  // The steps at the head of the queue (up to a direction edge) as one train.
  void start_segment() {
    uint32_t n = 0;
    while (n < kSegmentSteps && head_ + n != tail_ && queue_[(head_ + n) % kQueue].kind == kStep)
      ++n;
    const uint32_t pulse = ns_to_ticks(timing_.pulse_ns);
    const uint64_t t_before = now_ns();  // <= the train's true start
    const uint64_t first_at = queue_[head_ % kQueue].at_ns;
    // Earliest first rising edge, as a time: planned, min period, dir setup, "now".
    uint64_t first = first_at;
    if (have_rise_ && last_rise_lo_ + timing_.min_period_ns > first)
      first = last_rise_lo_ + timing_.min_period_ns;
    uint64_t lead_ns = first > t_before ? first - t_before : 0u;
    if (dir_pending_setup_) {
      // The train starts after t_before >= the DIR write's lower bound; measure the setup
      // from the write's upper bound to keep it strict.
      const uint64_t need = dir_written_hi_ + timing_.dir_setup_ns;
      const uint64_t setup_lead = need > t_before ? need - t_before : 0u;
      if (setup_lead > lead_ns) lead_ns = setup_lead;
    }
    uint32_t rise[kSegmentSteps] = {};
    uint32_t count = 0;
    uint64_t total = 0;
    for (;;) {
      uint32_t t = ns_to_ticks(lead_ns);
      if (t == 1u) t = 2u;  // a lead fills whole {low, low} items
      for (uint32_t i = 0; i < n; ++i) {
        if (i > 0) {
          const uint64_t planned =
              queue_[(head_ + i) % kQueue].at_ns - first_at;  // from the first edge
          const uint64_t at = static_cast<uint64_t>(rise[0]) + ns_to_ticks(planned);
          const uint64_t min = static_cast<uint64_t>(t) + 2u * pulse;
          t = static_cast<uint32_t>(at > min ? at : min);
        }
        rise[i] = t;
      }
      count = build_train(rise, n, pulse, 1u, items_, kRmtTrainCapacity, &total);
      if (count > 0u || n <= 1u) break;
      n = (n + 1u) / 2u;  // long gaps: fewer steps per train
    }
    if (count == 0u || !port_.start_train(items_, count)) {
      // Cannot be sent (invalid timing or no channel): drop the steps, they are lost.
      ++failed_starts_;
      head_ += n;
      return;
    }
    const uint64_t t_after = now_ns() + 1000u;  // >= the train's true start
    seg_start_lo_ = t_before;
    seg_start_hi_ = t_after;
    for (uint32_t i = 0; i < n; ++i) {
      seg_rise_ns_[i] = static_cast<uint64_t>(rise[i]) * kRmtTickNs;
      seg_seq_[i] = queue_[(head_ + i) % kQueue].seq;
    }
    seg_n_ = n;
    head_ += n;
    active_ = true;
    have_rise_ = true;
    last_rise_lo_ = t_before + seg_rise_ns_[n - 1u];
    last_fall_hi_ = t_after + seg_rise_ns_[n - 1u] + static_cast<uint64_t>(pulse) * kRmtTickNs;
    busy_until_ = t_after + total * kRmtTickNs + kEndMarginNs;
    dir_pending_setup_ = false;
  }

  StepPort& port_;
  lift::StepTiming timing_{2500u, 5000u, 5000u, 250000u};
  uint64_t origin_ns_ = 0;
  uint32_t seq_ = 0;
  uint32_t output_current_ = 0;

  Edge queue_[kQueue] = {};
  uint32_t head_ = 0;
  uint32_t tail_ = 0;

  uint32_t items_[kRmtTrainCapacity] = {};
  bool active_ = false;
  uint64_t seg_start_lo_ = 0;
  uint64_t seg_start_hi_ = 0;
  uint64_t seg_rise_ns_[kSegmentSteps] = {};
  uint32_t seg_seq_[kSegmentSteps] = {};
  uint32_t seg_n_ = 0;
  uint64_t busy_until_ = 0;

  bool have_rise_ = false;
  uint64_t last_rise_lo_ = 0;
  uint64_t last_fall_hi_ = 0;
  uint64_t dir_written_hi_ = 0;
  bool dir_pending_setup_ = false;

  uint32_t overflows_ = 0;
  uint32_t dropped_earlier_ = 0;
  uint32_t ambiguous_ = 0;
  uint32_t failed_starts_ = 0;
  uint32_t dir_writes_ = 0;
};

}  // namespace aha::esp32
