# A graph using hello_plugin's types next to built-in ones (run with TWOSQ_PLUGIN_PATH set, see CMakeLists.txt).
nodes:
  small:
    stage: generator
    plugin: hello_icosphere
    params: {subdivisions: 3, radius: 1.0}
  large:
    stage: generator
    plugin: hello_icosphere
    params: {subdivisions: 3, radius: 2.0}
  height:
    stage: descriptor
    plugin: hello_height
    inputs: {mesh: small}
    params: {axis: z}
  match:
    stage: matcher
    plugin: correspondence_file
    inputs: {source: small, target: large}
    params: {mode: identity}
  grow:
    stage: deformer
    plugin: linear_interpolation
    inputs: {source: small, target: large, correspondences: match}
  export:
    stage: exporter
    plugin: ply_sequence
    inputs: {deformation: grow}
    params: {frames: 3}
