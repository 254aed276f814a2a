"""The blocks: one Drake LeafSystem (or small Diagram) per file, each with typed, named ports.

Nothing here imports ``fesdiagram``: blocks know nothing of scenarios or conditions. Shared
definitions: :mod:`systems.markers` (marker layout), :mod:`systems.channels` (stimulation
channels and the ``stimulation`` vector), :mod:`systems.gait_codes` (phase, fault and device
codes), :mod:`systems.stimulator_backend` (the sink's device interface).
"""
