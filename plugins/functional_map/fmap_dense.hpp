// The functional_map matcher's dense-mesh path: a dense mesh is matched through a simplified copy whose vertices are
// some of its own (twosq::simplify), and the maps between the copies are carried back to every dense vertex.
#pragma once
#include <vector>

#include "fmap_solvers.hpp"
#include "twosq/simplify/simplify.hpp"
#include "twosq/types.hpp"

namespace twosq::fmap {

/// A dense point map from shape 1 to shape 2 out of the map p12 between their simplified copies (copy ids both
/// ways; original2: copy-2 id → dense-2 id). Dense vertex i sits at weights w on copy-1 corners (a, b, c)
/// (embedding1); where their images p12[a], p12[b], p12[c] lie close together on copy 2 (no two farther apart than
/// twice the longer of the corner triangle's longest edge, scaled by √(area2 / area1), and copy 2's longest edge at
/// the main image), i goes to the dense-2 vertex nearest the blend Σ w·(image position), found by descent over
/// dense 2's edges from the image of i's heaviest corner; where the images are apart (the map is discontinuous
/// there, between limbs or at a seam), i goes to its heaviest corner's image. Unreached vertices (owner −1) get −1.
Map lift_map(const Mesh& copy1, const simplify::Embedding& embedding1, const Mesh& dense2, const Mesh& copy2,
             const std::vector<int>& original2, const std::vector<std::vector<int>>& neighbours2, const Map& p12,
             int threads);

}  // namespace twosq::fmap
