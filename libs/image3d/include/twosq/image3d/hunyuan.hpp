// The two numerical parts of a Hunyuan3D-2-shaped image-to-3D model that run outside its networks: flow-matching
// sampling of the shape latents (Euler, classifier-free guidance) and coarse-to-fine decoding of the occupancy
// field on the query grid. Both take the networks as callables, so they are tested on analytic fields.
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "twosq/image3d/meshing.hpp"

namespace twosq::image3d {

/// Flow-matching sampling as Hunyuan3D-2's pipeline runs it: times τ_i = i/(N − 1), i = 0 … N − 1, then 1; noise
/// at τ = 0, data at τ = 1; x ← x + (τ_{i+1} − τ_i)·v(x, τ_i). The last of the N times is 1 already, so its step
/// has length 0 and is skipped (N − 1 velocity evaluations, the same result). With guidance scale s ≠ 1 each
/// step evaluates the conditional and the unconditional velocity, v = v_u + s·(v_c − v_u); s = 1 evaluates only
/// the conditional one.
struct FlowSampling {
  int steps = 50;
  double guidance_scale = 5.0;
};
/// velocity(x, τ, conditional) → v, same size as x.
using Velocity = std::function<std::vector<float>(const std::vector<float>& x, double tau, bool conditional)>;
/// Integrates from x0; `on_step(i, steps)` after each evaluation (progress), may be empty.
std::vector<float> sample_flow(std::vector<float> x0, const FlowSampling& sampling, const Velocity& velocity,
                               const std::function<void(int, int)>& on_step = {});
/// The number of velocity evaluations sample_flow makes.
int flow_evaluations(const FlowSampling& sampling);

/// The occupancy grid of Hunyuan3D-2's volume decoders: nodes linspace(−box, box, resolution + 1) per axis.
struct GridDecoding {
  int resolution = 384;
  double box = 1.01;
  double level = 0.0;         ///< iso-level on the logits (inside: logit > level)
  bool hierarchical = true;   ///< coarse-to-fine; false: every node decoded
  int min_resolution = 63;    ///< the coarsest level is the resolution halved while it stays even and >= this
  double band = 0.95;         ///< refine nodes with |logit − level| < band, besides the sign changes
  std::int64_t chunk = 8000;  ///< query points per decoder call
};
/// logits(points, n, out): the decoder on n points (xyz interleaved), writing n logits.
using Logits = std::function<void(const float* points, std::int64_t n, float* out)>;

/// The levels a decoding visits, coarsest first (e.g. 384 → 96, 192, 384; one level when not hierarchical).
std::vector<int> decoding_levels(const GridDecoding& decoding);
/// Bytes the decoding holds at most: the finest grid's floats, the previous level's, and one byte per node of
/// each for the refinement band.
double decoding_bytes(const GridDecoding& decoding);

struct DecodedGrid {
  Volume volume;                   ///< (resolution + 1)³ logits at the finest level
  std::int64_t queries = 0;        ///< decoder evaluations made
  std::int64_t dense_queries = 0;  ///< (resolution + 1)³
  std::vector<std::int64_t> queries_per_level;
};
/// Decodes the grid. Hierarchically: the coarsest level is decoded densely; at each finer level the nodes near
/// the level set of the previous one (a sign change against a 6-neighbour or |logit − level| < band, dilated by
/// one node except before the finest level, mapped to index × 2 and dilated by one node — two before the finest
/// level) are decoded, the others take the previous level's value, trilinearly interpolated (same sign, so no
/// surface appears or vanishes there).
DecodedGrid decode_grid(const GridDecoding& decoding, const Logits& logits,
                        const std::function<void(int, int)>& on_level = {});

}  // namespace twosq::image3d
