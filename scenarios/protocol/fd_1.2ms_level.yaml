# Protocol recording 11 of 18: FES FD: GS of both legs stimulated (trapezoid, mid-stance -> heel strike) to induce foot drop;
# 1.2 m/s, slope +0 deg, 3 min. Run it for any participant with
#   fesdiagram simulate scenarios/protocol/fd_1.2ms_level.yaml --participant P02
name: fd_1.2ms_level
participant: P01
condition: fd
speed_m_s: 1.2
slope_deg: 0.0
duration_s: 180.0
delivery_probability: 0.25
seed: 11
station: !SimulatedWalker {}
