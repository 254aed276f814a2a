"""Station variants behind one set of exported ports (``docs/ports.md``, "Station").

``simulated.py``: the simulated treadmill walker. ``replay.py`` (C3D replay) and ``hardware.py``
(live markers + RehaMove3) plug in behind the same ports; ``fesdiagram/builders/station.py`` picks
one from the scenario's ``station`` tag.
"""
