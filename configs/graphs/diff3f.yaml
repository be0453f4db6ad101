# The paper's pipeline with Diff3F-style features on the shipped example (bull, front leg bent at the knee):
#   mesh_file ×2 → diff3f_onnx ×2 (multi-view Embree renders through a pretrained 2D network, unprojected) →
#   functional_map (similarity initialisation, smooth discrete refinement, closed-loop check, confidence) →
#   velocity_mlp (six losses, Euler) → ply_sequence
# The network is ISNet (AGPL-3.0): fetch it first with `bash scripts/install-deps --models`. Any other network
# runs by pointing `model` at its model card (configs/models/README.md). Diff3F's own views are 10 × 10 at
# 512² (about 40 s per mesh on 2 cores, 25 network calls); 4 × 4 here takes about 10 s per mesh
# (--set nodes.features0.params.elevations=10 … for Diff3F's).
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
    plugin: diff3f_onnx
    inputs: {mesh: source}
    params: &views
      model: ../models/isnet_medium.yaml
      elevations: 4
      azimuths: 4
  features1:
    stage: descriptor
    plugin: diff3f_onnx
    inputs: {mesh: target}
    params: *views
  match:
    stage: matcher
    plugin: functional_map
    inputs: {source: source, target: target, source_features: features0, target_features: features1}
    params:
      closed_loop_threshold: 0.05   # × √area of the source
  deform:
    stage: deformer
    plugin: velocity_mlp
    inputs: {source: source, target: target, correspondences: match}
    params:
      preset: cpu
  export:
    stage: exporter
    plugin: ply_sequence
    inputs: {deformation: deform}
    params:
      frames: 10
