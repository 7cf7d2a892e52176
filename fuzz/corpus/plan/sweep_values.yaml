version: 1
name: sweep_values
material: TC960
specimen: {length_mm: 120, l_mm: 60, beta_deg: -45}
fixed: {preheat_s: 3.0}
design:
  sweep: {heating_s: {values: [0.0, 1.5, 0.75]}}
  replicates: 2
