# Issue 28: protocol recording 14 of 18: FES FD + FES OL (left TA, trapezoid) + FES CL (right TA, assist as needed);
# 0.7 m/s, slope +0 deg, 3 min. Run it for any participant with
#   fesdiagram simulate scenarios/protocol_imu/ol_cl_0.7ms_level.yaml --participant P02
# The closed loop (right TA) takes its clearance from a foot-worn IMU on each shoe (Xsens MTw
# Awinda figures, on the instep); the markers' clearance is logged beside (docs/imu.md).
name: ol_cl_0.7ms_level_imu
participant: P01
condition: ol_cl
speed_m_s: 0.7
slope_deg: 0.0
duration_s: 180.0
delivery_probability: 0.25
seed: 14
station: !SimulatedWalker {}
clearance_source: imu
imu: {preset: mtw_awinda}
