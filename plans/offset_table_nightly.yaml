# yaml-language-server: $schema=../schema/plan.schema.json
# The offset table the nightly recalibration rebuilds: the angles the
# parameter-file's -45° entry covers (-25°..-65°), bent at the production
# heating times taken from the parameter-file itself.
version: 1
name: offset_table_nightly
description: Offset table over -65°..-25° at the parameter-file's heating times
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0}
design:
  offset_table:
    fulcrums_deg: [-65, -55, -45, -35, -25]
    params: params/TC960.yaml
    replicates: 3
    validation: {replicates: 2, rounds: 3, damping: 0.9, tolerance_deg: 0.3, midpoints: true}
    write: params/TC960.offsets.yaml
  order: {randomise: true, seed: 5}
on_fault: {retries: 2, then: abort}
