"""A UR5e controller emulator on loopback that the real ur_rtde client connects to and streams to.

What it serves (facts from ur_rtde 1.6.5's behaviour against it, and the control script
text embedded in librtde.so.1.6.5):

* RTDE on 30004, protocol version 2: version negotiation ('V'), controller version ('v',
  reported as 5.11.1), output recipes ('O': frequency + names, answered with the recipe
  id and the RTDE types; unknown names NOT_FOUND), input recipes ('I'; a variable that
  another connection writes is IN_USE), start / pause ('S' / 'P'), input data packages
  and output data packages at the requested frequency (up to 500 Hz). Recipe ids count
  from 1 per connection, outputs and inputs separately: ur_rtde hard-codes its input
  recipe ids.
* The dashboard server on 29999 (a welcome line, then one answer line per command:
  "PolyscopeVersion", "get serial number", "is in remote control", "running",
  "robotmode", "safetystatus", "play", "stop", "power on", "brake release",
  "unlock protective stop", ...).
* The script ports 30001-30003: URScript programs are received; ur_rtde's control
  script ("rtde_control") starts the emulated control script (`robot.py`), which does
  with the RTDE registers what the real script does (command in input_int_register_0,
  arguments in the input double registers, state in output_int_register_0). Other
  programs are recorded, not run.

ur_rtde's Python bindings hold the GIL while they block, so the emulator must run in
another process than the client: `EmulatorProcess` (tests) or the program
`python -m bt_cable.robots.hardware.emulator --host 127.0.0.2` (dry runs).
"""

from bt_cable.robots.hardware.emulator.controller import EmulatorError, UrControllerEmulator

__all__ = ["EmulatorError", "UrControllerEmulator"]
