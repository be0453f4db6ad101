# The paper's pipeline (twosquared.yaml: shot → functional_map → velocity_mlp) scored against ground truth:
#   inbetween   Chamfer and Hausdorff distance of the frames at the ground truth's times (any meshes)
#   vertices    vertex error at those times (ground truth with the source's vertices)
#   area        SAσ: the surface area's standard deviation over 11 frames / its mean
#   matching    the matcher's mean geodesic error / √area against true vertex pairs (.vts), accuracy curve
# The grids in configs/grids/ start from this graph and bind each dataset case's files into it; on its own it
# scores the bull example (identity ground truth, the true midpoint at t = 0.5).
# Run: twosq run configs/graphs/evaluate.yaml --out runs/evaluate
base: twosquared.yaml
nodes:
  inbetween:
    stage: metric
    plugin: chamfer
    inputs: {deformation: deform}
    params:
      ground_truth: [../../examples/data/bull_mid.off, ../../examples/data/bull_s1.off]
      times: [0.5, 1.0]
  vertices:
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
  matching:
    stage: metric
    plugin: correspondence_error
    inputs: {correspondences: match, source: source, target: target}
    params:
      source_truth: ../../examples/data/bull.vts
      target_truth: ../../examples/data/bull.vts
