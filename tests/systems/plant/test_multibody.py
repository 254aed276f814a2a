"""The walker's closed-form leg chain against a Drake MultibodyPlant of the same leg."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from systems.markers import MARKER_PORT_SIZE, NUM_MARKERS, marker_index
from systems.plant import Treadmill, load_participant, make_walker_core, walker_kernel
from systems.plant.leg_geometry import ANKLE_MARKER_LATERAL_M
from systems.plant.multibody import leg_sdf
from systems.plant.walker_core import O_MARKERS, RIGHT, STATE_SIZE


@pytest.fixture(scope="module")
def setup():
    p = load_participant("P04")
    core = make_walker_core(p, Treadmill(1.2, 0.0), seed=1)
    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModelsFromString(leg_sdf(core.body, core.foot[RIGHT]), "sdf")
    plant.Finalize()
    return core, plant


@pytest.mark.parametrize(
    ("thigh_deg", "knee_deg", "ankle_deg"),
    [(0.0, 0.0, 0.0), (25.0, 5.0, -3.0), (-15.0, 40.0, -15.0), (20.0, 60.0, 10.0)],
)
def test_markers_match_multibody_plant(setup, thigh_deg, knee_deg, ankle_deg):
    core, plant = setup
    ctx = plant.CreateDefaultContext()
    th, kn, an = (math.radians(v) for v in (thigh_deg, knee_deg, ankle_deg))
    plant.GetJointByName("hip").set_angle(ctx, th)
    plant.GetJointByName("knee").set_angle(ctx, -kn)  # shank - thigh angle
    plant.GetJointByName("ankle").set_angle(ctx, an)
    x_wf = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName("foot"))
    # The walker's own marker computation for the right leg with these angles (tilt 0, the
    # left leg in single stance at mid-stance so the pelvis height is the left's contact).
    xs = [0.0] * STATE_SIZE
    kin_r = [[th, kn, an, 0.0, 0.0], [0.0] * 5, [0.0] * 5]
    kin_l = [[0.0, 5.0 * math.pi / 180, 0.0, 0.0, 0.0], [0.0] * 5, [0.0] * 5]
    core._write_outputs(xs, [kin_l, kin_r], (0.3, 0.8), (0.0, 0.0))
    markers = np.array(xs[O_MARKERS : O_MARKERS + MARKER_PORT_SIZE]).reshape(NUM_MARKERS, 3)
    hz = markers[marker_index("RASI"), 2] - core.body.asis_from_hip_xz_m[1]  # its tilt-0 offset
    ankle_shoe = np.asarray(core.shoe_pts[RIGHT].markers_xz)
    for j in range(4):
        p_foot = np.array([ankle_shoe[j, 0], 0.0, ankle_shoe[j, 1]])
        expected = x_wf.multiply(p_foot)
        got = markers[4 + j]
        # Closed form == multibody kinematics (to float rounding), x and z; hip at (0, hz).
        assert got[0] == pytest.approx(expected[0], abs=1e-12)
        assert got[2] - hz == pytest.approx(expected[2], abs=1e-12)
    # The lateral malleolus sits on the shank's distal end, the ankle joint (the foot body's
    # origin) in the sagittal plane, half the malleolar width plus the marker radius lateral.
    ankle = markers[marker_index("RANK")]
    assert ankle[0] == pytest.approx(x_wf.translation()[0], abs=1e-12)
    assert ankle[2] - hz == pytest.approx(x_wf.translation()[2], abs=1e-12)
    assert ankle[1] == pytest.approx(-(core.body.hip_half_width_m + ANKLE_MARKER_LATERAL_M))


def test_support_vertex_tables_match_brute_force(setup):
    core, _ = setup
    rng = np.random.default_rng(0)
    for leg in (0, 1):
        for which, hull in enumerate(
            (core.shoe_pts[leg].sole_hull_xz, core.shoe_pts[leg].anterior_hull_xz)
        ):
            for gamma in rng.uniform(-math.pi, math.pi, 500):
                brute = np.min(-math.sin(gamma) * hull[:, 0] + math.cos(gamma) * hull[:, 1])
                # The tick's table lookup of the lowest hull point equals the brute-force
                # minimum over the hull (to 1 um: well below the 0.5 mm marker noise).
                lowest = walker_kernel.lowest(core.support, leg, which, gamma, 0.0)
                assert lowest == pytest.approx(brute, abs=1e-6)
