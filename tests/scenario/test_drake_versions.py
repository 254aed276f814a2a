"""The scenario's simulator section under Drake 1.51.1 (Python 3.11) and 1.58 (Python 3.12)."""

from __future__ import annotations

import pytest

from fesdiagram.errors import UserInputError
from fesdiagram.scenario import schema as scenario_module
from fesdiagram.scenario.schema import SimulatorSettings


def test_the_settings_map_to_this_drakes_config() -> None:
    config = SimulatorSettings(target_realtime_rate=1.0).to_drake()
    # the value reaches Drake's own config; the removed field only where Drake still has it
    assert config.target_realtime_rate == 1.0
    assert hasattr(config, "publish_every_time_step") == scenario_module._DRAKE_HAS_PER_STEP_PUBLISH


def test_a_drake_without_per_step_publish_refuses_it_by_name(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(scenario_module, "_DRAKE_HAS_PER_STEP_PUBLISH", False)
    # false (the default, what every packaged scenario and log holds) is simply left out
    config = SimulatorSettings(max_step_size=0.05).to_drake()
    assert config.max_step_size == 0.05
    # true cannot be honoured: a named error, not a silent change of the run
    with pytest.raises(UserInputError, match=r"simulator\.publish_every_time_step.*false"):
        SimulatorSettings(publish_every_time_step=True).to_drake()
