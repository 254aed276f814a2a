# Study 2 (issue 16): the controller zoo on the right TA, AAN (the paper's closed loop) vs the
# open-loop trapezoid vs the stride-to-stride ILC, over the cohort at both protocol speeds and
# three slopes. The paper's protocol otherwise (GS foot-drop induction both legs, left TA open
# loop, delivery probability 0.25; results over the stimulated right-leg cycles).
#   fesdiagram sweep scenarios/sweeps/controllers.yaml --out controllers
name: controllers
description: >
  Right TA by assist-as-needed (AAN), open-loop trapezoid (OL) or iterative learning (ILC),
  six participants, 0.7 and 1.2 m/s, slopes -5, 0, +5 deg, 180 s, delivery probability 0.25.
scenario: ../protocol/ol_cl_1.2ms_level.yaml
participants: all
leg: right
grid:
  controllers.right.ta: [assist_as_needed, trapezoid, ilc]
  speed_m_s: [0.7, 1.2]
  slope_deg: [-5.0, 0.0, 5.0]
