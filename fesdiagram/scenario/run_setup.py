"""What a run sets beside its loaded scenario: the station it runs against, its length, its name
and its control stages. The scenario itself is never edited after loading.

Drake's anchors load a scenario once and choose the station by argument
(``MakeHardwareStation(scenario, meshcat, hardware=...)``); here a replay runs the scenario
against the recording's ``!C3dReplay`` station, a hardware run against the ``!LiveMarkers``
station its flags name, with staged control steps. A :class:`RunSetup` carries those choices
to the builders (``fesdiagram/builders/diagram.py``) and the runners (``fesdiagram/runs/``);
the log records the scenario as the run ran it (:func:`fesdiagram.scenario.loading.dump_scenario`
with the setup), so a log still re-runs from its ``scenario_yaml`` alone.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from fesdiagram.scenario.schema import NAME_PATTERN, RANGES, Scenario, Station


@dataclass(frozen=True)
class RunSetup:
    """A run's settings that are not its scenario file's; ``None`` = the scenario's own.

    station: the station config the run builds (a replay's ``!C3dReplay``, a hardware run's
        ``!LiveMarkers``).
    duration_s: the run's length [s] (a replay: the recording's length).
    name: the run's name (its log's file name and the logged scenario's ``name``).
    stage_spacing_s: the control stages' spacing [s] (a real-time run stages its steps,
        ``systems/control_stages.py``).
    """

    station: Station | None = None
    duration_s: float | None = None
    name: str | None = None
    stage_spacing_s: float | None = None

    def __post_init__(self) -> None:
        if self.duration_s is not None and not (
            math.isfinite(self.duration_s) and self.duration_s > 0
        ):
            raise ValueError(f"duration_s: got {self.duration_s!r}, must be > 0 s")
        if self.name is not None and not NAME_PATTERN.fullmatch(self.name):
            raise ValueError(
                f"name: got {self.name!r}, allowed letters, digits and . _ - (it names the log "
                "file)"
            )
        spacing = RANGES["stage_spacing_s"]
        if self.stage_spacing_s is not None and not spacing.contains(self.stage_spacing_s):
            raise ValueError(f"stage_spacing_s: got {self.stage_spacing_s!r}, allowed {spacing}")

    def station_of(self, scenario: Scenario) -> Station:
        """The station config this run builds."""
        return scenario.station if self.station is None else self.station

    def duration_of(self, scenario: Scenario) -> float:
        """This run's length [s]."""
        return float(scenario.duration_s if self.duration_s is None else self.duration_s)

    def name_of(self, scenario: Scenario) -> str:
        """This run's name."""
        return scenario.name if self.name is None else self.name

    def stage_spacing_of(self, scenario: Scenario) -> float:
        """This run's control-stage spacing [s]."""
        spacing = scenario.stage_spacing_s if self.stage_spacing_s is None else self.stage_spacing_s
        return float(spacing)

    def as_run(self, scenario: Scenario) -> Scenario:
        """A new scenario: ``scenario`` as this run runs it (the loaded one is not touched),
        for the log's ``scenario_yaml``."""
        changes = {
            "station": self.station,
            "duration_s": self.duration_s,
            "name": self.name,
            "stage_spacing_s": self.stage_spacing_s,
        }
        return dataclasses.replace(
            scenario, **{k: v for k, v in changes.items() if v is not None}
        )
