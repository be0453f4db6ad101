# The paper's loss ablation (its Table 2: full, w/o L_o, w/o L_n, w/o L_s) with the full model on Fourier features of
# the position (beyond the paper), ceres_arap and straight lines as further rows, on Sumner's cat poses and the camel
# gallop, each from shot → functional_map correspondences (shared by all rows through the node cache). The camel's
# ground truth is the frame between the two and the target; the cat pose has only the target, so its inbetween and
# vertex figures are the end frame's.
# Run: twosq grid configs/grids/ablation_losses.yaml --jobs 2      (results in runs/ablation_losses/results.md)
base: ../graphs/evaluate.yaml
dataset: ../datasets/shared_data.yaml
cases: [cat-pose-01, camel-01-03]
bind:
  source: nodes.source.params.path
  target: nodes.target.params.path
  truth: nodes.inbetween.params.ground_truth
  truth_times: nodes.inbetween.params.times
  vertex_truth: nodes.vertices.params.ground_truth
  vertex_truth_times: nodes.vertices.params.times
  source_vts: nodes.matching.params.source_truth
  target_vts: nodes.matching.params.target_truth
  target_sym_vts: nodes.matching.params.target_symmetric_truth
zip:
  - label: [full, w/o L_o, w/o L_n, w/o L_s, full + 3 Fourier bands, ceres_arap, linear_interpolation]
    name: deformer
    nodes.deform.plugin: [velocity_mlp, velocity_mlp, velocity_mlp, velocity_mlp, velocity_mlp, ceres_arap,
                          linear_interpolation]
    nodes.deform.params:
      - {preset: cpu}
      - {preset: cpu, chamfer_weight: 0}
      - {preset: cpu, normal_weight: 0}
      - {preset: cpu, stretching_weight: 0}
      - {preset: cpu, frequencies: 3}   # beyond the paper: Fourier features of the position
      - {}
      - {}
report: [inbetween.chamfer, vertices.vertex_error, area.area_deviation]
