version: 1
name: bad
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
fixed: {preheat_s: 3.0}
design:
  sweep: {heating_s: {from: 0.0, to: 2.5, step: 0.5}}
  replicates: 2
choose:
  parameter: heating_s
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
  calibration: {interval_scale: 0}
