version: 1
name: f
kind: sim
faults: {robot_rate: 0.05, measurement_rate: 0.05}
real_time: 0.001
