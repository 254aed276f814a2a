"""The scenario's ``gait_phase:`` section: the part of the gait-phase block's parameters a
scenario sets (``systems/gait_phase.py``, ``docs/blocks/gait_phase.md``).

No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types of
this dataclass at run time.
"""

from dataclasses import dataclass

from systems.gait_phase import GaitPhaseParams


@dataclass
class GaitPhaseConfig:
    """Event method of both legs' estimators and the toe-off lead [s]; the defaults are the
    block's own (:class:`GaitPhaseParams`)."""

    method: str = GaitPhaseParams.method
    toe_off_lead_s: float = GaitPhaseParams.toe_off_lead_s

    def validate(self) -> None:
        """Raise ``ValueError`` (field, value, allowed) as the block itself would."""
        GaitPhaseParams(method=self.method, toe_off_lead_s=self.toe_off_lead_s)
