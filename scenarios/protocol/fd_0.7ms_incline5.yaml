# Protocol recording 9 of 18: FES FD: GS of both legs stimulated (trapezoid, mid-stance -> heel strike) to induce foot drop;
# 0.7 m/s, slope +5 deg, 3 min. Run it for any participant with
#   fesdiagram simulate scenarios/protocol/fd_0.7ms_incline5.yaml --participant P02
name: fd_0.7ms_incline5
participant: P01
condition: fd
speed_m_s: 0.7
slope_deg: 5.0
duration_s: 180.0
delivery_probability: 0.25
seed: 9
station: !SimulatedWalker {}
