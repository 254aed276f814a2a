"""Seeds of a scenario's random streams, derived from the scenario's and the participant's seed."""

from __future__ import annotations

import numpy as np

from fesdiagram.scenario.schema import Scenario, resolved_participant

SEED_STREAMS: dict[str, int] = {"walker": 0, "gate_left": 1, "gate_right": 2}
"""The random streams of ``seeds`` and their index ``k`` in :func:`derive_seed`."""
IMU_STREAM: int = 3
"""The index ``k`` of the IMU's seed (``imu.seed``, resolved only when the section is given)."""


def derive_seed(scenario_seed: int, participant_seed: int, stream: str) -> int:
    """The seed of one random stream, derived from the scenario's and the participant's seed.

    ``numpy.random.SeedSequence([scenario_seed, participant_seed, k]).generate_state(1)[0]``
    with ``k`` = 0 for the walker, 1 for the left gate, 2 for the right gate, 3 for the IMU
    (``imu.seed``): independent streams,
    different for every participant even when protocol files share one ``seed``.
    """
    k = IMU_STREAM if stream == "imu" else SEED_STREAMS[stream]
    state = np.random.SeedSequence([int(scenario_seed), int(participant_seed), k])
    return int(state.generate_state(1, dtype=np.uint32)[0])


def resolve_seeds(scenario: Scenario) -> Scenario:
    """Fill every null seed (derived), so the dumped scenario reproduces the run exactly."""
    person = resolved_participant(scenario)
    for stream in SEED_STREAMS:
        if getattr(scenario.seeds, stream) is None:
            value = derive_seed(scenario.seed, int(getattr(person, "seed", 0)), stream)
            setattr(scenario.seeds, stream, value)
    if scenario.imu is not None and scenario.imu.seed is None:
        scenario.imu.seed = derive_seed(scenario.seed, int(getattr(person, "seed", 0)), "imu")
    return scenario
