# The simulated production of the recalibration campaign (tests/schedule.rs): a
# preform of negative bends that the -45° parameters cover.
version: 1
name: production
material: TC960
tail_mm: 40
bends:
  - {l_mm: 50, beta_deg: -30}
  - {l_mm: 45, beta_deg: -45}
  - {l_mm: 45, beta_deg: -60}
  - {l_mm: 40, beta_deg: -40}
  - {l_mm: 40, beta_deg: -50}
  - {l_mm: 40, beta_deg: -35}
