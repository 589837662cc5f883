// Declaration-only stand-in for the Arduino-ESP32 2.x RMT HAL (cores/esp32/esp32-hal-rmt.h
// of the 2.0.x core, over the ESP-IDF 4.4 legacy RMT driver). Only what the glue uses, with
// the 2.x signatures; the 3.x core has a different API (pin-based, rmtWriteAsync, ...).
#pragma once
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define RMT_TX_MODE true
#define RMT_RX_MODE false

struct rmt_obj_s;
typedef struct rmt_obj_s rmt_obj_t;

typedef enum {
  RMT_MEM_64 = 1,
  RMT_MEM_128 = 2,
  RMT_MEM_192 = 3,
  RMT_MEM_256 = 4,
  RMT_MEM_320 = 5,
  RMT_MEM_384 = 6,
  RMT_MEM_448 = 7,
  RMT_MEM_512 = 8,
} rmt_reserve_memsize_t;

typedef struct {
  union {
    struct {
      uint32_t duration0 : 15;
      uint32_t level0 : 1;
      uint32_t duration1 : 15;
      uint32_t level1 : 1;
    };
    uint32_t val;
  };
} rmt_data_t;

rmt_obj_t* rmtInit(int pin, bool tx_not_rx, rmt_reserve_memsize_t memsize);
float rmtSetTick(rmt_obj_t* rmt, float tick);
bool rmtWrite(rmt_obj_t* rmt, rmt_data_t* data, size_t size);
bool rmtWriteBlocking(rmt_obj_t* rmt, rmt_data_t* data, size_t size);
bool rmtEnd(rmt_obj_t* rmt);
bool rmtDeinit(rmt_obj_t* rmt);

#ifdef __cplusplus
}
#endif
