# yaml-language-server: $schema=../schema/plan.schema.json
# The nightly recalibration: bend a few control specimens with the current
# parameter-file and offset table; watch their mean error on an EWMA chart
# (limits from the earlier nights in runs/); only when it signals drift, run
# the heating search and then the offset table, which update the files.
# `planrun schedule plans/` runs it at 02:00 (UTC) every night.
version: 1
name: nightly
description: Nightly control of the production parameters; recalibrates on drift
schedule: "0 2 * * *"
cell: sim
material: TC960
specimen: {length_mm: 120, l_mm: 60, alpha_deg: 0}
design:
  control:
    beta_deg: [-45, -30]
    replicates: 6
    params: params/TC960.yaml
    offsets: params/TC960.offsets.yaml
    ewma: {lambda: 0.3, false_alarm_rate: 0.01}
    recalibrate: [plans/adaptive_heating.yaml, plans/offset_table_nightly.yaml]
on_fault: {retries: 2, then: abort}
