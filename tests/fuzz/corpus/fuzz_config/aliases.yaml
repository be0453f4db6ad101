x: &x {stage: generator, plugin: gen}
nodes:
  a: *x
  b: *x
  m: {stage: matcher, plugin: match, inputs: {source: a, target: b}}
