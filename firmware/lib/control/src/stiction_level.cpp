#include "stiction_level.hpp"

#include "fmath.hpp"

namespace aha::control {

StictionLevelConfig StictionLevel::default_config() {
  // Rates: 300 PWM/s climbs the breakaway spread of the STS3215 family (about 40-130 PWM)
  // within a 2 s stair step and moves at most 4.5 PWM in a 15 ms tick. Motion is a change
  // of 1.25 counts: the mean of a joint's encoders moves in quarter or half counts, and a
  // smaller threshold takes encoder noise for motion (tuned on a simulated plant family).
  return StictionLevelConfig{20.0f, 400.0f, 300.0f, 300.0f, 0.045f, 1.0f, 1.25f, kDefaultMeanS};
}

uint8_t StictionLevel::mean_ticks(float mean_s, float period_s) {
  if (!(period_s > 0.0f) || !is_finite(mean_s)) return 1;
  const float n = mean_s / period_s + 0.5f;
  if (n < 1.0f) return 1;
  if (n > static_cast<float>(kMaxMeanTicks)) return kMaxMeanTicks;
  return static_cast<uint8_t>(n);
}

Status StictionLevel::validate(const StictionLevelConfig& c) {
  const float fields[] = {c.floor, c.ceiling};
  for (float f : fields) {
    const Status st = check_nonneg(f, 1000.0f);
    if (st != Status::Ok) return st;
  }
  if (c.floor > c.ceiling) return Status::BadRange;
  Status st = check_nonneg(c.rise_per_s, kMaxRate);
  if (st == Status::Ok) st = check_nonneg(c.fall_per_s, kMaxRate);
  if (st == Status::Ok) st = check_nonneg(c.still_s, kMaxTime);
  if (st == Status::Ok) st = check_nonneg(c.error_counts, kMaxCounts);
  if (st == Status::Ok) st = check_positive(c.motion_counts, 0.0f, kMaxCounts);
  if (st == Status::Ok) st = check_positive(c.mean_s, 0.0f, kMaxTime);
  return st;
}

StictionLevel::StictionLevel()
    : cfg_(default_config()),
      level_(0.0f),
      q_ref_(0.0f),
      still_s_(0.0f),
      last_dir_(0),
      q_window_{},
      q_n_(1),
      q_next_(0),
      q_mean_(0.0f) {}

Status StictionLevel::configure(const StictionLevelConfig& c) {
  const Status st = validate(c);
  if (st != Status::Ok) return st;
  cfg_ = c;
  level_ = clamp_f(level_, c.floor, c.ceiling);
  return Status::Ok;
}

void StictionLevel::start(float u_start, float q_counts) {
  level_ = clamp_f(is_finite(u_start) ? u_start : cfg_.floor, cfg_.floor, cfg_.ceiling);
  q_ref_ = is_finite(q_counts) ? q_counts : 0.0f;
  still_s_ = 0.0f;
  last_dir_ = 0;
  for (float& q : q_window_) q = q_ref_;
  q_next_ = 0;
  q_mean_ = q_ref_;
}

float StictionLevel::push(float q_counts, uint8_t n) {
  if (n != q_n_) {
    for (uint8_t i = 0; i < n; ++i) q_window_[i] = q_mean_;
    q_n_ = n;
    q_next_ = 0;
  }
  q_window_[q_next_] = q_counts;
  q_next_ = static_cast<uint8_t>((q_next_ + 1u) % q_n_);
  float sum = 0.0f;  // summed afresh each tick: a running sum would collect rounding
  for (uint8_t i = 0; i < q_n_; ++i) sum += q_window_[i];
  return sum / static_cast<float>(q_n_);
}

float StictionLevel::update(float error_counts, float q_counts, float period_s) {
  if (!is_finite(error_counts) || !is_finite(q_counts) || !is_finite(period_s) ||
      period_s <= 0.0f) {
    return level_;
  }
  q_mean_ = push(q_counts, mean_ticks(cfg_.mean_s, period_s));
  const float moved = q_counts - q_ref_;
  const float moved_mean = q_mean_ - q_ref_;
  const bool motion = fabsf(moved) >= cfg_.motion_counts && moved * moved_mean > 0.0f &&
                      fabsf(moved_mean) >= 0.5f * cfg_.motion_counts;
  // The mean's error to this tick's command: the error plus how far the sample is from
  // the mean.
  const float error_mean = error_counts + (q_counts - q_mean_);
  const bool off_target = fabsf(error_counts) >= cfg_.error_counts &&
                          fabsf(error_mean) >= cfg_.error_counts;
  float rate = 0.0f;
  if (motion) {
    const int8_t dir = moved > 0.0f ? 1 : -1;
    const bool reversed = last_dir_ != 0 && dir != last_dir_;
    last_dir_ = dir;
    q_ref_ = q_mean_;
    still_s_ = 0.0f;
    if (reversed || !off_target) rate = -cfg_.fall_per_s;
  } else {
    still_s_ = min_f(still_s_ + period_s, kMaxTime);
    if (off_target && still_s_ >= cfg_.still_s) rate = cfg_.rise_per_s;
  }
  level_ = clamp_f(level_ + rate * period_s, cfg_.floor, cfg_.ceiling);
  return level_;
}

}  // namespace aha::control
