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
  # Learned by planrun simulate over drawn cells (docs/benchmarks.md#calibration-of-the-stated-uncertainties)
  calibration:
    interval_scale: 1.00
    within: [[0, 0], [0.2, 0.086], [0.52, 0.399], [0.58, 0.482], [0.6, 0.493], [0.7, 0.611], [0.78, 0.675], [0.86, 0.769], [0.91, 0.813], [0.95, 0.886], [0.96, 0.889], [1, 0.966]]
    fallback: [[0, 0.034], [0.15, 0.198], [0.76, 0.639], [0.91, 0.796], [0.98, 0.92], [0.995, 0.949], [1, 0.949]]
    source: "planrun simulate, 1000 cells, seed 1, drawing process.e50_s 2.3..3.3, process.springback_sat 0.02..0.08, process.scatter_deg 0.3..1, process.springback_angle 0.2..0.6"
