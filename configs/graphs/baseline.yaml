# The straight-line baseline on the shipped example (bull, front leg bent at the knee; identical
# connectivity, so the ground-truth matches are the identity):
#   mesh_file ×2 → correspondence_file (identity) → linear_interpolation → ply_sequence, and two metrics
#   (vertex error against the true midpoint and S1, area deviation over 11 frames) in metrics.json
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
  # Figures against the ground truth into metrics.json: the true midpoint (the same skinning at half the angle).
  truth:
    stage: metric
    plugin: vertex_error
    inputs: {deformation: deform}
    params:
      ground_truth: [../../examples/data/bull_mid.off, ../../examples/data/bull_s1.off]
      times: [0.5, 1.0]
  area:
    stage: metric
    plugin: area_deviation
    inputs: {deformation: deform}
    params:
      frames: 11
