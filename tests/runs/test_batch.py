"""Recordings simulated together in one batched diagram give, every one of them, the log it gives
alone: every key, bit for bit (participants x speeds x slopes x durations mixed); a fault in one
recording of a batch never touches the others; sweeps with mixed controllers batch by shape."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fesdiagram.runs.batch import batch_groups, batch_shape, simulate_batch
from fesdiagram.runs.core import run_to_end
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.schema import PROTOCOL_DIR
from systems.gait_codes import DeviceStatus, Fault
from systems.stimulator_sink import RecordingBackend

MIXED = [  # (participant, protocol file, seconds): 6 participants, 2 speeds, 3 slopes
    ("P01", "ol_cl_1.2ms_level", 2.0),
    ("P02", "ol_cl_0.7ms_incline5", 1.2),
    ("P03", "ol_cl_1.2ms_decline5", 1.555),
    ("P04", "ol_cl_0.7ms_level", 2.0),
    ("P05", "ol_cl_1.2ms_incline5", 1.2),
    ("P06", "ol_cl_0.7ms_decline5", 2.0),
    ("P01", "ol_cl_0.7ms_incline5", 1.555),
    ("P02", "ol_cl_1.2ms_level", 2.0),
]


def _scenarios(delivery: float | None = None) -> list:
    scenarios = []
    for person, stem, seconds in MIXED:
        s = load_scenario(PROTOCOL_DIR / f"{stem}.yaml", participant=person,
                          duration_scale=seconds / 180.0)
        if delivery is not None:
            s.delivery_probability = delivery  # every cycle stimulated: the fault has work
        scenarios.append(s)
    return scenarios


def _same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> list[str]:
    """Keys of ``a`` and ``b`` that differ (shape, dtype or any bit; NaN equal to NaN)."""
    bad = sorted(set(a) ^ set(b))
    for key in set(a) & set(b):
        x, y = a[key], b[key]
        if x.shape != y.shape or x.dtype != y.dtype or not np.array_equal(
            x, y, equal_nan=x.dtype.kind == "f"
        ):
            bad.append(key)
    return bad


def test_a_mixed_batch_of_8_gives_each_recording_its_solo_log_on_every_key() -> None:
    scenarios = _scenarios()
    assert len({batch_shape(s) for s in scenarios}) == 1  # one condition shape, 8 recordings
    batch = simulate_batch(scenarios)
    for i, scenario in enumerate(scenarios):
        alone, _ = run_to_end(scenario)
        got = batch.arrays(i)
        assert _same(got, alone) == [], (i, MIXED[i])
        # each ends where it ends alone (its last sample within its duration), not at the
        # batch's end: the batch runs 2 s, 3 of its recordings 1.2 s and 2 of them 1.555 s
        assert scenario.duration_s - 0.01 < got["t"][-1] <= scenario.duration_s
    assert len(alone) > 50  # every key of the log: markers, legs, channels, truths, plant


class _FailingBackend:
    """The batched simulation's RecordingBackend whose instance ``hit`` reports a stimulator
    failure from ``after_s`` on (a cable pulled in one recording of the batch)."""

    hit, after_s = 3, 1.6

    def __new__(cls, *args: object, **kwargs: object) -> object:
        backend = RecordingBackend(*args, **kwargs)
        healthy = backend.apply_batch

        def apply_batch(t: float, pw: np.ndarray, ma: np.ndarray) -> np.ndarray:
            status = healthy(t, pw, ma).copy()
            if t >= cls.after_s:
                status[cls.hit] = float(DeviceStatus.DISCONNECTED)
            return status

        backend.apply_batch = apply_batch  # type: ignore[method-assign]
        return backend


def test_a_fault_in_one_of_8_never_touches_the_others(monkeypatch: pytest.MonkeyPatch) -> None:
    import systems.stimulator_sink

    scenarios = _scenarios(delivery=1.0)
    clean = simulate_batch(scenarios)
    monkeypatch.setattr(systems.stimulator_sink, "RecordingBackend", _FailingBackend)
    faulty = simulate_batch(scenarios)
    hit = _FailingBackend.hit
    for i in range(len(scenarios)):
        got, want = faulty.arrays(i), clean.arrays(i)
        if i != hit:
            assert _same(got, want) == [], i  # bit for bit what it gives with no fault
            assert not (got["supervisor/fault"] & int(Fault.STIMULATOR)).any()
            continue
        after = got["t"] > _FailingBackend.after_s + 0.015  # the status reaches the supervisor
        assert (got["supervisor/fault"][after] & int(Fault.STIMULATOR)).all()
        for channel in ("ta_left", "ta_right", "gs_left", "gs_right"):
            assert not got[f"{channel}/pulse_width_us"][after].any()
        # it stimulated before the fault, and would have gone on
        before = ~after
        assert got["gs_left/pulse_width_us"][before].any()
        assert want["gs_left/pulse_width_us"][after].any()


def test_batch_groups_cut_each_shape_into_nearly_equal_batches() -> None:
    items = [("a", k) for k in range(7)] + [("b", k) for k in range(3)] + [(None, 0)]
    groups = batch_groups(items, lambda item: item[0], 3)
    # 7 of shape a in 3 batches (3, 2, 2), 3 of shape b in one, the unbatchable alone
    assert [len(g) for g in groups] == [3, 2, 2, 3, 1]
    assert [g[0][0] for g in groups] == ["a", "a", "a", "b", None]
    assert [item for g in groups for item in g] == items  # every item once, in order
    assert all(len(g) == 1 for g in batch_groups(items, lambda item: item[0], 1))


def test_a_sweep_with_mixed_controllers_batches_by_shape_and_equals_each_point_alone(
    tmp_path: Path,
) -> None:
    # what the sweep's tasks run (in this process here: the pool and Ray call the same
    # functions, tests/studies/test_sweep.py runs them there)
    from fesdiagram.studies.sweep import load_sweep, plan_sweep
    from fesdiagram.studies.sweep_run import run_point, run_points_batch

    sweep = tmp_path / "mixed.yaml"
    sweep.write_text(
        f"name: mixed\nscenario: {PROTOCOL_DIR / 'ol_cl_1.2ms_level.yaml'}\n"
        "participants: [P01, P02]\nleg: right\nset: {duration_s: 2.0, delivery_probability: 1.0}\n"
        "grid:\n  controllers.right.ta: [assist_as_needed, trapezoid, ilc]\n"
        "  slope_deg: [0.0, 5.0]\n"
    )
    points = [p for p in plan_sweep(load_sweep(sweep)) if p.index % 4 != 3]  # P02 on 5 deg out
    batches = batch_groups(points, lambda point: point.shape, 36)
    assert len(points) == 9 and [len(b) for b in batches] == [3, 3, 3]  # three controllers
    batched = [r for b in batches for r in run_points_batch(b, keep_log=True)]
    for a in batched:
        b = run_point(a.point, keep_log=True)
        assert a.status == b.status == "done", (a.error, b.error)
        for x, y in ((a.values, b.values), (a.timeline, b.timeline)):  # NaN equal to NaN
            assert x.keys() == y.keys()
            assert all(np.array_equal(x[k], y[k], equal_nan=True) for k in x), (x, y)
        (tmp_path / "a.npz").write_bytes(a.log_bytes)
        (tmp_path / "b.npz").write_bytes(b.log_bytes)
        with np.load(tmp_path / "a.npz") as x, np.load(tmp_path / "b.npz") as y:
            assert _same({k: x[k] for k in x.files}, {k: y[k] for k in y.files}) == []
