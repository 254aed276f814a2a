# Protocol recording 3 of 18: FES OFF: no stimulation;
# 0.7 m/s, slope +5 deg, 1 min. Run it for any participant with
#   fesdiagram simulate scenarios/protocol/off_0.7ms_incline5.yaml --participant P02
name: off_0.7ms_incline5
participant: P01
condition: fes_off
speed_m_s: 0.7
slope_deg: 5.0
duration_s: 60.0
delivery_probability: 0.25
seed: 3
station: !SimulatedWalker {}
