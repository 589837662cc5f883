// Declaration-only stand-in for ESP-IDF's esp_timer clock (us since boot, 64-bit).
#pragma once
#include <stdint.h>
extern "C" int64_t esp_timer_get_time(void);
