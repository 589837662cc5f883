// Host build only: the firmware's servo link on the simulated Feetech bus, in C++.
//
// The reference bus model is Python (sim/servo_bus.py, `ServoBus`). Every tick the firmware
// makes the same two exchanges: a SYNC_READ of the present position block and a SYNC_WRITE
// of PWM. Handing each of those to Python through ctypes callbacks cost more than the rest
// of the simulated tick, so this object answers exactly those two cases itself, from the
// state the Python bus publishes for it (`sim.bus_mirror.BusMirror`: who answers which ID,
// error bytes, reply delays, the encoded present values, the control tables), and hands
// every other request to the Python bus (`transact` callback). What it answers is byte for
// byte, and in timing to the last bit of the double, what `ServoBus.transact` answers
// (tests/test_sim_bus_native.py).
//
// The link's timeline (`SimLink`: reply arrival times, read timeouts, the board clock) is
// the one `host/sil/sil_board.py` kept in Python before, kept in the same floating-point
// operation order so that the firmware sees the same microseconds.
#pragma once

#include <stddef.h>
#include <stdint.h>

#include <vector>

extern "C" {

// Python hands every request this object does not answer itself to `ServoBus.transact`;
// the callback returns the reply with aha_simbus_set_reply() before it returns.
typedef void (*aha_simbus_transact_fn)(void* user, const uint8_t* data, size_t len);
// The bus's present values are stale (the plant moved): re-encode them into the mirror.
typedef void (*aha_simbus_refresh_fn)(void* user);

// Addresses of the arrays of sim.bus_mirror.BusMirror (numpy, owned by the Python bus).
struct aha_simbus_mirror {
  int16_t* read_route;         // [256] by bus ID: servo index, -1 nobody hears, -2 Python
  int16_t* write_route;        // [256] the same for the per-tick PWM write
  uint8_t* error_bits;         // [n] status error byte per servo
  double* delay_us;            // [n] reply delay per servo
  uint8_t* present_rows;       // [n][present_size] registers 56.. as the bus encoded them
  int64_t* present_version;    // [1] plant sensor version the rows hold
  const int64_t* plant_version;  // [1] the plant's sensor version now
  const double* supply;        // the plant's supply voltage now
  double* supply_seen;         // [1] the supply the bus last sampled
  uint8_t* any_fault;          // [1] an injected fault somewhere on the bus
  double* byte_us;             // [1] wire time of one byte at the bus baud rate
  double* bus_time_us;         // [1] running total of bus time
  int64_t* fast_serial;        // [1] transactions answered here
  double* last_tx;             // [4 + 3 * 256]: request, reply bytes, duration, replies,
                               // then (id, start, end) of each reply
  uint8_t** tables;            // [n] each servo's control table (a bytearray's buffer)
  double* duty;                // the plant's duty command of servo 0 ...
  int64_t duty_stride;         // ... and the distance in doubles to the next servo's
  uint32_t servo_count;
  uint32_t present_size;
};

}  // extern "C"

namespace aha::sil {

class SimBus {
 public:
  SimBus(const aha_simbus_mirror& mirror, aha_simbus_transact_fn transact,
         aha_simbus_refresh_fn refresh, void* user, double link_byte_us, int64_t start_us,
         bool fast);

  // The firmware's servo transport (the semantics of the former Python link).
  bool write(const uint8_t* data, size_t len);
  size_t read(uint8_t* out, size_t max, uint32_t timeout_us);
  void flush() { arrivals_.clear(); head_ = 0; }

  // The board clock: the start of the work at `t_us` (a tick or host bytes), then now.
  void begin(int64_t t_us);
  // The start of a tick at `t_us`: as begin, and the firmware's compute time of a tick
  // (compute_us, an estimate for the ESP32) is charged to the clock once, at the tick's
  // first read of the clock after its start time: as if it ran before its first request.
  void begin_tick(int64_t t_us);
  void set_compute_us(uint32_t us) { compute_us_ = us; }
  uint32_t compute_us() const { return compute_us_; }
  uint32_t clock_now();
  double elapsed_us() const { return closed_ + t_; }

  // One request on the bus; the reply and its timeline (id, start, end per reply) land in
  // reply() and timeline(). Used by write() and by the equality tests.
  void transact(const uint8_t* data, size_t len);
  void set_reply(const uint8_t* data, size_t len, const double* timeline, size_t replies);
  const std::vector<uint8_t>& reply() const { return reply_; }
  const std::vector<double>& timeline() const { return timeline_; }
  uint64_t fast_count() const { return fast_count_; }

 private:
  struct Arrival {
    double start;
    size_t offset;  // into reply_
    size_t size;
    size_t pos;
  };
  bool fast_transact(const uint8_t* data, size_t len);
  bool sync_read(const uint8_t* params, size_t n, double& now);
  bool sync_write(const uint8_t* params, size_t n);
  void finish(size_t request_bytes, double now);

  aha_simbus_mirror m_;
  aha_simbus_transact_fn transact_;
  aha_simbus_refresh_fn refresh_;
  void* user_;
  bool fast_;
  double link_byte_us_;
  double closed_ = 0.0;
  double t_ = 0.0;
  int64_t epoch_us_;
  double epoch_elapsed_ = 0.0;
  int64_t clock_us_;
  uint32_t compute_us_ = 0;
  uint32_t compute_due_ = 0;  // of this tick, not yet charged
  bool start_read_ = false;   // the tick's start time is still to be read
  std::vector<uint8_t> reply_;
  std::vector<double> timeline_;
  std::vector<Arrival> arrivals_;
  size_t head_ = 0;
  uint64_t fast_count_ = 0;
};

}  // namespace aha::sil
