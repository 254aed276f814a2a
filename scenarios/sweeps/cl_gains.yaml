# Study 1 (issue 16): the closed loop's gains kp, kd and its threshold c_thr over the default
# cohort, 1.2 m/s level. Right TA by the assist-as-needed law (the base scenario, ol_cl), every
# cycle stimulated so each run has as many closed-loop swings as strides.
#   fesdiagram sweep scenarios/sweeps/cl_gains.yaml --out cl_gains
name: cl_gains
description: >
  Assist-as-needed gains (kp, kd) and threshold c_thr on the right TA, six participants,
  1.2 m/s level, every cycle stimulated.
scenario: ../protocol/ol_cl_1.2ms_level.yaml
participants: all
leg: right
set:
  duration_s: 120.0
  delivery_probability: 1.0
grid:
  assist_as_needed.kp_us_per_mm: [10.0, 25.0, 40.0]
  assist_as_needed.kd_us_s_per_mm: [0.0, 0.7]
  assist_as_needed.c_thr_mm: [20.0, 30.0]
