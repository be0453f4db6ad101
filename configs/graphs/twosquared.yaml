# The paper's pipeline on the shipped example (bull, front leg bent at the knee):
#   mesh_file ×2 → shot ×2 → functional_map (similarity initialisation, smooth discrete refinement,
#   closed-loop check, confidence) → velocity_mlp (six losses, Euler) → ply_sequence
# velocity_mlp's `preset: cpu` (4×64, L_v 0.5, L_d 0) is sized for a CPU (times: README); `preset: paper` is the paper's
# 8×256 with 4Deform's weights (L_v 20, L_d 30).
# Ablations are weight edits, e.g. --set nodes.deform.params.stretching_weight=0 (no L_s).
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
    plugin: shot
    inputs: {mesh: source}
  features1:
    stage: descriptor
    plugin: shot
    inputs: {mesh: target}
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
  # The same sequence as one glTF animation (morph targets, 24 frames per second): plays in Blender and three.js.
  animation:
    stage: exporter
    plugin: gltf
    inputs: {deformation: deform}
    params:
      frames: 30
