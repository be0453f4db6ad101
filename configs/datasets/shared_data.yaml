# Evaluation cases from the shared research data (TOSCA, FAUST, Sumner's poses, the camel gallop): set TWOSQ_DATA
# to the folder that holds it (see its README for provenance and terms: the data is read from there, never copied
# into the repository). Paths are relative to `root`. A case lists only the ground truth it has; a grid drops the metrics whose ground truth a case lacks.
#   truth, truth_times              meshes at times t (any connectivity): Chamfer / Hausdorff (inbetween)
#   vertex_truth, vertex_truth_times  meshes with the source's vertices: vertex error (vertices)
#   source_vts, target_vts, target_sym_vts  true vertex pairs (one-based, row k of each is one pair) and the
#                                   target's mirrored ids: geodesic matching error and flip share (matching)
root: ${TWOSQ_DATA}
cases:
  # Sumner & Popović's cat: the reference pose to a pose, identical connectivity (identity ground truth).
  - id: cat-pose-01
    source: sumner_cat_lion_poses/cat-poses/cat-reference.obj
    target: sumner_cat_lion_poses/cat-poses/cat-01.obj
    truth: [sumner_cat_lion_poses/cat-poses/cat-01.obj]
    truth_times: [1.0]
    vertex_truth: [sumner_cat_lion_poses/cat-poses/cat-01.obj]
    vertex_truth_times: [1.0]
  - id: cat-pose-02
    source: sumner_cat_lion_poses/cat-poses/cat-reference.obj
    target: sumner_cat_lion_poses/cat-poses/cat-02.obj
    truth: [sumner_cat_lion_poses/cat-poses/cat-02.obj]
    truth_times: [1.0]
    vertex_truth: [sumner_cat_lion_poses/cat-poses/cat-02.obj]
    vertex_truth_times: [1.0]
  # The camel gallop: frame i to frame i + 2, each frame remeshed on its own; frame i + 1 is the in-between.
  - id: camel-01-03
    source: camel_gallop/camel-gallop-01.off
    target: camel_gallop/camel-gallop-03.off
    truth: [camel_gallop/camel-gallop-02.off, camel_gallop/camel-gallop-03.off]
    truth_times: [0.5, 1.0]
  - id: camel-04-06
    source: camel_gallop/camel-gallop-04.off
    target: camel_gallop/camel-gallop-06.off
    truth: [camel_gallop/camel-gallop-05.off, camel_gallop/camel-gallop-06.off]
    truth_times: [0.5, 1.0]
  # TOSCA (remeshed to ~5k vertices, independently per shape): true pairs from the .vts files.
  - id: tosca-cat0-cat1
    source: TOSCA_r5k_isometric/cat0.off
    target: TOSCA_r5k_isometric/cat1.off
    source_vts: TOSCA_r5k_isometric/corres/cat0.vts
    target_vts: TOSCA_r5k_isometric/corres/cat1.vts
    target_sym_vts: TOSCA_r5k_isometric/corres/cat1.sym.vts
    truth: [TOSCA_r5k_isometric/cat1.off]
    truth_times: [1.0]
  - id: tosca-wolf0-wolf2
    source: TOSCA_r5k_isometric/wolf0.off
    target: TOSCA_r5k_isometric/wolf2.off
    source_vts: TOSCA_r5k_isometric/corres/wolf0.vts
    target_vts: TOSCA_r5k_isometric/corres/wolf2.vts
    target_sym_vts: TOSCA_r5k_isometric/corres/wolf2.sym.vts
    truth: [TOSCA_r5k_isometric/wolf2.off]
    truth_times: [1.0]
