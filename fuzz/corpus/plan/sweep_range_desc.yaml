version: 1
name: sweep_range_desc
material: TC960
specimen: {length_mm: 120, l_mm: 60, beta_deg: 30}
fixed: {heating_s: 0.5}
design:
  sweep: {preheat_s: {from: 3.0, to: 2.0, step: -0.25}}
