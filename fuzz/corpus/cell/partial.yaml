version: 1
name: t
kind: sim
process: {springback_angle: 0.6}
