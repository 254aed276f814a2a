# Virtual participant P02 of the simulated cohort (4 male, 2 female, age 29 +- 6 y,
# mass 75 +- 10 kg, like the paper's). u_thr/u_max are what the paper's 50-us-step
# identification finds (`fesdiagram identify P02` re-runs it on the plant);
# torques and every other default are explained in docs/plant.md.
name: P02
sex: male
age_years: 34.0
height_m: 1.76
mass_kg: 78.0
ta_left:
  u_thr_us: 100.0
  u_max_us: 350.0
  max_torque_nm: 16.0
  threshold_torque_nm: 1.0
  recruitment_tau_us: 180.0
ta_right:
  u_thr_us: 150.0
  u_max_us: 400.0
  max_torque_nm: 17.5
  threshold_torque_nm: 1.0
  recruitment_tau_us: 190.0
gs_left:
  u_thr_us: 200.0
  u_max_us: 450.0
  max_torque_nm: 25.0
  threshold_torque_nm: 1.6
  recruitment_tau_us: 210.0
gs_right:
  u_thr_us: 150.0
  u_max_us: 400.0
  max_torque_nm: 24.0
  threshold_torque_nm: 1.9
  recruitment_tau_us: 195.0
ankle:
  dorsiflexor_strength: 1.0
# Healthy swing (FES off, level; docs/plant.md "Swing"): MTC and MX1 within the healthy
# spread (Winter 1992, Schulz 2011), and the voluntary clearance strategy's amounts.
target_mtc_m: 0.012
swing:
  target_mx1_m: 0.032
  reflex_gain_deg_per_deg: 0.5
  knee_per_hip: 1.3
  adaptation_rate: 0.3
# How this participant answers assistance and perturbation (docs/plant.md, "Response to
# assistance"): regulation of clearance both ways (Emken 2007; time constant
# 1 / (gain + forgetting) = 14 strides, Noel 2009), what is given up first (ankle share),
# how far the TA drive falls (Kao & Ferris 2009, Geboers 2002), the perturbation memory
# (Scheidt 2001).
response:
  regulation_gain: 0.05
  regulation_forgetting: 0.02
  ankle_share: 0.2
  ta_drive_floor: 0.72
  hip_knee_slack_deg: 5.0
  perturbation_memory: 0.6
seed: 102
