"""Emulators of robot controllers' published protocols: test doubles with their own rules.

An emulator speaks a robot's wire protocol well enough for the *real* client library to talk to
it, so a backend can be tested without a robot. It is not the robot: every behaviour beyond the
protocol (limits, stops, timing) is the emulator's own documented rule, never a claim about the
real controller. Each emulator runs in its own process.
"""
