"""Stimulator hardware: the ScienceMode codec, the RehaMove3 serial backend and a fake RehaMove3.

- :mod:`systems.hardware.sciencemode_codec`: ScienceMode3/4 mid-level packets (no I/O).
- :mod:`systems.hardware.rehamove3_backend`: :class:`RehaMove3Backend`, the
  :class:`systems.stimulator_backend.StimulatorBackend` that drives a Hasomed RehaMove3 over
  pyserial.
- :mod:`systems.hardware.fake_rehamove3`: :class:`FakeRehaMove3`, a protocol-speaking fake device
  on a pseudo-terminal with fault injection (tests, ``fesdiagram fake-stimulator``).

See ``docs/hardware.md`` for port settings, packets and the fault policy.
"""
