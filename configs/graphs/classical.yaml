# The classical pipeline on the shipped example (bull, front leg bent at the knee):
#   mesh_file ×2 → fpfh ×2 → nearest_neighbour (closed-loop check) → ceres_arap → ply_sequence
# Swap a stage by editing `plugin:` (e.g. shot for fpfh), or from the command line:
#   twosq run configs/graphs/classical.yaml --set nodes.features0.plugin=shot --set nodes.features1.plugin=shot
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
    plugin: fpfh
    inputs: {mesh: source}
  features1:
    stage: descriptor
    plugin: fpfh
    inputs: {mesh: target}
  match:
    stage: matcher
    plugin: nearest_neighbour
    inputs: {source: source, target: target, source_features: features0, target_features: features1}
    params:
      metric: cosine
      closed_loop_threshold: 0.02    # × √area of the source (closed_loop_unit), loop measured along edges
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
  # The same sequence as one glTF animation (morph targets, 24 frames per second): plays in Blender and three.js.
  animation:
    stage: exporter
    plugin: gltf
    inputs: {deformation: deform}
    params:
      frames: 30
  # Pictures of the sequence (Embree): preview_0000.png …, contact_sheet.png (front, side, above) and
  # correspondences.png (the matches as matching colours on source and target).
  pictures:
    stage: exporter
    plugin: preview
    inputs: {deformation: deform}
    params:
      frames: 6
      size: 256
