"""`aha servo`: find, number and configure the STS3215 servos of a bus, through a USB bus
adapter (Feetech URT-1, Waveshare driver board) or through an arm or head board's bus
pass-through (`--board PORT`, servo_board_port.py), with Feetech's Python SDK
(`scservo_sdk`, PyPI ftservo-python-sdk) either way.

- `scan`: every servo that answers a broadcast PING (or a PING to each ID of `--ids`),
  with model, firmware, mode, voltage and temperature;
- `set-id OLD NEW`: renumber a servo, refusing an ID another servo already answers to;
- `setup LAYOUT`: guided numbering of a board's servos (`arm`: IDs 4-15, `head`: 1-2):
  connect one servo at a time; the tool gives it the next ID of the layout, sets mode,
  angle limits, return delay and baud, and checks them. Servos already set up stay on
  the bus and are recognised, so a setup that stopped resumes where it was;
- `read ID REG`, `write ID REG VALUE`: one register by name (`aha servo read 4 mode`)
  or address.

Register names and addresses come from the project's STS3215 table
(aharobot.sim.control_table), the same one the virtual bus serves.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, NamedTuple

from .errors import LinkError, NoAnswerError, UsageError

DEFAULT_BUS_BAUD = 1_000_000  # Feetech's factory rate, and the rate of the project's boards
FACTORY_ID = 1
BROADCAST_ID = 0xFE
MAX_ID = 0xFD
PING = 0x01


def _lazy_module(name: str) -> ModuleType:
    """Module `name`, executed on its first attribute access: `aha` registers `servo`
    among its commands and starts without the register table."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.loader is not None, name
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


ct = _lazy_module("aharobot.sim.control_table")
# Board layouts by name: the builders in aharobot.sim.spec (imported when one is used, as
# it reads boards.toml: `aha` starts without it).
LAYOUTS: dict[str, str] = {"arm": "arm_board_spec", "head": "head_board_spec"}


def setup_values() -> dict[str, int]:
    """What `setup` writes: PWM mode (the firmware drives open-loop duty), the whole turn,
    no extra reply delay (and the layout's bus rate, written apart)."""
    return {
        "mode": ct.MODE_PWM,
        "min_angle": 0,
        "max_angle": ct.COUNTS_PER_TURN - 1,
        "return_delay": 0,
    }


class ServoToolError(UsageError):
    """A servo operation the bus refuses or cannot do safely (one line for the user)."""


def _sdk() -> ModuleType:
    try:
        import scservo_sdk
    except ImportError as exc:
        raise ServoToolError(
            "Feetech's SDK is not installed: pip install ftservo-python-sdk"
        ) from exc
    return scservo_sdk


def register_address(name: str) -> tuple[int, int]:
    """(address, size) of a register given by name ("goal_position") or address ("42")."""
    if name.isdigit():
        address = int(name)
        found = ct.register_by_address(address)
        return address, found[1].size if found else 1
    reg = ct.REGISTERS.get(name.replace("-", "_"))
    if reg is None:
        raise ServoToolError(f"unknown register {name!r}; known: {', '.join(ct.REGISTERS)}")
    return reg.address, reg.size


def layout_slots(layout: str) -> list[tuple[int, str]]:
    """(servo ID, joint) of each servo of a board layout, in bus order."""
    if layout not in LAYOUTS:
        raise ServoToolError(f"unknown layout {layout!r}; known: {', '.join(LAYOUTS)}")
    from aharobot.sim import spec as board_specs

    spec = getattr(board_specs, LAYOUTS[layout])()
    return [(s.servo_id, joint.name) for joint in spec.joints for s in joint.servos]


class FeetechBus:
    """A servo bus spoken to through Feetech's SDK: on a serial port (a USB bus adapter) or
    on a port object of the SDK's PortHandler interface (`BoardBusPort`: a board's bus)."""

    def __init__(self, port: str | Any, baud: int = DEFAULT_BUS_BAUD) -> None:
        sdk = _sdk()
        self._sdk = sdk
        self.port = sdk.PortHandler(port) if isinstance(port, str) else port
        try:
            opened = self.port.openPort() and self.port.setBaudRate(baud)
        except Exception as exc:  # pyserial's errors, whatever the platform
            raise LinkError(f"cannot open {port}: {exc}") from exc
        if not opened and not isinstance(port, str):
            raise ServoToolError(f"the board's bus runs at {port.getBaudRate()} baud, not {baud}")
        if not opened:
            raise LinkError(f"cannot open {port} at {baud} baud")
        self.packets = sdk.sms_sts(self.port)
        self.baud = baud

    def close(self) -> None:
        self.port.closePort()

    def __enter__(self) -> FeetechBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check(self, servo_id: int, result: int, what: str) -> None:
        if result != self._sdk.COMM_SUCCESS:
            reason = self.packets.getTxRxResult(result)
            raise NoAnswerError(f"servo {servo_id}: {what}: {reason}")

    def ping(self, servo_id: int) -> bool:
        _, result, _ = self.packets.ping(servo_id)
        return result == self._sdk.COMM_SUCCESS

    def broadcast_ping(self) -> tuple[list[int], bool]:
        """IDs answering a broadcast PING, and whether some reply arrived garbled (two
        servos answering at once: the same ID twice)."""
        packets, sdk = self.packets, self._sdk
        request = [0xFF, 0xFF, BROADCAST_ID, 2, PING, 0]
        if packets.txPacket(request) != sdk.COMM_SUCCESS:
            raise LinkError("cannot send on the bus")
        found: list[int] = []
        garbled = False
        while True:
            self.port.setPacketTimeout(6)
            reply, result = packets.rxPacket()
            if result == sdk.COMM_RX_TIMEOUT:
                return sorted(set(found)), garbled
            if result == sdk.COMM_SUCCESS:
                found.append(reply[2])
            else:
                garbled = True

    def read(self, servo_id: int, address: int, size: int) -> int:
        reader = {1: self.packets.read1ByteTxRx, 2: self.packets.read2ByteTxRx}[size]
        value, result, _ = reader(servo_id, address)
        self._check(servo_id, result, f"read of register {address}")
        return value

    def write(self, servo_id: int, address: int, size: int, value: int) -> None:
        writer = {1: self.packets.write1ByteTxRx, 2: self.packets.write2ByteTxRx}[size]
        result, _ = writer(servo_id, address, value)
        self._check(servo_id, result, f"write of register {address}")

    def write_kept(self, servo_id: int, address: int, size: int, value: int) -> None:
        """Write a register so that it survives power-off: EEPROM needs lock 55 = 0."""
        if address >= ct.EEPROM_END:
            self.write(servo_id, address, size, value)
            return
        self.write(servo_id, ct.LOCK, 1, 0)
        self.write(servo_id, address, size, value)
        new_id = value if address == ct.ID else servo_id
        self.write(new_id, ct.LOCK, 1, 1)


class ServoInfo(NamedTuple):  # a record; cheaper to define at start-up than a dataclass
    servo_id: int
    model: int
    firmware: str
    mode: int
    voltage_V: float
    temperature_C: int

    def line(self) -> str:
        return (
            f"id {self.servo_id:3d}  model {self.model}  firmware {self.firmware}  "
            f"mode {self.mode}  {self.voltage_V:.1f} V  {self.temperature_C} C"
        )


def describe(bus: FeetechBus, servo_id: int) -> ServoInfo:
    major = bus.read(servo_id, ct.FIRMWARE_MAJOR, 1)
    minor = bus.read(servo_id, ct.FIRMWARE_MINOR, 1)
    return ServoInfo(
        servo_id,
        bus.read(servo_id, ct.MODEL, 2),
        f"{major}.{minor}",
        bus.read(servo_id, ct.MODE, 1),
        bus.read(servo_id, ct.PRESENT_VOLTAGE, 1) / 10.0,
        bus.read(servo_id, ct.PRESENT_TEMPERATURE, 1),
    )


def scan(bus: FeetechBus, ids: Sequence[int] | None = None) -> tuple[list[ServoInfo], bool]:
    """The servos on the bus and whether replies collided (`ids`: ping each, else broadcast)."""
    if ids is None:
        found, garbled = bus.broadcast_ping()
    else:
        found, garbled = [i for i in ids if bus.ping(i)], False
    return [describe(bus, i) for i in found], garbled


def set_id(bus: FeetechBus, old: int, new: int) -> None:
    """Renumber servo `old` to `new` (kept over power-off), refusing to make a duplicate."""
    if not 0 <= new <= MAX_ID:
        raise ServoToolError(f"servo id {new} out of range 0..{MAX_ID}")
    if old == new:
        return
    if bus.ping(new):
        raise ServoToolError(f"servo id {new} is taken: a servo already answers to it")
    if not bus.ping(old):
        raise ServoToolError(f"no servo answers to id {old}")
    bus.write_kept(old, ct.ID, 1, new)
    if not bus.ping(new) or bus.ping(old):
        raise ServoToolError(f"servo {old} did not move to id {new}")


def configure(bus: FeetechBus, servo_id: int) -> None:
    """Write the setup values (torque off first: the mode changes only without torque)."""
    bus.write(servo_id, ct.TORQUE_ENABLE, 1, ct.TORQUE_OFF)
    for name, value in setup_values().items():
        reg = ct.REGISTERS[name]
        bus.write_kept(servo_id, reg.address, reg.size, value)
    bus.write_kept(servo_id, ct.BAUD, 1, _baud_code(bus.baud))


def is_configured(bus: FeetechBus, servo_id: int) -> bool:
    wanted = dict(setup_values(), baud=_baud_code(bus.baud))
    return all(
        bus.read(servo_id, ct.REGISTERS[name].address, ct.REGISTERS[name].size) == value
        for name, value in wanted.items()
    )


def _baud_code(baud: int) -> int:
    codes = {rate: code for code, rate in ct.BAUD_CODES.items()}
    if baud not in codes:
        raise ServoToolError(f"{baud} baud is no STS rate: {', '.join(map(str, codes))}")
    return codes[baud]


def setup(
    bus: FeetechBus,
    layout: str,
    wait_for_user: Callable[[str], None],
    say: Callable[[str], None] = print,
    max_attempts: int = 3,
) -> list[int]:
    """Number and configure the servos of `layout`, one newly connected servo at a time;
    the IDs set up, in the order they were.

    `wait_for_user(message)` returns once the user has done what the message asks. A
    layout ID already on the bus is checked (and fixed) in place, so a second run resumes.
    Gives up on a servo after `max_attempts` prompts that change nothing.
    """
    # A new servo comes at the factory ID. When the layout has that ID too, its slot comes
    # last: until then a servo at the factory ID counts as new, not as set up.
    slots = sorted(layout_slots(layout), key=lambda slot: slot[0] == FACTORY_ID)
    layout_ids = {servo_id for servo_id, _ in slots} - {FACTORY_ID}
    done: list[int] = []
    for servo_id, joint in slots:
        for _ in range(max_attempts + 1):
            found, garbled = bus.broadcast_ping()
            if garbled:
                wait_for_user(
                    "two servos answer at once (same id): disconnect the servo just added"
                )
                continue
            if servo_id in found:
                if not is_configured(bus, servo_id):
                    configure(bus, servo_id)
                break
            new = [i for i in found if i not in layout_ids]
            if len(new) == 1:
                set_id(bus, new[0], servo_id)
                configure(bus, servo_id)
                break
            if new:
                wait_for_user(
                    f"more than one new servo ({', '.join(map(str, new))}): keep only one"
                )
            else:
                wait_for_user(f"connect the servo of {joint} (it becomes id {servo_id})")
        else:
            raise ServoToolError(f"setup stopped at {joint} (id {servo_id}): no servo to set up")
        if not is_configured(bus, servo_id):
            raise ServoToolError(f"servo {servo_id} does not keep its settings")
        say(f"id {servo_id} ({joint}): ready")
        done.append(servo_id)
    return done


# Command line -----------------------------------------------------------------------------


def _id_range(text: str) -> list[int]:
    low, _, high = text.partition("-")
    try:
        ids = list(range(int(low), int(high or low) + 1))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not an id range: {text!r} (e.g. 0-253)") from exc
    if not ids or ids[0] < 0 or ids[-1] > MAX_ID:
        raise argparse.ArgumentTypeError(f"ids out of range 0..{MAX_ID}: {text!r}")
    return ids


def run(args: argparse.Namespace) -> int:
    board_port = getattr(args, "board", None)
    if board_port:
        if getattr(args, "port", None):
            raise ServoToolError("give --port (a bus adapter) or --board (a board), not both")
        from .board import Board
        from .servo_board_port import BoardBusPort

        board = Board.open(board_port, baudrate=args.baud, timeout=args.timeout)
        with board, FeetechBus(BoardBusPort(board), args.bus_baud) as bus:
            act(bus, args)
        if args.servo_action == "setup":
            # The joints of servos missing at start-up stay faulted until CLEAR_FAULT.
            print(f"then `aha --port {board_port} clear` lets the board's joints use them")
        return 0
    port = getattr(args, "port", None) or os.environ.get("AHA_PORT")
    if not port:
        raise ServoToolError(
            "no port given: use --port PORT (the bus adapter), --board PORT or set AHA_PORT"
        )
    with FeetechBus(port, args.bus_baud) as bus:
        return act(bus, args)


def act(bus: FeetechBus, args: argparse.Namespace) -> int:
    """The action of an `aha servo` command line, on an open bus."""
    action = args.servo_action
    if action == "scan":
        servos, garbled = scan(bus, args.ids)
        for servo in servos:
            print(servo.line())
        if garbled:
            print("some replies collided: two servos share an id", file=sys.stderr)
        if not servos:
            print("no servo answers", file=sys.stderr)
    elif action == "set-id":
        set_id(bus, args.old, args.new)
        print(f"servo {args.old} is now id {args.new}")
    elif action == "setup":
        setup(bus, args.layout, lambda message: input(f"{message}, then press Enter "))
    elif action == "read":
        print(bus.read(args.id, *register_address(args.register)))
    else:
        address, size = register_address(args.register)
        bus.write_kept(args.id, address, size, args.value)
    return 0


def register(commands: Any) -> argparse.ArgumentParser:
    """Add `servo` to the `aha` command tree (`commands.add`, as every command module does)."""
    servo = commands.add(
        "servo",
        "find, number and configure the servos of a bus through a USB bus adapter or a board",
        "scan [--ids 0-253]     every servo: id, model, firmware, mode, voltage, temperature\n"
        "set-id OLD NEW         renumber a servo (refuses an id already taken)\n"
        "setup LAYOUT           number a board's servos, connected one at a time (arm, head)\n"
        "read ID REG            one register, by name or address\n"
        "write ID REG VALUE     one register (EEPROM unlocked and locked around it)\n\n"
        "--port is a USB bus adapter on the servo bus; --board is an arm or head board's\n"
        "host port: its pass-through reaches the servos, writes only to servos of joints\n"
        "with torque off, never switches torque on, and probes every servo it wrote again.",
        "  aha servo --port /dev/ttyUSB0 scan\n  aha servo --port /dev/ttyUSB0 setup arm\n"
        "  aha servo --port /dev/ttyUSB0 read 4 present_voltage\n"
        "  aha servo --board /dev/ttyACM0 scan",
        run,
    )
    servo.add_argument(
        "--bus-baud", type=int, default=DEFAULT_BUS_BAUD, help="the servos' baud rate"
    )
    servo.add_argument(
        "--board",
        metavar="PORT",
        help="reach the bus through this arm or head board (its host port) instead of --port",
    )
    actions = servo.add_subparsers(dest="servo_action", metavar="ACTION", required=True)
    scan_parser = actions.add_parser("scan", help="list the servos on the bus")
    scan_parser.add_argument(
        "--ids", type=_id_range, help="ping each id of a range (e.g. 0-253) instead"
    )
    renumber = actions.add_parser("set-id", help="renumber a servo")
    renumber.add_argument("old", type=int)
    renumber.add_argument("new", type=int)
    guided = actions.add_parser("setup", help="number a board's servos one at a time")
    guided.add_argument("layout", choices=sorted(LAYOUTS))
    read = actions.add_parser("read", help="read one register")
    read.add_argument("id", type=int)
    read.add_argument("register", metavar="REG")
    write = actions.add_parser("write", help="write one register")
    write.add_argument("id", type=int)
    write.add_argument("register", metavar="REG")
    write.add_argument("value", type=int)
    return servo
