"""Default settings of the host library that the CLI's help shows, in a module of their
own (standard library only) so that `aha --help` reads them without importing the link,
the board or the protocol. `link`, `board` and `units` use them from here."""

DEFAULT_BAUD = 921_600  # the boards' USB serial rate (firmware/src/esp32, platformio.ini)
DEFAULT_TIMEOUT_S = 0.25  # reply timeout of a request
HOME_TIMEOUT_S = 60.0  # homing the lift axes
