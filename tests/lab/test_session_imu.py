"""The foot-worn IMU's mount calibrated in a lab session: a static pose and a few steps of each
shoe's sensor into the session file's ``imu_mount`` (when and how), read back with located
errors, and used by a run's IMU estimators instead of the scenario's mount, which the run
says."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from fesdiagram.errors import UserInputError
from fesdiagram.lab.recording import RecordingRequest, _imu_mounts
from fesdiagram.lab.session_file import read_session, session_imu_mounts, write_section
from fesdiagram.lab.session_imu import calibrate_session_imu
from fesdiagram.scenario.loading import load_scenario
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams
from systems.imu.config import LslImu
from systems.imu.kinematics import ShoeTrajectory
from systems.imu.sensor import simulate_imu
from systems.imu.spec import MTW_AWINDA, SensorMount
from systems.markers import LEGS
from systems.shoe import ShoeModel

RATE = 100.0
STATIC_S, WALK_S = 1.0, 4.0
# each shoe's sensor turned on its shoe differently (what the calibration must find)
TRUE = {leg: SensorMount.on_instep(ShoeModel.default(leg)).rotated(
    roll_deg=r, pitch_deg=p, yaw_deg=y) for leg, (r, p, y) in
    (("left", (-5.0, -12.0, 8.0)), ("right", (6.0, -15.0, 12.0)))}


def _streams() -> tuple[np.ndarray, np.ndarray]:
    """(static, walking) samples of both feet (S, 12), (W, 12) at 100 Hz: standing flat, then
    the analytic walk (an error-free sensor: the mount is then found to rounding)."""
    spec = MTW_AWINDA.scaled_errors(0.0)
    n = int(STATIC_S * RATE) + 20
    z = np.zeros((n, 3))
    still = ShoeTrajectory(np.arange(n) / RATE, np.repeat(np.eye(3)[None], n, axis=0), z, z, z,
                           z, z).port_rows()
    walk = AnalyticWalk(AnalyticWalkParams(), strides=4, seed=2)
    rows = walk.trajectory(np.arange(0.0, WALK_S + 0.5, 1.0 / RATE)).port_rows()
    static = np.hstack([simulate_imu(still, spec, TRUE[leg], 1) for leg in LEGS])
    walking = np.hstack([simulate_imu(rows, spec, TRUE[leg], 2) for leg in LEGS])
    return static, walking


class _Client:
    """Plays the static pose, then the walk, on the monotonic clock from its start (the
    grid's values are the samples at the nearest 100 Hz index)."""

    def __init__(self) -> None:
        self.static, self.walking = _streams()
        self.t0 = time.monotonic()
        self.walk_t0 = None

    def resample(self, times: np.ndarray):
        out = np.full((len(times), 12), np.nan)
        for j, t in enumerate(times):
            if self.walk_t0 is None or t < self.walk_t0:
                i = int(round((t - self.t0) * RATE)) % len(self.static)
                out[j] = self.static[i]
            else:
                i = int(round((t - self.walk_t0) * RATE))
                out[j] = self.walking[min(i, len(self.walking) - 1)]
        return out, time.monotonic(), None


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(a @ b.T).magnitude()))


def test_a_session_calibrates_each_shoes_mount_into_its_file(tmp_path: Path) -> None:
    session = tmp_path / "P01.yaml"
    write_section(session, "muscles", {"identified_utc": "x"})  # kept as it is
    client = _Client()
    lines: list[str] = []

    def ask(text: str) -> str:
        lines.append(text)
        if "walk" in text:  # the operator starts the treadmill walk
            client.walk_t0 = time.monotonic()
        return ""

    positions = {leg: TRUE[leg].position_m for leg in LEGS}
    section = calibrate_session_imu(client, session, source="lsl:Feet", positions=positions,
                                    rate_hz=RATE, say=lines.append, ask=ask,
                                    calibrated_utc="2026-12-23T20:00:00Z",
                                    static_s=STATIC_S, walk_s=WALK_S)
    assert "stand still" in lines[0] and "walk on the treadmill" in lines[1]
    doc = read_session(session)
    assert doc["muscles"] == {"identified_utc": "x"} and doc["imu_mount"] == section
    assert section["calibrated_utc"] == "2026-12-23T20:00:00Z" and section["source"] == \
        "lsl:Feet"
    assert section["how"].startswith("static pose 1 s + 4 s of walking at 100 Hz")
    mounts, how = session_imu_mounts(doc, where=str(session))
    assert how.startswith(f"{session} (calibrated 2026-12-23T20:00:00Z, static pose")
    for leg in LEGS:
        # an error-free sensor on a planar walk: each shoe's own mount, to 0.05 deg
        assert _angle_deg(mounts[leg].rotation_matrix, TRUE[leg].rotation_matrix) < 0.05, leg
        assert mounts[leg].position_m == pytest.approx(TRUE[leg].position_m)
        assert section[leg]["steps"] >= 3 and section[leg]["planarity"] > 0.99


def test_a_pose_that_moved_is_refused_and_nothing_written(tmp_path: Path) -> None:
    session = tmp_path / "P01.yaml"
    client = _Client()
    client.walk_t0 = client.t0  # walking already during the "static pose"
    with pytest.raises(UserInputError, match="imu calibration: left shoe: .*nothing written"):
        calibrate_session_imu(client, session, source="lsl:Feet",
                              positions={leg: TRUE[leg].position_m for leg in LEGS},
                              rate_hz=RATE, say=lambda _: None, ask=None, calibrated_utc="x",
                              static_s=STATIC_S, walk_s=0.6)
    assert not session.exists()


def _write(tmp_path: Path, left: dict, right: dict | None = None) -> Path:
    good = {"position_m": [0.12, 0.0, 0.08], "rotation": np.eye(3).ravel().tolist()}
    doc = {"fesdiagram_session": 1,
           "imu_mount": {"calibrated_utc": "2026-12-23T20:00:00Z", "how": "static pose 3 s",
                         "left": left, "right": good if right is None else right}}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize(("left", "match"), [
    (None, r"imu_mount.left: missing"),
    ({"position_m": [0.1, 0.0, 0.08]}, r"imu_mount.left: KeyError\('rotation'\)"),
    ({"position_m": [0.1, 0.0, 0.08], "rotation": [1, 0, 0]},
     r"imu_mount.left.rotation: got 3 values, must be 9"),
    ({"position_m": [0.1, 0.0, 0.08], "rotation": [1, 0, 0, 0, 1, 0, 0, 0, 2]},
     r"imu_mount.left.rotation: not a rotation"),
    ({"position_m": [0.1, 0.0, 0.08], "rotation": [1, 0, 0, 0, 1, 0, 0, 0, -1]},
     r"imu_mount.left.rotation: not a rotation .*det -1"),
    ({"position_m": [3.0, 0.0, 0.08], "rotation": [1, 0, 0, 0, 1, 0, 0, 0, 1]},
     r"imu_mount.left.position_m"),
])
def test_a_bad_mount_entry_is_refused_naming_the_file_and_field(tmp_path: Path, left,
                                                                match: str) -> None:
    path = _write(tmp_path, left)
    with pytest.raises(UserInputError, match=f"{path}: {match}"):
        session_imu_mounts(read_session(path), where=str(path))


def test_a_run_uses_the_sessions_mount_else_the_scenarios(tmp_path: Path) -> None:
    from fesdiagram.builders.diagram import make_diagram
    from fesdiagram.builders.stations.hardware import HardwareDevices, make_imu_client
    from fesdiagram.runs.realtime.runner import realtime_setup
    from fesdiagram.runs.realtime.session import hardware_station
    from systems.imu import estimator_kernel as ek
    from systems.stimulator_sink import RecordingBackend

    turned = Rotation.from_euler("xyz", [3.0, -10.0, 5.0], degrees=True).as_matrix()
    entry = {"position_m": [0.13, 0.01, 0.085], "rotation": turned.ravel().tolist()}
    path = _write(tmp_path, entry, entry)
    scenario = load_scenario(imu=LslImu(name="Feet"))
    request = RecordingRequest(scenario=None, port="/dev/null", imu="lsl:Feet", session=path)
    geometry, text = _imu_mounts(request, scenario, None)
    assert text.startswith(f"calibrated, {path} (calibrated 2026-12-23T20:00:00Z, static pose")
    assert geometry.imu_mounts["left"].position_m == (0.13, 0.01, 0.085)
    plain_geometry, plain = _imu_mounts(RecordingRequest(None, "/dev/null"), scenario, None)
    assert plain_geometry is None and plain.startswith("the scenario's imu.mount (on the instep")

    class _Markers:
        def latest(self):
            return None

    station = hardware_station(scenario, port="/dev/null", markers="lsl:Mocap")
    devices = HardwareDevices.wrap(_Markers(), RecordingBackend(), make_imu_client(scenario))
    built = make_diagram(scenario, setup=realtime_setup(scenario, station), geometry=geometry,
                         devices=devices)
    for leg in LEGS:  # the estimators model the session's mount, not the scenario's
        est = built.controller.GetSubsystemByName(f"imu_clearance_{leg}")
        np.testing.assert_allclose(est._params[0, ek.EP_MOUNT_R:ek.EP_MOUNT_R + 9],
                                   turned.ravel(), atol=1e-12)
        np.testing.assert_allclose(est._params[0, ek.EP_MOUNT_P:ek.EP_MOUNT_P + 3],
                                   (0.13, 0.01, 0.085))
