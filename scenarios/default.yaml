# The built-in default of `fesdiagram simulate` (no scenario given): FES OL left + CL right,
# level treadmill at 1.2 m/s for 60 s, participant P01. Every field not named here takes the
# default documented in docs/scenarios.md.
name: default
participant: P01
condition: ol_cl
speed_m_s: 1.2
slope_deg: 0.0
duration_s: 60.0
delivery_probability: 0.25
seed: 0
station: !SimulatedWalker {}
