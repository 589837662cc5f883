#include "stream_watchdog.hpp"

#include <string.h>

#include "board_common.hpp"

namespace aha {
namespace app {

StreamWatchdog::StreamWatchdog(HostLink& host, uint32_t timeout_us, WatchdogAction action)
    : host_(host),
      timeout_us_(timeout_us),
      action_(action),
      armed_(false),
      tripped_(false),
      last_stream_us_(0),
      trips_(0) {
  leave_all();
}

void StreamWatchdog::note_target(uint8_t j, proto::TargetKind kind, uint32_t now_us) {
  Run& r = run_[j];
  switch (kind) {
    case proto::TargetKind::kStream:
      r.streaming = timeout_us_ != 0;
      break;
    case proto::TargetKind::kOneShot:
      // Runs to its end whatever follows, and ends a stream this joint was in.
      r.streaming = false;
      break;
    case proto::TargetKind::kAuto:
      // A host that does not say: a target that follows another within the watchdog
      // time belongs to a stream, a lone one is a one-shot.
      r.streaming = timeout_us_ != 0 && r.seen_target && now_us - r.last_target_us <= timeout_us_;
      break;
  }
  r.seen_target = true;
  r.last_target_us = now_us;
  if (r.streaming) armed_ = true;
}

void StreamWatchdog::end_frame(proto::TargetKind kind, uint32_t now_us) {
  // A one-shot frame is never watched, so it must not keep another joint's stream alive.
  if (kind != proto::TargetKind::kOneShot) last_stream_us_ = now_us;
  tripped_ = false;
}

void StreamWatchdog::leave(uint8_t j, bool forget) {
  run_[j].streaming = false;
  if (forget) run_[j].seen_target = false;
}

void StreamWatchdog::leave_all() { memset(run_, 0, sizeof run_); }

void StreamWatchdog::check(uint32_t now_us, JointGroup& group) {
  if (timeout_us_ == 0 || !armed_) return;
  if (static_cast<int32_t>(now_us - last_stream_us_) <= static_cast<int32_t>(timeout_us_)) return;
  armed_ = false;
  const WatchdogAction action = group.timeout_action(action_);
  uint8_t stopped = 0;
  for (uint8_t j = 0; j < group.joint_count(); ++j) {
    if (!run_[j].streaming) continue;
    run_[j].streaming = false;
    if (group.stop_stream(j, action)) ++stopped;
  }
  if (stopped == 0) return;
  tripped_ = true;
  count_up(trips_);  // at most one per watchdog time: never reaches the top in practice
  Text t;
  t.s("command watchdog: no targets for ").u((now_us - last_stream_us_) / 1000u).s(" ms; ")
      .u(stopped).s(action == WatchdogAction::kHold ? " joint(s) stop and hold"
                                                    : " joint(s) torque off");
  host_.log(proto::LogLevel::kWarning, t);
}

}  // namespace app
}  // namespace aha
