run: {seed: 3, threads: 2}
nodes:
  a: {stage: generator, plugin: gen, params: {count: 5, mode: slow, range: [0.2, 0.9], file: x.off}}
  b: {stage: generator, plugin: gen}
  fa: {stage: descriptor, plugin: desc, inputs: {mesh: a}}
  fb: {stage: descriptor, plugin: desc, inputs: {mesh: b}}
  m: {stage: matcher, plugin: match, inputs: {source: a, target: b, source_features: fa, target_features: fb}, params: {flag: true, threshold: 0.1}}
  d: {stage: deformer, plugin: deform, inputs: {source: a, target: b, correspondences: m}}
  e: {stage: exporter, plugin: export, inputs: {deformation: d, mesh: a}, params: {big: -9223372036854775808, seed: 7, label: hello, ratio: 0.25}}
