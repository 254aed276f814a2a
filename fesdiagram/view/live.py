"""The walk drawn in Meshcat while a simulation runs (``fesdiagram simulate --meshcat``).

:class:`MeshcatWalkView` is a Drake system with no output: a periodic publish event draws the
station's ``markers`` (and, from the simulated walker, ``joint_angles_deg``) with the
controller's ``stimulation`` (pulse widths) through :class:`fesdiagram.view.scene.WalkScene`,
the same scene ``fesdiagram view`` saves. :func:`add_live_view` wires it into a diagram under
construction (``fesdiagram/builders/diagram.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydrake.systems.framework import LeafSystem

from fesdiagram.view.poses import walk_poses
from fesdiagram.view.scene import WalkScene
from fesdiagram.view.setup import ViewSetup
from systems.channels import CHANNELS, STIMULATION_PORT_SIZE
from systems.markers import LEGS, MARKER_PORT_SIZE

LIVE_PERIOD_S = 0.04
"""Drawing period [s] of the live view (25 frames per second of simulated time)."""
_JOINTS = 3  # hip, knee, ankle per leg in ``joint_angles_deg``


class MeshcatWalkView(LeafSystem):
    """Draws the walk into a ``pydrake.geometry.Meshcat`` every ``period_s`` of simulated time.

    Inputs: ``markers`` (3M) [m], ``stimulation`` (8: pulse widths [us] then currents, in
    ``systems.channels.CHANNELS`` order) and, when ``with_angles``, ``joint_angles_deg`` (6:
    hip, knee, ankle of the left then the right leg) [deg]. No state, no output: a publish
    event only, so the diagram runs the same with or without it.
    """

    def __init__(
        self,
        meshcat: Any,
        setup: ViewSetup,
        *,
        with_angles: bool = False,
        period_s: float = LIVE_PERIOD_S,
        name: str = "meshcat_view",
    ) -> None:
        super().__init__()
        self.set_name(name)
        self._scene = WalkScene(meshcat, setup)
        self._scene.add_objects()
        self._setup = setup
        self.DeclareVectorInputPort("markers", MARKER_PORT_SIZE)
        self.DeclareVectorInputPort("stimulation", STIMULATION_PORT_SIZE)
        self._with_angles = with_angles
        if with_angles:
            self.DeclareVectorInputPort("joint_angles_deg", 2 * _JOINTS)
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._draw)

    def _draw(self, context: Any) -> None:
        markers = np.asarray(self.GetInputPort("markers").Eval(context), dtype=float)
        stim = np.asarray(self.GetInputPort("stimulation").Eval(context), dtype=float)
        angles = None
        if self._with_angles:
            a = np.asarray(self.GetInputPort("joint_angles_deg").Eval(context), dtype=float)
            angles = {
                leg: (a[_JOINTS * k + 1 : _JOINTS * k + 2], a[_JOINTS * k + 2 : _JOINTS * k + 3])
                for k, leg in enumerate(LEGS)
            }
        poses = walk_poses(markers[None, :], self._setup, angles)
        pulses = {ch: float(stim[i]) for i, ch in enumerate(CHANNELS)}
        self._scene.show(markers, poses, 0, pulses)


def add_live_view(builder: Any, meshcat: Any, scenario: Any, station: Any,
                  controller: Any) -> MeshcatWalkView:
    """Add a :class:`MeshcatWalkView` of ``scenario`` to ``builder`` and connect it to the
    station's ``markers`` (and ``joint_angles_deg`` when the station has it) and the
    controller's ``stimulation``."""
    from fesdiagram.scenario.loading import dump_scenario
    from fesdiagram.scenario.participants import dump_participant
    from fesdiagram.scenario.schema import resolved_participant
    from fesdiagram.view.setup import setup_from_texts

    # The texts the run's log will carry (``run_core.log_metadata``): the view of the live run
    # and of its saved log are the same scene.
    setup = setup_from_texts(
        dump_scenario(scenario), dump_participant(resolved_participant(scenario))
    )
    angles = station.HasOutputPort("joint_angles_deg")
    view = builder.AddSystem(MeshcatWalkView(meshcat, setup, with_angles=angles))
    builder.Connect(station.GetOutputPort("markers"), view.GetInputPort("markers"))
    builder.Connect(controller.GetOutputPort("stimulation"), view.GetInputPort("stimulation"))
    if angles:
        builder.Connect(
            station.GetOutputPort("joint_angles_deg"), view.GetInputPort("joint_angles_deg")
        )
    return view
