# Study 3 (issue 16): 30-minute walks with a fatiguing muscle, every cycle stimulated: the
# open-loop trapezoid vs the closed loop (AAN) vs the ILC on the right TA; MTC, toe contacts and
# the TA's fitness over time (results.csv, timeline.png).
#   fesdiagram sweep scenarios/sweeps/fatigue_30min.yaml --out fatigue_30min
name: fatigue_30min
description: >
  30 min at 1.2 m/s level, every cycle stimulated (delivery probability 1), right TA by OL,
  CL (AAN) or ILC, six participants.
scenario: ../protocol/ol_cl_1.2ms_level.yaml
participants: all
leg: right
set:
  duration_s: 1800.0
  delivery_probability: 1.0
grid:
  controllers.right.ta: [trapezoid, assist_as_needed, ilc]
