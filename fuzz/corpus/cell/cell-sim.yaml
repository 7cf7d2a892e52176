# yaml-language-server: $schema=../schema/cell.schema.json
# planrun cell file: the cell simulator (`planrun cell-sim`) as a remote cell.
# Start the simulator in one terminal:
#
#   planrun cell-sim --seed 5
#
# (it serves KukaVarProxy on 127.0.0.1:7000, socketcand on 127.0.0.1:29536
# with bus can0, and the sim camera on 127.0.0.1:7010), then run any plan
# against it through the real cell's drivers:
#
#   planrun plans/heat_sweep.yaml --cell cells/cell-sim.yaml --seed 5
#
# The cycles equal those of `planrun plans/heat_sweep.yaml --seed 5` on the
# in-process simulated cell. Limits and timing are those of cells/sim.yaml
# (the defaults); the remote cell uses them for its plan checks and its
# deadlines, the simulator for its process.
version: 1
name: cell-sim
kind: remote

remote:
  robot:
    address: "127.0.0.1:7000"
    # The simulator publishes its simulated clock here, so that the cycle
    # records' times are the simulated cell's.
    clock_var: PR_CLOCK
  can:
    socketcand: "127.0.0.1:29536"
    bus: can0
  camera:
    # The sim camera endpoint: the simulated cell's measurement of the
    # specimen. The stereo camera replaces it on the real cell.
    sim: "127.0.0.1:7010"
