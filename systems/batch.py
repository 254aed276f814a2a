"""The batch dimension every block shares: one block steps ``batch`` independent instances.

A block built with ``batch = N`` (default 1) holds N instances of its concern (N walkers, N
clearance estimators of one leg, N supervisors, ...), one per recording, and pays pydrake's
price per call (about 5 us per system and tick, ``docs/performance.md``) once per tick for all N.

**Port layout.** A port whose size is ``k`` for one instance has size ``k * N``, the instances
stacked instance-major: instance ``i``'s ``k`` values are entries ``[k * i, k * i + k)``, in the
one-instance layout (``docs/ports.md``). ``batch = 1`` is exactly today's port.

**Parameters.** Each per-instance parameter (participant, speed, slope, calibration, seeds)
is given once for all instances or as a sequence of exactly N values (:func:`per_instance`);
what shapes the block (its port sizes, its update period and offset, a method that selects
another kernel) must be the same for all N (:func:`shared`), so one diagram holds recordings of
one condition shape. Instance ``i`` of a batched block computes exactly what a block built
with instance ``i``'s parameters alone computes: the compiled kernels loop over the instances
and call the one-instance code on each (bit for bit, tested per block).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeVar

T = TypeVar("T")


def check_batch(batch: object) -> int:
    """``batch`` as an int >= 1 (``ValueError`` naming it otherwise)."""
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch: got {batch!r}, must be an int >= 1")
    return batch


def per_instance(
    name: str, value: T | Sequence[T], batch: int, kind: type | tuple[type, ...]
) -> list[T]:
    """``value`` for each of ``batch`` instances: one ``kind`` shared by all, or a sequence of
    exactly ``batch`` of them (``ValueError`` naming ``name`` otherwise)."""
    check_batch(batch)
    if isinstance(value, kind):
        return [value] * batch  # type: ignore[list-item]
    values = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else None
    if values is None or len(values) != batch or not all(isinstance(v, kind) for v in values):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise ValueError(
            f"{name}: got {value!r}; must be one {names} or a sequence of batch ({batch}) of them"
        )
    return values


def per_instance_float(name: str, value: float | Sequence[float], batch: int) -> list[float]:
    """:func:`per_instance` of a number (int or float), as floats."""
    return [float(v) for v in per_instance(name, value, batch, (int, float))]


def shared(name: str, values: Sequence[T], key: Callable[[T], Any] | None = None) -> T:
    """The one value every instance has (``values[0]``); ``ValueError`` naming ``name`` when two
    instances differ (by ``key`` of each, default the value itself): a batch shares its shape."""
    first = values[0]
    want = key(first) if key is not None else first
    for i, value in enumerate(values[1:], start=1):
        got = key(value) if key is not None else value
        if got != want:
            raise ValueError(
                f"{name}: instance {i} has {got!r}, instance 0 {want!r}; one batch shares it "
                "(batch recordings of one shape together)"
            )
    return first


def add_split(builder: Any, name: str, sizes: Sequence[int], batch: int) -> tuple[Any, list[Any]]:
    """A C++ system named ``name`` that splits one port of ``batch`` stacked instances of the
    fields ``sizes`` into one port per field (each ``batch`` stacked instances of that field);
    returns ``(its input port, its output ports)``.

    ``batch = 1``: a ``Demultiplexer(sizes)``, as every diagram had before batching. Otherwise a
    ``Selector`` taking field ``j`` of instance ``i`` from ``[i * sum(sizes) + offset_j, ...)``:
    plain copies in C++, so a NaN in one entry never reaches another (a gain matrix would)."""
    from pydrake.systems.primitives import Demultiplexer, Selector, SelectorParams

    check_batch(batch)
    if batch == 1:
        system = builder.AddNamedSystem(name, Demultiplexer(list(sizes)))
        return system.get_input_port(0), [system.get_output_port(j) for j in range(len(sizes))]
    width = sum(sizes)
    params = SelectorParams()
    params.inputs = [SelectorParams.InputPortParams(name="u0", size=batch * width)]
    outputs = []
    for j, size in enumerate(sizes):
        offset = sum(sizes[:j])
        selections = [
            SelectorParams.OutputSelection(input_port_index=0, input_offset=i * width + offset + e)
            for i in range(batch) for e in range(size)
        ]
        outputs.append(SelectorParams.OutputPortParams(name=f"y{j}", selections=selections))
    params.outputs = outputs
    system = builder.AddNamedSystem(name, Selector(params))
    return system.get_input_port(0), [system.get_output_port(j) for j in range(len(sizes))]


def add_gather(
    builder: Any, name: str, sizes: Sequence[int], batch: int
) -> tuple[list[Any], Any]:
    """The inverse of :func:`add_split`: one input port per field (``batch`` stacked instances
    of it) into one port of ``batch`` stacked instances of all the fields, in order; returns
    ``(its input ports, its output port)``. ``batch = 1``: a ``Multiplexer(sizes)``."""
    from pydrake.systems.primitives import Multiplexer, Selector, SelectorParams

    check_batch(batch)
    if batch == 1:
        system = builder.AddNamedSystem(name, Multiplexer(list(sizes)))
        return [system.get_input_port(j) for j in range(len(sizes))], system.get_output_port(0)
    params = SelectorParams()
    params.inputs = [
        SelectorParams.InputPortParams(name=f"u{j}", size=batch * size)
        for j, size in enumerate(sizes)
    ]
    selections = [
        SelectorParams.OutputSelection(input_port_index=j, input_offset=i * size + e)
        for i in range(batch) for j, size in enumerate(sizes) for e in range(size)
    ]
    params.outputs = [SelectorParams.OutputPortParams(name="y0", selections=selections)]
    system = builder.AddNamedSystem(name, Selector(params))
    return [system.get_input_port(j) for j in range(len(sizes))], system.get_output_port(0)
