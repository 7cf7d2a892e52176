# yaml-language-server: $schema=../schema/cell.schema.json
# planrun cell file: the simulated cell (digital twin).
# This is the embedded default (`cell: sim` in a plan); copy it and change any
# key to simulate another cell, then name the copy in a plan's `cell:` or with
# `--cell FILE`. The process model and every key's meaning are in
# docs/process-model.md; the defaults reproduce the source paper's
# heating-time example (no bend up to 2.0 s, about -32° at 3.0 s, then
# saturating near -43° for a -45° bend).
version: 1
name: sim
kind: sim

# What the cell can safely do; plans are refused before anything moves if they
# would go beyond these.
limits:
  max_lamp_on_s: 8.0            # preheat + heating of one bend, s
  beta_deg: {min: -90.0, max: 90.0}
  alpha_deg: {min: -45.0, max: 45.0}
  l_mm: {min: 20.0, max: 250.0}
  length_mm: {min: 40.0, max: 300.0}

# The tape the supply unit is loaded with (cross-section, mm): a CAD shape's
# width must match it (`planrun geometry from-cad`); exported preforms have it.
tape: {width_mm: 30.0, thickness_mm: 0.25}

# Wall-clock seconds per simulated second: 0 runs as fast as it can, 1 in
# real time (for demonstrations, and tests that must catch a run mid-cycle).
real_time: 0.0

# Durations of the cycle's motions: they advance the simulated clock.
timing:
  feed_speed_mm_s: 100.0
  clamp_s: 0.5
  grip_s: 1.0
  bend_speed_deg_s: 30.0        # a heating time longer than the motion stretches it
  release_s: 0.5
  measure_s: 1.5
  cut_s: 1.0
  return_s: 2.0

process:
  heating_weight: 0.8           # w: heat during the motion counts less than preheat
  e50_s: 2.75                   # dose at which half the line is molten (at the reference ambient)
  e_width_s: 0.18               # width of the melting transition
  e50_per_c: -0.04              # shift of E50 per °C of ambient above the reference
  ambient_ref_c: 20.0
  springback_sat: 0.044         # springback fraction when fully molten and well heated
  springback_cold: 0.16         # springback fraction at the melting threshold
  springback_decay_s: 0.6       # how fast springback falls with extra dose
  springback_angle: 0.3         # springback grows with the bend angle
  springback_neg_bias: 0.0      # extra springback for negative bends
  scatter_deg: 0.6              # process scatter of the achieved β (sd)
  alpha_scatter_deg: 0.2        # scatter of the achieved α (sd)
  feed_scatter_mm: 0.2          # scatter of the achieved l (sd)
  overheat_s: 7.0               # a dose above this marks the specimen overheated

environment:
  ambient_c: 20.0
  ambient_daily_c: 0.0          # amplitude of a daily sine peaking at 15:00 of the simulated clock
  ambient_walk_c_per_sqrt_h: 0.0
  start_hour: 8.0               # time of day at which the simulated clock starts

# Tape batches: from specimen `after_specimens` on, `e50_offset_s` is added to
# E50 (cumulative with earlier batches).
batches: []

measurement:
  mode: ideal                   # ideal: measured = achieved + noise; stereo: the specimen is
                                # rendered and measured by the stereo pipeline (noise keys unused)
  beta_noise_deg: 0.5
  alpha_noise_deg: 0.3
  l_noise_mm: 0.3
  grabs: 4                      # stereo: pairs rendered per specimen (own noise each) and averaged

# Deterministic fault injection, for testing how plans handle faults: the
# specimens (0-based, in run order) at which the robot faults during the bend,
# or the measurement fails.
faults:
  robot_at_specimens: []
  measurement_at_specimens: []
  robot_rate: 0.0               # chance of a robot fault per bend
  measurement_rate: 0.0         # chance of a measurement without result
  crash_after_cycles: null      # the process dies after this many pieces (a power cut)
