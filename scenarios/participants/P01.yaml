# Virtual participant P01 of the simulated cohort (4 male, 2 female, age 29 +- 6 y,
# mass 75 +- 10 kg, like the paper's). u_thr/u_max are what the paper's 50-us-step
# identification finds (`fesdiagram identify P01` re-runs it on the plant);
# torques and every other default are explained in docs/plant.md.
name: P01
sex: male
age_years: 27.0
height_m: 1.8
mass_kg: 82.0
ta_left:
  u_thr_us: 150.0
  u_max_us: 400.0
  max_torque_nm: 18.0
  threshold_torque_nm: 1.0
  recruitment_tau_us: 190.0
ta_right:
  u_thr_us: 150.0
  u_max_us: 350.0
  max_torque_nm: 17.0
  threshold_torque_nm: 1.0
  recruitment_tau_us: 200.0
gs_left:
  u_thr_us: 150.0
  u_max_us: 400.0
  max_torque_nm: 28.0
  threshold_torque_nm: 1.8
  recruitment_tau_us: 190.0
gs_right:
  u_thr_us: 150.0
  u_max_us: 450.0
  max_torque_nm: 30.0
  threshold_torque_nm: 1.7
  recruitment_tau_us: 200.0
ankle:
  dorsiflexor_strength: 1.0
# Healthy swing (FES off, level; docs/plant.md "Swing"): MTC and MX1 within the healthy
# spread (Winter 1992, Schulz 2011), and the voluntary clearance strategy's amounts.
target_mtc_m: 0.013
swing:
  target_mx1_m: 0.033
  reflex_gain_deg_per_deg: 0.6
  knee_per_hip: 1.5
  adaptation_rate: 0.35
# How this participant answers assistance and perturbation (docs/plant.md, "Response to
# assistance"): regulation of clearance both ways (Emken 2007; time constant
# 1 / (gain + forgetting) = 18 strides, Noel 2009), what is given up first (ankle share),
# how far the TA drive falls (Kao & Ferris 2009, Geboers 2002), the perturbation memory
# (Scheidt 2001).
response:
  regulation_gain: 0.04
  regulation_forgetting: 0.015
  ankle_share: 0.3
  ta_drive_floor: 0.75
  hip_knee_slack_deg: 4.0
  perturbation_memory: 0.5
seed: 101
