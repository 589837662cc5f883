// The lift board's RMT playback (firmware/src/esp32/rmt_train.hpp) against a model of
// the hardware: items are decoded into pin edges the way the RMT sends them, the clock
// reads in whole us, a train starts somewhere inside the start call.
#include "../aha_test_main.hpp"

#include <math.h>
#include <stdint.h>

#include <vector>

#include "rmt_train.hpp"
#include "step_generator.hpp"

using namespace aha::esp32;
using aha::lift::StepGenerator;
using aha::lift::StepTiming;

namespace {

struct Span {
  bool level;
  uint32_t ticks;
};

// Halves of a train in send order; checks the 2.x item rules on the way.
std::vector<Span> decode(const uint32_t* items, uint32_t n) {
  std::vector<Span> out;
  for (uint32_t i = 0; i < n; ++i) {
    REQUIRE(item_duration0(items[i]) > 0u);  // a 0 would end the train here
    REQUIRE(item_duration1(items[i]) > 0u);
    REQUIRE_FALSE(item_level1(items[i]));    // a rising edge only ever opens an item
    out.push_back({item_level0(items[i]), item_duration0(items[i])});
    out.push_back({item_level1(items[i]), item_duration1(items[i])});
  }
  return out;
}

// Rising edges (ticks from the start) and the high time of each pulse.
void pulses(const std::vector<Span>& spans, std::vector<uint64_t>& rises,
            std::vector<uint64_t>& widths) {
  uint64_t t = 0;
  bool level = false;
  for (const Span& s : spans) {
    if (s.level && !level) {
      rises.push_back(t);
      widths.push_back(0);
    }
    if (s.level) widths.back() += s.ticks;
    level = s.level;
    t += s.ticks;
  }
}

}  // namespace

TEST_CASE("build_train: edges at the planned ticks, exact widths, durations sum up") {
  const uint32_t rise[] = {0, 3125, 6250, 9375};
  uint32_t items[16];
  uint64_t total = 0;
  const uint32_t n = build_train(rise, 4, 25, 7, items, 16, &total);
  REQUIRE(n == 4);
  CHECK(total == 9375u + 25u + 7u);
  CHECK(train_ticks(items, n) == total);
  std::vector<uint64_t> r, w;
  pulses(decode(items, n), r, w);
  REQUIRE(r.size() == 4);
  for (size_t i = 0; i < 4; ++i) {
    CHECK(r[i] == rise[i]);
    CHECK(w[i] == 25u);
  }
  CHECK(items[0] == rmt_item(25, true, 3100, false));
}

TEST_CASE("build_train: a lead and long gaps are split into 15-bit halves") {
  // lead 100000 ticks (10 ms), a gap of exactly 32767 + 1 + 25 (remainder of one tick),
  // and a gap of 200000 ticks.
  const uint32_t rise[] = {100000, 100000 + 25 + 32768, 100000 + 25 + 32768 + 200025};
  uint32_t items[32];
  uint64_t total = 0;
  const uint32_t n = build_train(rise, 3, 25, 1, items, 32, &total);
  REQUIRE(n > 3);
  CHECK(train_ticks(items, n) == total);
  CHECK(total == uint64_t{rise[2]} + 25u + 1u);
  std::vector<uint64_t> r, w;
  pulses(decode(items, n), r, w);
  REQUIRE(r.size() == 3);
  for (size_t i = 0; i < 3; ++i) {
    CHECK(r[i] == rise[i]);
    CHECK(w[i] == 25u);
  }
  // 100000 ticks of lead need 4 halves (2 items) of at most 32767.
  CHECK_FALSE(item_level0(items[0]));
  CHECK(item_duration0(items[0]) + item_duration1(items[0]) + item_duration0(items[1]) +
            item_duration1(items[1]) ==
        100000u);
  CHECK(item_level0(items[2]));
}

TEST_CASE("build_train: no split leaves a lone tick (it would fit no item)") {
  // A lead of 2 * 32767 + 1 ticks and a gap whose rest after the pulse item is the same.
  const uint32_t lead = 2u * kRmtMaxDuration + 1u;
  const uint32_t rise[] = {lead, lead + 25u + kRmtMaxDuration + lead};
  uint32_t items[16];
  uint64_t total = 0;
  const uint32_t n = build_train(rise, 2, 25, 1, items, 16, &total);
  REQUIRE(n > 0u);
  CHECK(train_ticks(items, n) == total);
  std::vector<uint64_t> r, w;
  pulses(decode(items, n), r, w);
  REQUIRE(r.size() == 2);
  CHECK(r[0] == rise[0]);
  CHECK(r[1] == rise[1]);
}

TEST_CASE("build_train: refuses what the hardware cannot send") {
  uint32_t items[64];
  SUBCASE("capacity overflow") {
    uint32_t rise[20];
    for (uint32_t i = 0; i < 20; ++i) rise[i] = i * 100000u;  // every gap needs 2 more items
    CHECK(build_train(rise, 20, 25, 1, items, 30) == 0u);
    CHECK(build_train(rise, 20, 25, 1, items, 64) > 30u);
  }
  SUBCASE("exactly full") {
    const uint32_t rise[] = {0, 100, 200};
    CHECK(build_train(rise, 3, 25, 1, items, 3) == 3u);
    CHECK(build_train(rise, 3, 25, 1, items, 2) == 0u);
  }
  SUBCASE("bad input") {
    const uint32_t close[] = {0, 49};  // low time < high time
    CHECK(build_train(close, 2, 25, 1, items, 64) == 0u);
    const uint32_t back[] = {100, 0};
    CHECK(build_train(back, 2, 25, 1, items, 64) == 0u);
    const uint32_t one[] = {1};  // a 1-tick lead fits no item
    CHECK(build_train(one, 1, 25, 1, items, 64) == 0u);
    const uint32_t ok[] = {2};
    CHECK(build_train(ok, 1, 25, 1, items, 64) == 2u);
    CHECK(build_train(ok, 1, 0, 1, items, 64) == 0u);
    CHECK(build_train(ok, 1, 40000, 1, items, 64) == 0u);  // > 15 bits of high
    CHECK(build_train(ok, 0, 25, 1, items, 64) == 0u);
  }
}

TEST_CASE("rises_by counts the edges sent by an elapsed time") {
  const uint32_t rise[] = {10, 20, 30};
  CHECK(rises_by(rise, 3, 0) == 0u);
  CHECK(rises_by(rise, 3, 10) == 1u);
  CHECK(rises_by(rise, 3, 29) == 2u);
  CHECK(rises_by(rise, 3, 1000) == 3u);
  CHECK(ns_to_ticks(2500) == 25u);
  CHECK(ns_to_ticks(2501) == 26u);
  CHECK(ns_to_ticks(0) == 0u);
}

namespace {

// The RMT channel, DIR pin and clock of one axis, simulated in ns.
struct FakePort final : StepPort {
  uint64_t t_ns = 0;
  uint64_t call_ns = 8000;   // a start call takes this long...
  uint64_t hw_at_ns = 5000;  // ...and the hardware starts this far into it
  bool dir = false;
  struct Rise {
    uint64_t at;
    uint64_t width;
    bool dir;
  };
  std::vector<Rise> rises;            // what reached the STEP pin
  std::vector<uint64_t> dir_writes;   // times of DIR writes
  std::vector<uint64_t> falls_ok;     // falling edges, for the hold check
  uint64_t busy_until = 0;
  size_t pending_from = 0;  // rises of the running train (removable by a stop)
  uint64_t stop_at = UINT64_MAX;
  bool overlapped = false;
  uint32_t trains = 0;

  uint64_t now_us() override { return t_ns / 1000u; }
  void write_dir(bool level) override {
    dir = level;
    dir_writes.push_back(t_ns);
    t_ns += 200;
  }
  bool start_train(const uint32_t* items, uint32_t n) override {
    const uint64_t start = t_ns + hw_at_ns;
    if (start < busy_until) overlapped = true;  // would cut the last train and block
    std::vector<uint64_t> r, w;
    pulses(decode(items, n), r, w);
    pending_from = rises.size();
    for (size_t i = 0; i < r.size(); ++i)
      rises.push_back({start + r[i] * kRmtTickNs, w[i] * kRmtTickNs, dir});
    busy_until = start + train_ticks(items, n) * kRmtTickNs;
    t_ns += call_ns;
    ++trains;
    return true;
  }
  void stop_train() override {
    // No rising edge after the stop (each opens an item; the item in progress may end).
    std::vector<Rise> kept(rises.begin(), rises.begin() + static_cast<long>(pending_from));
    for (size_t i = pending_from; i < rises.size(); ++i)
      if (rises[i].at <= t_ns) kept.push_back(rises[i]);
    rises = kept;
    pending_from = rises.size();
    stop_at = t_ns;
    t_ns += 1000;
  }
};

// Records the generator's plan (absolute ns) and forwards it to the player.
struct Tee final : aha::lift::StepDir {
  StepPlayer& player;
  uint64_t origin_ns = 0;
  std::vector<uint64_t> steps;
  uint32_t n_dir = 0;
  explicit Tee(StepPlayer& p) : player(p) {}
  void set_direction(bool level, uint32_t at_ns) override {
    ++n_dir;
    player.set_direction(level, at_ns);
  }
  void step(uint32_t at_ns) override {
    steps.push_back(origin_ns + at_ns);
    player.step(at_ns);
  }
  uint32_t cancel() override { return player.cancel(); }
};

struct Run {
  FakePort port;
  StepPlayer player{port};
  Tee tee{player};
  StepGenerator gen;
  StepTiming timing{2500u, 5000u, 5000u, 250000u};
  uint32_t tick_us = 5000;
  uint32_t lead_us = 1000;
  uint64_t latency_ns = 37000;  // loop: from the scheduled tick to the plan
  uint64_t poll_ns = 23000;     // loop pass
  double cmd = 0.0;             // command in steps
  uint32_t tick = 0;

  Run() { REQUIRE(gen.set_timing(timing) == aha::lift::Status::Ok); }

  // One tick: the command moves by `delta` steps.
  void step_tick(double delta, uint64_t extra_latency_ns = 0) {
    const uint64_t origin_us = uint64_t{tick} * tick_us + 100000u;
    const uint64_t next_ns = (origin_us + tick_us) * 1000u;
    port.t_ns = origin_us * 1000u + latency_ns + extra_latency_ns;
    player.begin_plan(origin_us, lead_us, timing);
    tee.origin_ns = (origin_us + lead_us) * 1000u;
    gen.plan(static_cast<float>(cmd), static_cast<float>(cmd + delta), tick_us * 1000u, tee);
    cmd += delta;
    player.service();
    while (port.t_ns < next_ns) {
      port.t_ns += poll_ns;
      player.service();
    }
    ++tick;
  }
  void drain() {
    for (int i = 0; i < 20; ++i) step_tick(0.0);
  }

  // The pin waveform keeps every rule; returns the largest lateness against the plan.
  uint64_t check_rules(uint64_t period_slack_ns) const {
    const auto& r = port.rises;
    const uint64_t width = ns_to_ticks(timing.pulse_ns) * kRmtTickNs;
    for (size_t i = 0; i < r.size(); ++i) {
      CHECK(r[i].width == width);
      if (i > 0) CHECK(r[i].at + period_slack_ns >= r[i - 1].at + timing.min_period_ns);
    }
    // Every DIR write: hold after the last fall before it, setup before the next rise.
    for (uint64_t w : port.dir_writes) {
      for (size_t i = 0; i < r.size(); ++i) {
        if (r[i].at < w) CHECK(r[i].at + r[i].width + timing.dir_hold_ns <= w);
        if (r[i].at >= w) {
          CHECK(r[i].at >= w + timing.dir_setup_ns);
          break;
        }
      }
    }
    CHECK_FALSE(port.overlapped);
    uint64_t late = 0;
    REQUIRE(r.size() == tee.steps.size());
    for (size_t i = 0; i < r.size(); ++i) {
      CHECK(r[i].at >= tee.steps[i]);  // never early
      if (r[i].at - tee.steps[i] > late) late = r[i].at - tee.steps[i];
    }
    return late;
  }

  int32_t pin_position() const {
    int32_t p = 0;
    for (const auto& x : port.rises) p += x.dir ? 1 : -1;
    return p;
  }
};

}  // namespace

TEST_CASE("StepPlayer: a move and back at full speed keeps every rule, on time") {
  Run run;
  // Accelerate to 3200 steps/s (16 per tick), cruise, brake, reverse, come back.
  double v = 0.0;
  for (int i = 0; i < 16; ++i) run.step_tick(v += 1.0);
  for (int i = 0; i < 40; ++i) run.step_tick(v);
  for (int i = 0; i < 32; ++i) run.step_tick(v -= 1.0);
  for (int i = 0; i < 40; ++i) run.step_tick(v);
  for (int i = 0; i < 16; ++i) run.step_tick(v += 1.0);
  run.drain();
  REQUIRE(run.tee.steps.size() > 1000u);
  CHECK(run.port.rises.size() == run.tee.steps.size());
  CHECK(run.pin_position() == run.gen.position_steps());
  CHECK(run.player.dir_writes() == run.tee.n_dir);
  CHECK(run.player.failed_starts() == 0u);
  CHECK(run.player.overflows() == 0u);
  // Inside a train exact; a train starts within the start call (8 us) of its plan.
  const uint64_t late = run.check_rules(run.port.call_ns + 1000u);
  CHECK(late <= run.port.call_ns + 1000u);
}

TEST_CASE("StepPlayer: reversals inside a tick and slow steps") {
  Run run;
  // A wobble: the command swings +-3 steps around 0, reversing mid-tick.
  for (int i = 0; i < 200; ++i) {
    const double target = 3.0 * sin(0.37 * i);
    run.step_tick(target - run.cmd);
  }
  // Very slow: one step every few ticks (long gaps, split items).
  for (int i = 0; i < 40; ++i) run.step_tick(0.3);
  run.drain();
  CHECK(run.tee.n_dir > 20u);
  CHECK(run.port.rises.size() == run.tee.steps.size());
  CHECK(run.pin_position() == run.gen.position_steps());
  run.check_rules(run.port.call_ns + 1000u);
}

TEST_CASE("StepPlayer: a loop later than the lead delays, never breaks a rule") {
  Run run;
  double v = 0.0;
  for (int i = 0; i < 16; ++i) run.step_tick(v += 1.0);
  for (int i = 0; i < 30; ++i) run.step_tick(v, i % 7 == 3 ? 1600000u : 0u);  // 1.6 ms late
  for (int i = 0; i < 16; ++i) run.step_tick(v -= 1.0);
  for (int i = 0; i < 10; ++i) run.step_tick(-2.0, i % 3 == 0 ? 900000u : 0u);
  run.drain();
  CHECK(run.port.rises.size() == run.tee.steps.size());
  CHECK(run.pin_position() == run.gen.position_steps());
  const uint64_t late = run.check_rules(run.port.call_ns + 1000u);
  CHECK(late > 300000u);     // it was late (the first step of a tick is not at 0)...
  CHECK(late < 5000000u);    // ...but caught up within a tick
}

TEST_CASE("StepPlayer: cancel stops at once and reports the steps output") {
  Run run;
  double v = 0.0;
  for (int i = 0; i < 16; ++i) run.step_tick(v += 1.0);
  // Plan one more tick, then cancel 2.3 ms into its playback.
  const uint64_t origin_us = uint64_t{run.tick} * run.tick_us + 100000u;
  run.port.t_ns = origin_us * 1000u + run.latency_ns;
  run.player.begin_plan(origin_us, run.lead_us, run.timing);
  run.tee.origin_ns = (origin_us + run.lead_us) * 1000u;
  const size_t before = run.tee.steps.size();
  const uint32_t planned = run.gen.plan(static_cast<float>(run.cmd),
                                        static_cast<float>(run.cmd + v), 5000000u, run.tee);
  REQUIRE(planned == 16u);
  run.player.service();
  const uint64_t cancel_at = (origin_us + run.lead_us) * 1000u + 2300000u;
  while (run.port.t_ns < cancel_at) {
    run.port.t_ns += run.poll_ns;
    run.player.service();
  }
  run.gen.cancel(run.tee);
  const uint64_t stop = run.port.stop_at;
  // Nothing after the stop, and the generator's position is what reached the pin.
  for (const auto& r : run.port.rises) CHECK(r.at <= stop);
  size_t out_current = 0;
  for (size_t i = before; i < run.tee.steps.size(); ++i)
    if (i < run.port.rises.size()) ++out_current;
  CHECK(out_current > 3u);
  CHECK(out_current < 16u);
  CHECK(run.pin_position() == run.gen.position_steps());
  CHECK(run.player.dropped_earlier() == 0u);
  CHECK(run.player.queued() == 0u);
  // Later polls send nothing more.
  const size_t n = run.port.rises.size();
  for (int i = 0; i < 400; ++i) {
    run.port.t_ns += run.poll_ns;
    run.player.service();
  }
  CHECK(run.port.rises.size() == n);
}

TEST_CASE("StepPlayer: cancel in the lead drops the earlier plan's tail and says so") {
  Run run;
  double v = 0.0;
  for (int i = 0; i < 16; ++i) run.step_tick(v += 1.0);
  // The next tick is planned; 200 us later (inside the lead: the previous plan's last
  // edges are still playing) the e-stop comes.
  const uint64_t origin_us = uint64_t{run.tick} * run.tick_us + 100000u;
  run.port.t_ns = origin_us * 1000u + run.latency_ns;
  run.player.begin_plan(origin_us, run.lead_us, run.timing);
  run.tee.origin_ns = (origin_us + run.lead_us) * 1000u;
  run.gen.plan(static_cast<float>(run.cmd), static_cast<float>(run.cmd + v), 5000000u, run.tee);
  run.player.service();
  run.port.t_ns = origin_us * 1000u + 200000u;
  run.player.service();
  CHECK(run.player.cancel() == 0u);
  for (const auto& r : run.port.rises) CHECK(r.at <= run.port.stop_at);
  // The previous plan put its last edges at up to lead after the tick: some dropped.
  CHECK(run.player.dropped_earlier() + run.port.rises.size() ==
        run.tee.steps.size() - 16u);
}

TEST_CASE("StepPlayer: setup and hold hold against a late train start") {
  // The hardware starts 30 us into the start call (the worst the player assumes), DIR
  // setup and hold of 40 us, sharp reversals at full speed, a loop that polls every us:
  // the DIR write and the next train are as early as the rules allow.
  Run run;
  run.timing = StepTiming{2500u, 40000u, 40000u, 250000u};
  REQUIRE(run.gen.set_timing(run.timing) == aha::lift::Status::Ok);
  run.port.call_ns = 30000;
  run.port.hw_at_ns = 30000;
  run.poll_ns = 1000;
  for (int k = 0; k < 6; ++k) {
    const double v = k % 2 == 0 ? 12.0 : -12.0;
    for (int i = 0; i < 5; ++i) run.step_tick(v);
  }
  run.drain();
  CHECK(run.tee.n_dir >= 6u);
  CHECK(run.port.rises.size() == run.tee.steps.size());
  CHECK(run.pin_position() == run.gen.position_steps());
  run.check_rules(run.port.call_ns + 1000u);
}

TEST_CASE("StepPlayer: a reversal planned at the tightest setup and hold") {
  // Hand-made plan: step, DIR change exactly pulse + hold after it, step exactly setup
  // after that; a start call of 30 us. The train starts at its end (the pin edges come
  // up to 31 us after their lower bound: the DIR write must wait for the upper bound) or
  // at its beginning (the DIR write is then late against the plan: the next train must
  // still open with the full setup).
  Run run;
  run.timing = StepTiming{2500u, 40000u, 40000u, 5000u};  // the period does not bind
  run.port.call_ns = 30000;
  SUBCASE("train starts late in the call") { run.port.hw_at_ns = 30000; }
  SUBCASE("train starts early in the call") { run.port.hw_at_ns = 0; }
  run.poll_ns = 1000;
  const uint64_t origin_us = 100000;
  run.port.t_ns = origin_us * 1000u + 20000u;
  run.player.begin_plan(origin_us, 100, run.timing);
  run.player.set_direction(true, 0);
  run.player.step(50000);
  run.player.step(300000);
  const uint32_t dir_at = 300000 + 2500 + 40000;
  run.player.set_direction(false, dir_at);
  run.player.step(dir_at + 40000);
  run.player.step(dir_at + 40000 + 250000);
  for (int i = 0; i < 3000; ++i) {
    run.player.service();
    run.port.t_ns += run.poll_ns;
  }
  const auto& r = run.port.rises;
  REQUIRE(r.size() == 4u);
  REQUIRE(run.port.dir_writes.size() == 2u);
  const uint64_t w = run.port.dir_writes[1];
  CHECK(w >= r[1].at + r[1].width + 40000u);  // hold from the real falling edge
  CHECK(r[2].at >= w + 40000u);               // setup to the real rising edge
  CHECK(r[3].at - r[2].at == 250000u);        // inside a train: exact
  CHECK(r[1].at - r[0].at == 250000u);
  CHECK_FALSE(r[0].dir == r[2].dir);
  CHECK(r[0].width == 2500u);
}
