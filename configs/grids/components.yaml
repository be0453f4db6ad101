# Components against each other: descriptor × matcher × deformer (8 cells) on a TOSCA pair (true pairs from
# .vts files) and the camel gallop (the in-between frame). Cells that share a descriptor and a matcher compute
# them once (the node cache): 8 cells × 2 cases run 8 descriptor and 8 matcher nodes instead of 32 and 16.
# Run: twosq grid configs/grids/components.yaml --jobs 2      (results in runs/components/results.md)
base: ../graphs/evaluate.yaml
dataset: ../datasets/shared_data.yaml
cases: [tosca-cat0-cat1, camel-01-03]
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
  - label: [shot, fpfh]
    name: descriptor
    nodes.features0.plugin: [shot, fpfh]
    nodes.features1.plugin: [shot, fpfh]
  - label: [nearest_neighbour, functional_map]
    name: matcher
    nodes.match.plugin: [nearest_neighbour, functional_map]
    nodes.match.params: [{}, {closed_loop_threshold: 0.05}]
  - label: [linear_interpolation, ceres_arap]
    name: deformer
    nodes.deform.plugin: [linear_interpolation, ceres_arap]
    nodes.deform.params: [{}, {}]    # not velocity_mlp's preset
report: [matching.mean_error, matching.flip_share, inbetween.chamfer, area.area_deviation]
