# yaml-language-server: $schema=../schema/plan.schema.json
# Combined variation of preheating and heating time for two target angles:
# the source paper's Table 5 (3 preheat × 4 heating × 2 targets).
version: 1
name: factorial
description: Preheat × heating for β = -30° and -45° (paper, Table 5)
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
design:
  factorial:
    preheat_s: {values: [1.0, 2.0, 3.0]}
    heating_s: {values: [0.0, 1.0, 2.0, 3.0]}
    beta_deg: {values: [-30, -45]}
  replicates: 1
  order: {randomise: true, seed: 11}
on_fault: abort
choose:
  parameter: heating_s
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
