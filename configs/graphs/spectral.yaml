# The paper's matching stage with intrinsic descriptors on the shipped example (bull, front leg bent):
#   mesh_file ×2 → wks ×2 → functional_map (WKS functional map, smooth discrete refinement, closed-loop
#   check, confidence) → ceres_arap → ply_sequence
# Other features drop in by changing the descriptors' `plugin:`; the paper's own initialisation (cosine
# similarity of the features) is `--set nodes.match.params.initialization=similarity`.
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
  features0:
    stage: descriptor
    plugin: wks
    inputs: {mesh: source}
  features1:
    stage: descriptor
    plugin: wks
    inputs: {mesh: target}
  match:
    stage: matcher
    plugin: functional_map
    inputs: {source: source, target: target, source_features: features0, target_features: features1}
    params:
      initialization: functional_map   # WKS's nearest neighbours alone are too ambiguous
      refinement: smooth_discrete       # zoomout_rhm: spectral size 10 → 60 by 5, 5 inner iterations
      closed_loop_threshold: 0.05       # × √area of the source
  deform:
    stage: deformer
    plugin: ceres_arap
    inputs: {source: source, target: target, correspondences: match}
  export:
    stage: exporter
    plugin: ply_sequence
    inputs: {deformation: deform}
    params:
      frames: 10
