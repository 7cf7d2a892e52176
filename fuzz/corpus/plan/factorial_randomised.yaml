version: 1
name: factorial_randomised
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 10, beta_deg: -45}
design:
  factorial:
    preheat_s: {values: [1.0, 2.0]}
    heating_s: {from: 0.0, to: 0.3, step: 0.1}
    beta_deg: {values: [-30, -45]}
  replicates: 2
  order: {randomise: true, seed: 42}
