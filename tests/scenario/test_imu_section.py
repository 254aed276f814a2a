"""The scenario's ``clearance_source`` and ``imu`` section: defaults, round trip, located errors,
and a scenario that does not use the IMU dumping exactly as before."""

from __future__ import annotations

from pathlib import Path

import pytest

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.loading import dump_scenario, load_scenario
from fesdiagram.scenario.schema import clearance_source
from fesdiagram.scenario.seeds import derive_seed
from systems.imu import MTW_AWINDA, SensorMount
from systems.imu.config import LslImu, StationImu
from systems.shoe import ShoeModel

LIVE = "station: !LiveMarkers {markers: !Lsl {name: M}, stimulator: !RecordingStimulator {}}\n"


def test_markers_is_the_default_and_leaves_the_dump_as_before() -> None:
    plain = load_scenario()
    spelled = load_scenario(text="clearance_source: markers\n")
    assert clearance_source(plain) == clearance_source(spelled) == "markers"
    # 'markers' is read as null, so the logged scenario_yaml of a marker run is unchanged:
    # no clearance_source line and no imu section in it
    assert spelled.clearance_source is None and spelled.imu is None
    text = dump_scenario(spelled)
    assert "clearance_source" not in text and "\nimu:" not in text
    assert text.replace("name: scenario", "name: default") == dump_scenario(plain)


def test_imu_gets_the_section_defaults_a_derived_seed_and_round_trips() -> None:
    s = load_scenario(text="clearance_source: imu\nseed: 5\n")
    assert clearance_source(s) == "imu" and isinstance(s.imu.source, StationImu)
    # seed derived as every stream's: SeedSequence([scenario, participant, k = 3])
    person_seed = int(getattr(s.participant_overrides, "seed", 0))
    assert s.imu.seed == derive_seed(5, person_seed, "imu")
    assert s.imu.spec() == MTW_AWINDA  # the default preset at 100 Hz, errors x 1
    again = load_scenario(text=dump_scenario(s))
    assert again.imu == s.imu and again.clearance_source == "imu"


def test_live_source_preset_rate_and_mount() -> None:
    s = load_scenario(text=LIVE + "clearance_source: imu\nimu: {source: !LslImu {name: Feet}, "
                      "preset: bmi270, rate_hz: 200, noise_scale: 2, "
                      "mount: {position_m: [0.12, 0.01, 0.08], rpy_deg: [4, -10, 6]}}\n")
    assert s.imu.source == LslImu(name="Feet")
    spec = s.imu.spec()
    assert spec.rate_hz == 200.0 and spec.name == "Bosch BMI270 x2"
    right = s.imu.sensor_mount(ShoeModel.default("right"))
    left = s.imu.sensor_mount(ShoeModel.default("left"))
    assert right == SensorMount.from_rpy_deg((0.12, 0.01, 0.08), 4.0, -10.0, 6.0)
    # the left shoe is the right's mirror image: y, roll and yaw negated
    assert left == SensorMount.from_rpy_deg((0.12, -0.01, 0.08), -4.0, -10.0, -6.0)
    again = load_scenario(text=dump_scenario(s))
    assert again.imu == s.imu


def test_a_live_source_still_simulates_and_a_live_station_needs_one() -> None:
    from fesdiagram.scenario.plan import make_plan
    from fesdiagram.scenario.run_setup import RunSetup
    from fesdiagram.scenario.schema import LiveMarkers

    lab_file = load_scenario(text="imu: {source: !LslImu {name: Feet}}\n")
    # the simulated station makes its own IMU whatever the source says
    assert make_plan(lab_file).imu.ground_velocity_m_s == pytest.approx((-1.2, 0.0, 0.0))
    plain = load_scenario(text="imu: {}\n")
    with pytest.raises(ValueError, match="field 'imu.source': got !StationImu, a live station"):
        make_plan(plain, setup=RunSetup(station=LiveMarkers()))


def test_default_mount_is_on_the_instep() -> None:
    s = load_scenario(text="imu: {}\n")
    shoe = ShoeModel.default("right")
    assert s.imu.sensor_mount(shoe) == SensorMount.on_instep(shoe)
    assert s.clearance_source is None  # an IMU logged beside, the markers still in control


@pytest.mark.parametrize(("text", "message"), [
    ("clearance_source: gps\n",
     "field 'clearance_source': got 'gps', allowed one of markers, imu or null (markers)"),
    ("imu: {preset: mpu6050}\n",
     "field 'imu.preset': got 'mpu6050', allowed one of bmi270, mtw_awinda"),
    ("imu: {rate_hz: 120}\n", "field 'imu.rate_hz': got 120.0, allowed one of 100, 200, 300"),
    ("imu: {rate_hz: 200}\n", "field 'imu.rate_hz': got 200.0, the simulated walker moves once"),
    ("imu: {noise_scale: 11}\n", "field 'imu.noise_scale': got 11.0, allowed [0, 10]"),
    ("imu: {mount: {rpy_deg: [0, 200, 0]}}\n", "field 'imu.mount.rpy_deg': got [0.0, 200.0"),
    ("imu: {mount: {position_m: [0.1, 0.0]}}\n", "field 'imu.mount.position_m': got (0.1, 0.0)"),
    (LIVE + "imu: {}\n", "field 'imu.source': got !StationImu, a live station"),
    (LIVE + "imu: {source: !LslImu {name: ''}}\n", "field 'imu.source': got !LslImu with an "
     "empty name"),
    ("imu: {sensor: bmi270}\n", "field 'imu.sensor': unknown field; allowed fields: source"),
    ("gait_phase_source: gyro\nimu: {}\n",
     "field 'gait_phase_source': got 'gyro', allowed one of markers, imu or null (markers)"),
    ("gait_phase_source: imu\n", "field 'gait_phase_source': got 'imu', which needs an imu "
     "section"),
])
def test_bad_values_name_the_file_and_field(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text(text)
    with pytest.raises(UserInputError) as info:
        load_scenario(path)
    assert str(path) in str(info.value) and message in str(info.value)
