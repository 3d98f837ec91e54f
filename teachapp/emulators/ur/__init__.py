"""A UR controller emulator (test double of UR's published protocols, with its own rules).

It serves, on one address (the ports are UR's fixed ones):

- RTDE on 30004 (:mod:`.rtde`: framing, protocol version, controller version, output and input
  recipes with ``NOT_FOUND`` / ``IN_USE``, start/pause, data at the requested rate),
- the dashboard server on 29999 (:mod:`.dashboard`),
- the script port 30003 (:mod:`.script`): a control script sent there "runs"; the pinned
  ur_rtde control script's register handshake is emulated for the commands teachapp uses,
- a simulated arm (:mod:`.arm`): ``speedj`` integration under UR's joint speed limits, the
  emulator's own protective-stop rules, the RTDE watchdog, a settable hand wrench reported as
  ``actual_TCP_force`` with ``zero_ftsensor`` semantics, and injected events.

Run it in its own process (ur_rtde's constructors hold the GIL while they block)::

    python -m teachapp.emulators.ur --host 127.0.0.2 --hand-wrench 0,0,-20,0,0,0@2-4
    teachapp emulator ur --host 127.0.0.2 --controller 3.15

See ``docs/hardware.md`` for the emulator's rules.
"""
