# Protocol recording 15 of 18: FES FD + FES OL (left TA, trapezoid) + FES CL (right TA, assist as needed);
# 0.7 m/s, slope +5 deg, 3 min. Run it for any participant with
#   fesdiagram simulate scenarios/protocol/ol_cl_0.7ms_incline5.yaml --participant P02
name: ol_cl_0.7ms_incline5
participant: P01
condition: ol_cl
speed_m_s: 0.7
slope_deg: 5.0
duration_s: 180.0
delivery_probability: 0.25
seed: 15
station: !SimulatedWalker {}
