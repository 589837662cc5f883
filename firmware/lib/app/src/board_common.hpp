// Small helpers and constants shared by the board's rooms.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include "fmath.hpp"
#include "proto.hpp"

namespace aha {
namespace app {

namespace jf = proto::joint_fault;
namespace js = proto::joint_status;
namespace bs = proto::board_status;

// STS3215 encoder: 4096 counts per shaft turn.
constexpr float kCountsPerRad = static_cast<float>(proto::kCountsPerTurn) / (2.0f * control::kPi);

inline float clampf(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }

// A counter that stops at its maximum instead of wrapping back to small numbers.
inline void count_up(uint32_t& c) {
  if (c != 0xFFFFFFFFu) ++c;
}

inline uint16_t saturate16(uint32_t v) {
  return v > 0xFFFFu ? uint16_t{0xFFFF} : static_cast<uint16_t>(v);
}

// Copies at most cap - 1 characters; anything not printable ASCII becomes '?' (the wire's
// text fields are ASCII), and a null src gives an empty string.
inline void copy_text(char* dst, size_t cap, const char* src) {
  size_t n = 0;
  if (src != nullptr) {
    while (n + 1 < cap && src[n] != '\0') {
      const char c = src[n];
      dst[n] = (c >= 0x20 && c <= 0x7E) ? c : '?';
      ++n;
    }
  }
  dst[n] = '\0';
}

}  // namespace app
}  // namespace aha
