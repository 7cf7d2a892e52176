# yaml-language-server: $schema=../schema/plan.schema.json
# The heating time for a -45° bend at 3.0 s preheat, as heat_sweep.yaml, but
# each specimen is placed where it most sharpens the decision: a pilot of 4
# over the range, then the fitted models say where to bend next.
# `planrun simulate plans/adaptive_heating.yaml --replicates 200` tells,
# before any tape is spent, how good its answer will be.
version: 1
name: adaptive_heating
description: Heating time for a -45° bend at 3.0 s preheat, adaptive (model-based)
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
fixed: {preheat_s: 3.0}
design:
  adaptive:
    heating_s: {from: 0.0, to: 2.5}
    strategy: model            # or `golden` (model-free)
    budget: 9                  # the most specimens
    stop: {resolution_s: 0.1, confidence: 0.9}
on_fault: {retries: 2, then: abort}
choose:
  parameter: heating_s
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
  write: params/TC960.yaml
  # Learned by planrun simulate over drawn cells (docs/benchmarks.md#calibration-of-the-stated-uncertainties)
  calibration:
    interval_scale: 1.45
    source: "planrun simulate, 1000 cells, seed 1, drawing process.e50_s 2.3..3.3, process.springback_sat 0.02..0.08, process.scatter_deg 0.3..1, process.springback_angle 0.2..0.6"
