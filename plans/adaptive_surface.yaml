# yaml-language-server: $schema=../schema/plan.schema.json
# Preheat and heating time together for -30° and -45° bends (the source
# paper's Table 5 asks the same of a 3 × 4 grid per target): after a pilot of
# 6 specimens per target, each specimen goes where the fitted dose surface
# is least sure of the compromise; the choice is made over both times.
version: 1
name: adaptive_surface
description: Preheat × heating for β = -30° and -45°, adaptive (model-based surface)
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0}
design:
  adaptive:
    preheat_s: {from: 1.0, to: 3.0}
    heating_s: {from: 0.0, to: 3.0}
    beta_deg: {values: [-30, -45]}
    strategy: model
    budget: 12                 # per target angle, as the paper's grid
    step_s: 0.1
on_fault: {retries: 2, then: abort}
choose:
  parameter: [preheat_s, heating_s]
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
