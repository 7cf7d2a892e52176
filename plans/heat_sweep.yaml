# yaml-language-server: $schema=../schema/plan.schema.json
# Heating time for a -45° bend at 3.0 s preheat: the source paper's Table 4.
# Run it with `planrun plans/heat_sweep.yaml`; `planrun show` prints the cycles.
version: 1
name: heat_sweep
description: Heating time for a -45° bend at 3.0 s preheat (paper, Table 4)
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
fixed: {preheat_s: 3.0}
design:
  sweep: {heating_s: {from: 0.0, to: 2.5, step: 0.5}}
  replicates: 2
  order: {randomise: true, seed: 7}
on_fault: abort
choose:
  parameter: heating_s
  # cost = 1.0 per degree of |expected deviation| + 0.5 per second of
  # preheat + heating
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
  write: params/TC960.yaml
  # Learned by planrun simulate over drawn cells (docs/benchmarks.md#calibration-of-the-stated-uncertainties)
  calibration:
    interval_scale: 1.23
    source: "planrun simulate, 1000 cells, seed 1, drawing process.e50_s 2.3..3.3, process.springback_sat 0.02..0.08, process.scatter_deg 0.3..1, process.springback_angle 0.2..0.6"
