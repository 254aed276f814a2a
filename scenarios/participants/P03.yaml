# Virtual participant P03 of the simulated cohort (4 male, 2 female, age 29 +- 6 y,
# mass 75 +- 10 kg, like the paper's). u_thr/u_max are what the paper's 50-us-step
# identification finds (`fesdiagram identify P03` re-runs it on the plant);
# torques and every other default are explained in docs/plant.md.
name: P03
sex: female
age_years: 24.0
height_m: 1.65
mass_kg: 61.0
ta_left:
  u_thr_us: 150.0
  u_max_us: 350.0
  max_torque_nm: 12.0
  threshold_torque_nm: 1.0
  recruitment_tau_us: 170.0
ta_right:
  u_thr_us: 100.0
  u_max_us: 300.0
  max_torque_nm: 11.5
  threshold_torque_nm: 1.0
  recruitment_tau_us: 160.0
gs_left:
  u_thr_us: 150.0
  u_max_us: 400.0
  max_torque_nm: 17.0
  threshold_torque_nm: 1.5
  recruitment_tau_us: 180.0
gs_right:
  u_thr_us: 150.0
  u_max_us: 350.0
  max_torque_nm: 16.0
  threshold_torque_nm: 1.4
  recruitment_tau_us: 175.0
ankle:
  dorsiflexor_strength: 1.0
# Healthy swing (FES off, level; docs/plant.md "Swing"): MTC and MX1 within the healthy
# spread (Winter 1992, Schulz 2011), and the voluntary clearance strategy's amounts.
target_mtc_m: 0.014
swing:
  target_mx1_m: 0.035
  reflex_gain_deg_per_deg: 0.7
  knee_per_hip: 1.7
  adaptation_rate: 0.4
# How this participant answers assistance and perturbation (docs/plant.md, "Response to
# assistance"): regulation of clearance both ways (Emken 2007; time constant
# 1 / (gain + forgetting) = 21 strides, Noel 2009), what is given up first (ankle share),
# how far the TA drive falls (Kao & Ferris 2009, Geboers 2002), the perturbation memory
# (Scheidt 2001).
response:
  regulation_gain: 0.035
  regulation_forgetting: 0.012
  ankle_share: 0.4
  ta_drive_floor: 0.8
  hip_knee_slack_deg: 3.0
  perturbation_memory: 0.45
seed: 103
