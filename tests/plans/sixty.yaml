# A 60-cycle plan for the crash-and-resume test (tests/resume.rs).
version: 1
name: sixty
material: TC960
specimen: {length_mm: 120, l_mm: 60, beta_deg: -45}
fixed: {preheat_s: 3.0}
design:
  sweep: {heating_s: {from: 0.0, to: 2.5, step: 0.5}}
  replicates: 10
  order: {randomise: true, seed: 3}
choose:
  parameter: heating_s
  objective: {compromise: {per_deg: 1.0, per_s: 0.5}}
  bootstrap: 20
