"""The 3D view of a walk with Drake's Meshcat (``fesdiagram view``, ``simulate --meshcat``).

- ``setup.py``: what a log says about the scene: shoes, belt plane, segment lengths, the
  muscles' pulse-width ranges (:func:`setup_from_log`).
- ``poses.py``: per sample, from the markers: shoe poses, hip, knee and ankle centres, the
  lowest anterior sole point and its clearance (:func:`walk_poses`).
- ``scene.py``: the Meshcat scene: its objects once, then one sample at a time (live or into a
  recording).
- ``recording.py``: a log replayed into Meshcat's recording and saved as one HTML file.
- ``live.py``: the Drake system that draws the scene while a simulation runs.
"""
