# yaml-language-server: $schema=../schema/plan.schema.json
# The offset table over -70°..60° (the source paper's Table 6 and Fig. 10):
# bend each fulcrum as commanded, then validate corrected commands (and the
# angles half-way between fulcrums) until the errors are within tolerance.
version: 1
name: offset_table
description: Springback offset table over -70°..60° at the production heating times
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0}
fixed: {preheat_s: 3.0, heating_s: 1.7}
design:
  offset_table:
    fulcrums_deg: [-70, -55, -40, -25, -10, 10, 25, 40, 60]
    replicates: 3
    rule: fit                  # or `paper`: correct only errors above threshold_deg (1.5°)
    validation: {replicates: 2, rounds: 3, damping: 0.9, tolerance_deg: 0.3, midpoints: true}
    write: params/TC960.offsets.yaml
  order: {randomise: true, seed: 5}
on_fault: abort
