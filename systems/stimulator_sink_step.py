"""The stimulator sink's sanitising and charge count, compiled: one 10 ms step of ``N`` sinks.

Per instance and channel (:class:`systems.stimulator_sink.StimulatorSink` states why)::

    dq [mC] = current_ma * pulse_width_us * frequency_hz * period_s * 1e-6

after a negative or non-finite pulse width or current is replaced by 0 (so a NaN never reaches
the device). A batched sink gives each instance exactly what a sink of one gives.
``NUMBA_DISABLE_JIT=1`` runs the same source as plain Python.

Array layouts (``n`` channels per instance): ``stimulation`` (N * 2n,) instance-major, per
instance ``[pulse width per channel [us], current per channel [mA]]``; ``scale`` (N,) the
instance's ``frequency_hz * period_s * 1e-6``; ``pulse_width_us``, ``current_ma``, ``added``
(N * n,) instance-major: what is sent and each channel's charge of this step [mC].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit("boolean(float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])",
      cache=True)
def sink_step(
    stimulation: np.ndarray, scale: np.ndarray, pulse_width_us: np.ndarray,
    current_ma: np.ndarray, added: np.ndarray,
) -> bool:
    """Write what each instance sends (sanitised) and each channel's charge of this step;
    return whether any channel of any instance carries charge this step."""
    batch = scale.shape[0]
    n = pulse_width_us.shape[0] // batch
    charged = False
    for i in range(batch):
        for c in range(n):
            w = stimulation[2 * n * i + c]
            a = stimulation[2 * n * i + n + c]
            if not w > 0.0 or w == math.inf:  # negative, NaN or inf -> 0
                w = 0.0
            if not a > 0.0 or a == math.inf:
                a = 0.0
            pulse_width_us[n * i + c] = w
            current_ma[n * i + c] = a
            q = a * w
            if q > 0.0:
                added[n * i + c] = q * scale[i]
                charged = True
            else:
                added[n * i + c] = 0.0
    return charged
