"""The simulated walker (issue 3): a Drake Diagram standing in for a participant on a treadmill.

Public API::

    from systems.plant import (Participant, Treadmill, WalkerOptions, load_participant,
                               make_simulated_walker)

See ``systems/plant/walker.py`` for the ports and ``docs/plant.md`` for the model.
"""

from systems.plant.participant import (
    AnkleControlParams,
    GaitVariabilityParams,
    MuscleParams,
    Participant,
    default_participant_names,
    load_participant,
    participant_path,
)
from systems.plant.walker import (
    OUTPUT_SIZES,
    Treadmill,
    WalkerOptions,
    WalkerPlant,
    check_swing_targets,
    make_simulated_walker,
    make_walker_core,
    record_unstimulated_walk,
)

__all__ = [
    "OUTPUT_SIZES",
    "AnkleControlParams",
    "GaitVariabilityParams",
    "MuscleParams",
    "Participant",
    "Treadmill",
    "WalkerOptions",
    "WalkerPlant",
    "check_swing_targets",
    "default_participant_names",
    "load_participant",
    "make_simulated_walker",
    "make_walker_core",
    "participant_path",
    "record_unstimulated_walk",
]
