# The paper's input: two images. Each keyframe is generated from its picture, then matched and deformed as in
# twosquared.yaml:
#   silhouette_inflation ×2 → shot ×2 → functional_map → velocity_mlp → ply_sequence
# silhouette_inflation needs no weights: it inflates the foreground's outline into a closed blob (the outline is
# the image's, the depth invented). With a Hunyuan3D-2-shaped model exported to ONNX (README: "Image-to-3D
# models"), the same graph runs it by one edit per keyframe:
#   plugin: onnx_image_to_3d   and   params: {image: ..., model: path/to/card.yaml}
# The images are the shipped bull pair rendered from one camera (scripts/make-example-images), alpha = the object.
run:
  seed: 0
  threads: 0
nodes:
  source:
    stage: generator
    plugin: silhouette_inflation
    params:
      image: ../../examples/data/bull_s0.png   # relative to this file
      face_budget: 6000
  target:
    stage: generator
    plugin: silhouette_inflation
    params:
      image: ../../examples/data/bull_s1.png
      face_budget: 6000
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
