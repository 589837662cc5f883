"""bench.firmware_cost: the firmware's share of the tick's instruction count, read from
callgrind_annotate's inclusive listing (the valgrind run itself takes minutes and is a
benchmark, not a test)."""

import pytest
from aharobot.bench import firmware_cost as fc

# The shape of `callgrind_annotate --inclusive=yes --auto=no` lines: a function is listed
# once per source file its instructions come from, the largest line being the whole.
ANNOTATED = """\
--------------------------------------------------------------------------------
Ir                   file:function
--------------------------------------------------------------------------------
2,000,000 (200.0%)  /py/Objects/call.c:PyObject_Vectorcall [/lib/libpython3.11.so.1.0]
1,000,000 (100.0%)  /fw/lib/app/src/board.cpp:aha::app::Board::tick(unsigned int)
  999,000 (99.90%)  board.cpp:aha::app::Board::tick(unsigned int) [/b/lib.so]
  300,000 (30.00%)  /fw/sim_bus.cpp:aha::sil::SimBus::write(unsigned char const*, unsigned)
  290,000 (29.00%)  /fw/sim_bus.cpp:aha::sil::SimBus::transact(int)
  100,000 (10.00%)  /fw/abi.cpp:(anonymous namespace)::HostLink::write(unsigned char const*)
   20,000 ( 2.00%)  /fw/sim_bus.cpp:aha::sil::SimBus::read(unsigned char*, unsigned)
    1,000 ( 0.10%)  /usr/include/vector:aha::sil::SimBus::read(unsigned char*, unsigned)
      200 ( 0.02%)  /fw/lib/app/src/host_link.hpp:aha::app::Board::tick(unsigned int)
"""


def test_the_firmware_share_leaves_out_the_simulated_link_and_host_sink() -> None:
    costs = fc.inclusive_costs(ANNOTATED)
    assert costs["aha::app::Board::tick(unsigned int)"] == 1_000_000
    cost = fc.cost_from(costs, "arm", ticks=100)
    # SimBus::transact runs inside SimBus::write: only the entry points are subtracted.
    assert cost.excluded_instructions == 300_000 + 100_000 + 20_000
    assert cost.firmware_instructions_per_tick == (1_000_000 - 420_000) / 100
    assert cost.esp32_us_per_tick == pytest.approx(
        5_800 * fc.INSTRUCTION_RATIO * fc.CPI / fc.ESP32_MHZ
    )


def test_a_profile_without_the_tick_is_refused() -> None:
    with pytest.raises(fc.FirmwareCostError):
        fc.cost_from(fc.inclusive_costs(ANNOTATED.replace("Board::tick", "Board::other")), "arm", 1)
