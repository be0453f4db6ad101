# The straight-line baseline on the shipped example (bull, front leg bent at the knee; identical
# connectivity, so the ground-truth matches are the identity):
#   mesh_file ×2 → correspondence_file (identity) → linear_interpolation → ply_sequence
# Run: twosq run configs/graphs/baseline.yaml --out runs/baseline
run:
  seed: 0
  threads: 0          # all cores
nodes:
  source:
    stage: generator
    plugin: mesh_file
    params:
      path: ../../examples/data/bull_s0.off   # relative to this file
  target:
    stage: generator
    plugin: mesh_file
    params:
      path: ../../examples/data/bull_s1.off
  match:
    stage: matcher
    plugin: correspondence_file
    inputs: {source: source, target: target}
    params:
      mode: identity
  deform:
    stage: deformer
    plugin: linear_interpolation
    inputs: {source: source, target: target, correspondences: match}
  export:
    stage: exporter
    plugin: ply_sequence
    inputs: {deformation: deform}
    params:
      frames: 10
