# yaml-language-server: $schema=../../schema/geometry.schema.json
# A skewed multi-bend preform: bending lines turned by α, angles of both signs.
version: 1
name: skewed
material: TC960
tail_mm: 30
bends:
  - {l_mm: 50, alpha_deg: 15, beta_deg: -60}
  - {l_mm: 45, alpha_deg: -20, beta_deg: 30}
  - {l_mm: 35, alpha_deg: 10, beta_deg: -30}
  - {l_mm: 55, alpha_deg: 0, beta_deg: 50}
  - {l_mm: 40, alpha_deg: -10, beta_deg: -40}
