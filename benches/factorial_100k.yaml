# yaml-language-server: $schema=../schema/plan.schema.json
# The interpreter benchmark's plan: a 100,000-cycle full factorial
# (10 preheat × 10 heating × 10 target angles × 100 replicates) on the
# simulated cell with ideal measurement. `cargo bench --bench cycles` runs it.
version: 1
name: factorial_100k
description: Interpreter overhead benchmark (100,000 cycles)
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0, beta_deg: -45}
design:
  factorial:
    preheat_s: {from: 1.0, to: 5.5, step: 0.5}
    heating_s: {from: 0.0, to: 2.25, step: 0.25}
    beta_deg: {from: -70, to: -25, step: 5}
  replicates: 100
  order: {randomise: true, seed: 1}
on_fault: continue
