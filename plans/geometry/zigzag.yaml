# yaml-language-server: $schema=../../schema/geometry.schema.json
# A zig-zag preform: six alternating ±45° bends, 40 mm apart. Bend it with
#   planrun bend plans/geometry/zigzag.yaml [--dry-run]
# (heating times from params/TC960.yaml, offsets from params/TC960.offsets.yaml).
version: 1
name: zigzag
material: TC960
tail_mm: 40
bends:
  - {l_mm: 60, alpha_deg: 0, beta_deg: -45}
  - {l_mm: 40, alpha_deg: 0, beta_deg: 45}
  - {l_mm: 40, alpha_deg: 0, beta_deg: -45}
  - {l_mm: 40, alpha_deg: 0, beta_deg: 45}
  - {l_mm: 40, alpha_deg: 0, beta_deg: -45}
  - {l_mm: 40, alpha_deg: 0, beta_deg: 45}
