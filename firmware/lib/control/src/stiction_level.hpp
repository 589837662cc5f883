// Stiction compensation that finds its own level: the dither amplitude u_s adapts to the
// breakaway the joint shows, instead of being a constant tuned on one servo.
//
//   still off target (|e| >= error_counts, no motion for still_s)  -> u_s rises (rise_per_s)
//   moving near the target (|e| < error_counts), or reversing       -> u_s falls (fall_per_s)
//   otherwise                                                       -> u_s kept
//   always within [floor, ceiling]; start() puts it back at the configured start
//
// Why it is stable: the dither has zero mean, so its amplitude adds no net torque and
// cannot by itself pull the joint off target. The level only rises while the joint is at
// rest away from the target (the one case where a larger amplitude is needed) and falls
// as soon as the joint moves near the target or turns back (the signs of too much), at
// bounded rates and between bounds, so it settles just above the breakaway level, a small
// bounded ripple of at most rise_per_s * period per tick around it.
//
// Encoder noise: each decision needs the mean of the last kMeanTicks positions to agree
// with the sample. Motion: the sample moved motion_counts from where the joint last
// stood and the mean moved half of that the same way. Off target: the sample and the
// mean's error are both at least error_counts. On the sample alone, one count of noise
// made a joint at rest near the target look "moving near the target" (the level fell)
// and "still off target" (it rose) by turns: the level wandered at rest and the next
// square half arrived with too little dither and crept into its last count, or with too
// much and hunted (simulated family: 71-83 % of the plants held the square). The sample
// keeps the decisions prompt (the mean lags an arriving joint); the mean only vetoes
// them. The PID sees every raw sample: nothing here lags the control path.
#pragma once
#include <stdint.h>

#include "status.hpp"

namespace aha::control {

struct StictionLevelConfig {
  float floor;          // PWM, lowest amplitude
  float ceiling;        // PWM, highest amplitude
  float rise_per_s;     // PWM/s while stuck off target
  float fall_per_s;     // PWM/s while moving near the target or reversing
  float still_s;        // s without motion before a joint counts as stuck
  float error_counts;   // |target - q| at or above which a still joint is off target
  float motion_counts;  // a change of q of at least this much is motion
  float mean_s;         // s of positions in the mean that confirms a decision
};

class StictionLevel {
 public:
  static constexpr float kMaxRate = 1.0e5f;    // PWM/s
  static constexpr float kMaxTime = 10.0f;     // s
  static constexpr float kMaxCounts = 100.0f;  // counts
  // The mean that confirms a decision spans mean_s: 90 ms, 6 positions at 15 ms ticks (4
  // to 8 held the square on the same share of a simulated family, within 2 %; 6 is in
  // the middle), 18 at 5 ms; at most kMaxMeanTicks.
  static constexpr float kDefaultMeanS = 0.09f;
  static constexpr uint8_t kMaxMeanTicks = 64;
  // Positions in the mean at this tick period.
  static uint8_t mean_ticks(float mean_s, float period_s);

  static StictionLevelConfig default_config();
  // floor <= ceiling, every field finite and >= 0, motion_counts > 0.
  static Status validate(const StictionLevelConfig& c);

  StictionLevel();
  Status configure(const StictionLevelConfig& c);
  const StictionLevelConfig& config() const { return cfg_; }

  // A new run from amplitude u_start (clamped to the bounds) at position q_counts.
  void start(float u_start, float q_counts);
  // One tick: the error to the target and the measured position, counts; period s.
  // Returns the amplitude to use this tick. Non-finite inputs keep the level.
  float update(float error_counts, float q_counts, float period_s);

  float level() const { return level_; }
  bool stuck() const { return still_s_ >= cfg_.still_s; }
  // Mean of the positions of the last mean_s, counts (the start position fills the window).
  float mean_q() const { return q_mean_; }

 private:
  // Adds q to a window of n positions (a new n refills it with the mean); returns the mean.
  float push(float q_counts, uint8_t n);

  StictionLevelConfig cfg_;
  float level_;
  float q_ref_;      // where the joint last stood still (the mean then)
  float still_s_;    // time since the last motion
  int8_t last_dir_;  // direction of the last motion (-1, 0, +1)
  float q_window_[kMaxMeanTicks];  // the last positions, counts (a ring of q_n_)
  uint8_t q_n_;                    // positions in the window
  uint8_t q_next_;                 // the slot of the next position
  float q_mean_;                // counts
};

}  // namespace aha::control
