# yaml-language-server: $schema=../schema/plan.schema.json
# The bend angle against the overall heating time (preheat only): the source
# paper's Table 1. No parameter-file is written: this plan characterises.
version: 1
name: heating_curve
description: β against overall heating time for a -45° bend (paper, Table 1)
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
fixed: {heating_s: 0.0}
design:
  sweep: {preheat_s: {from: 1.5, to: 5.0, step: 0.5}}
  replicates: 1
choose:
  parameter: preheat_s
  objective: {fastest_within: {tolerance_deg: 3.0}}
