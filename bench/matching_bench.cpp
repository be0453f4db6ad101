// Shape-matching accuracy and speed on TOSCA and FAUST (remeshed, ~5k vertices, BCICP's sets).
//
//   twosq_bench_matching [DATA_DIR] [--pairs N] [--quick] [--symmetric] [--methods a,b,...] [--threads T]
//   twosq_bench_matching --faust [--pairs N] [--methods a,b,...]
//   twosq_bench_matching --scaling [--sizes 0,20000,80000,100000] [--pair cat0,cat1] [--rows 500] [--plot FILE.png]
//
// DATA_DIR defaults to $TWOSQ_DATA/TOSCA_r5k_isometric. A folder with `pairs.txt` (and
// no `test_pairs.txt`), such as FAUST_r5k_subjects0-4 (--faust names it), is a listed set: every pair of the
// file in its order (the first N with --pairs), always against the mirrored truth too, summarised per group
// (FAUST: same subject / across subjects, subject = registration id / 10) with the pairs above 0.05. A map X←Y (for
// each vertex of Y a vertex of X) is the matcher run with source = Y, target = X: a pair (y, x) means T(y) = x. Its
// error, as in the functional-map literature, is, for each ground-truth row k (corres/<shape>.vts, one-based ids; row k
// of two shapes of one class correspond),
//     e_k = geodesic_X(T(vts_Y[k]), vts_X[k]) / sqrt(area(X)),
// reported as the mean over k and the fraction of rows with e_k ≤ t, t = 0, 0.025, …, 0.25. Geodesics are
// CGAL's heat method on the intrinsic Delaunay triangulation (checked once against CGAL's exact
// Surface_mesh_shortest_path), one heat solve per distinct vts_X vertex, kept in memory while the pairs
// with that X run. A matcher that returns fewer than every source vertex is evaluated on the rows whose
// vts_Y vertex it maps; that coverage is printed next to the error.
//
// Rows (--methods picks by id): descriptors through twosq::testing::create<Descriptor>, matchers through
// create<Matcher>, all with their default parameters except those shown. A row whose plugin type is not
// registered (or rejects its parameters) is skipped with a note. --self-check (not in --help) runs the
// evaluation on ground-truth maps, which must score error 0 and curve 1.
//
// Work: a functional_map row reports the floating-point work of its steps (metrics *_flop, 2 per multiply-add; see
// fmap::RefinementReport), printed next to each step's time as GFLOP/s and as a share of the sgemm peak measured at
// start (twosq::multiply, 2048×352 · 352×2048, the float GEMM the searches use, best of 5).
// --scaling: the whole match (shot on both meshes + the matcher) of one pair (cat0←cat1 unless --pair) at the --sizes
// (vertex counts; 0: as given): both meshes refined by midpoint subdivision (each triangle into four at its edge
// midpoints) while that stays within the size, then by splitting their longest edges (OpenMesh's LongestEdgeT) up to
// it. Both keep every original vertex and its id, and the surface, so the ground truth and the areas hold. The error is
// taken on --rows evenly spaced ground-truth rows (the same rows at every size; geodesics on the refined X). Printed:
// each step's time, the peak memory, the error, and the exponent of time ∝ n^p fitted over the sizes from 20k up;
// --plot writes the log-log plot (gnuplot). Meshes above simplify_above (shot's and functional_map's parameter) are
// described and matched through simplified copies; --descriptor-params "simplify_above: 0" --fmap-params
// "simplify_above: 0" measure the meshes themselves.
#include <unistd.h>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Subdivider/Uniform/LongestEdgeT.hh>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench_common.hpp"
#include "matching_bench_cgal.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"
#if TWOSQ_WITH_ONNX
#include "twosq/onnx/onnx.hpp"
#endif
#include "twosq/spatial/dense.hpp"
#include "twosq/testing/harness.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::create;

namespace {

constexpr int kCurvePoints = 11;  // t = 0, 0.025, …, 0.25
double curve_threshold(int i) { return 0.025 * i; }

// ---------------------------------------------------------------------------------------------- the data

struct Shape {
  std::string name;
  Mesh mesh;
  std::vector<int> vts;      ///< zero-based vertex id per ground-truth row
  std::vector<int> sym_vts;  ///< the left/right mirrored ground truth (<shape>.sym.vts), or empty
  double sqrt_area = 1;
};

std::vector<int> read_vts(const fs::path& file, Index num_vertices) {
  std::ifstream in(file);
  if (!in) throw InputError("cannot read " + file.string());
  std::vector<int> out;
  long long id;
  while (in >> id) {
    if (id < 1 || id > num_vertices)
      throw InputError(file.string() + ": vertex id " + std::to_string(id) + " outside [1, " +
                       std::to_string(num_vertices) + "]");
    out.push_back(int(id - 1));
  }
  if (out.empty()) throw InputError(file.string() + ": no vertex ids");
  return out;
}

Shape load_shape(const fs::path& dir, const std::string& name) {
  Shape s;
  s.name = name;
  s.mesh = read_mesh(dir / (name + ".off"));
  s.mesh.name = name + ".off";
  s.sqrt_area = std::sqrt(surface_area(s.mesh));
  s.vts = read_vts(dir / "corres" / (name + ".vts"), s.mesh.num_vertices());
  const fs::path sym = dir / "corres" / (name + ".sym.vts");
  if (fs::exists(sym)) {
    s.sym_vts = read_vts(sym, s.mesh.num_vertices());
    if (s.sym_vts.size() != s.vts.size()) throw InputError(sym.string() + ": not as many rows as " + name + ".vts");
  }
  return s;
}

/// The mesh with its longest edges split at their midpoints (OpenMesh's LongestEdgeT) until it has about
/// `vertices` vertices: the split length is bisected. Every original vertex keeps its id and position.
Mesh refined(const Mesh& mesh, Index vertices) {
  using OM = OpenMesh::TriMesh_ArrayKernelT<>;
  auto split = [&](double length) {
    OM om;
    std::vector<OM::VertexHandle> handles;
    for (Index i = 0; i < mesh.num_vertices(); ++i)
      handles.push_back(
          om.add_vertex(OM::Point(float(mesh.vertices(i, 0)), float(mesh.vertices(i, 1)), float(mesh.vertices(i, 2)))));
    for (Index f = 0; f < mesh.num_triangles(); ++f)
      om.add_face(handles[std::size_t(mesh.triangles(f, 0))], handles[std::size_t(mesh.triangles(f, 1))],
                  handles[std::size_t(mesh.triangles(f, 2))]);
    OpenMesh::Subdivider::Uniform::LongestEdgeT<OM, double> subdivider;
    subdivider.attach(om);
    subdivider.set_max_edge_length(length);
    subdivider(1);
    subdivider.detach();
    Mesh out;
    out.name = mesh.name;
    out.vertices.resize(Index(om.n_vertices()), 3);
    for (const auto v : om.vertices()) {
      const Index i = v.idx();
      // The originals exactly (OpenMesh's points are float); the new midpoints from its float points.
      if (i < mesh.num_vertices())
        out.vertices.row(i) = mesh.vertices.row(i);
      else
        out.vertices.row(i) << om.point(v)[0], om.point(v)[1], om.point(v)[2];
    }
    out.triangles.resize(Index(om.n_faces()), 3);
    for (const auto f : om.faces()) {
      int c = 0;
      for (const auto v : om.fv_range(f)) out.triangles(f.idx(), c++) = v.idx();
    }
    return out;
  };
  double mean = 0;
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    for (int a = 0; a < 3; ++a)
      mean += (mesh.vertices.row(mesh.triangles(f, a)) - mesh.vertices.row(mesh.triangles(f, (a + 1) % 3))).norm();
  mean /= 3.0 * double(mesh.num_triangles());
  double lo = 0.2 * mean, hi = 2 * mean;  // more vertices at lo than wanted, fewer at hi
  Mesh best = mesh;
  for (int it = 0; it < 14; ++it) {
    const double mid = 0.5 * (lo + hi);
    Mesh m = split(mid);
    if (std::abs(m.num_vertices() - vertices) < std::abs(best.num_vertices() - vertices)) best = m;
    (m.num_vertices() > vertices ? lo : hi) = mid;
  }
  return best;
}

struct PairSpec {
  std::string x, y;  ///< evaluate the map X←Y (matcher source Y, target X)
  std::string label() const { return x + "<-" + y; }
};

std::vector<PairSpec> read_test_pairs(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError("cannot read " + file.string());
  std::vector<PairSpec> out;
  std::string a, b, line;
  while (std::getline(in, line)) {
    std::istringstream row(line);
    if (row >> a >> b) out.push_back({a, b});
  }
  return out;
}

// The pair-selection rule (printed by main).
const char* const kSelectionRule =
    "X candidates are the shape <class>0 of each class, in the order cat0, centaur0, dog0, horse0, then (only\n"
    "  while fewer than N pairs are available) wolf0, david0, michael0, victoria0; the pairs are the lines of\n"
    "  test_pairs.txt whose first shape is an X in use (X = first shape, Y = second), taken round-robin over\n"
    "  the X shapes (file order within each), the first N of them.";

std::vector<PairSpec> select_pairs(const std::vector<PairSpec>& listed, std::size_t n,
                                   const std::vector<std::string>& xs = {}) {
  const std::vector<std::string> order =
      xs.empty()
          ? std::vector<std::string>{"cat0", "centaur0", "dog0", "horse0", "wolf0", "david0", "michael0", "victoria0"}
          : xs;
  std::map<std::string, std::vector<PairSpec>> by_x;
  for (const auto& p : listed) by_x[p.x].push_back(p);
  std::vector<std::string> used;
  std::size_t available = 0;
  for (const auto& x : order) {
    if (xs.empty() && used.size() >= 4 && available >= n) break;
    used.push_back(x);
    available += by_x[x].size();
  }
  std::vector<PairSpec> out;
  for (std::size_t round = 0; out.size() < n; ++round) {
    bool any = false;
    for (const auto& x : used)
      if (round < by_x[x].size() && out.size() < n) {
        out.push_back(by_x[x][round]);
        any = true;
      }
    if (!any) break;
  }
  return out;
}

// ------------------------------------------------------------------------------------ ground truth, error

/// Heat-method distances on X from every distinct vts_X vertex.
struct XGeodesics {
  bench::HeatGeodesicRows heat;
  std::vector<int> row_of;  ///< per vertex of X: its row in `heat`, or −1
  double distance(int from, int to) const { return heat.distance(std::size_t(row_of[std::size_t(from)]), to); }
};

XGeodesics geodesics_for(const Shape& x, int threads, bool symmetric) {
  XGeodesics g;
  std::set<int> unique(x.vts.begin(), x.vts.end());
  if (symmetric) {
    if (x.sym_vts.empty()) throw InputError("--symmetric: " + x.name + " has no .sym.vts");
    unique.insert(x.sym_vts.begin(), x.sym_vts.end());
  }
  const std::vector<int> sources(unique.begin(), unique.end());
  g.heat = bench::heat_geodesic_rows(x.mesh, sources, threads, true);
  g.row_of.assign(std::size_t(x.mesh.num_vertices()), -1);
  for (std::size_t r = 0; r < sources.size(); ++r) g.row_of[std::size_t(sources[r])] = int(r);
  return g;
}

struct Accuracy {
  double mean_error = NAN;
  std::array<double, kCurvePoints> curve{};
  double coverage = 0;  ///< fraction of ground-truth rows the map covers
};

/// The fraction of covered rows whose match is closer (geodesically) to the mirrored ground truth than to the
/// true one: a left/right-swapped map scores near 1 on the swapped part.
double flipped_fraction(const std::vector<int>& predicted, const Shape& x, const XGeodesics& g) {
  std::size_t covered = 0, flipped = 0;
  for (std::size_t k = 0; k < x.vts.size(); ++k) {
    if (predicted[k] < 0) continue;
    ++covered;
    if (g.distance(x.sym_vts[k], predicted[k]) < g.distance(x.vts[k], predicted[k])) ++flipped;
  }
  return covered ? double(flipped) / double(covered) : 0.0;
}
/// A pair counts as flipped when more than this fraction of its rows are closer to the mirrored truth.
constexpr double kFlipRows = 0.2;

/// `predicted[k]`: the vertex of X the map gives for ground-truth row k (−1: not covered); `truth[k]`: the
/// right answer (x.vts, or x.sym_vts for the mirrored ground truth).
Accuracy accuracy(const std::vector<int>& predicted, const std::vector<int>& truth, const Shape& x,
                  const XGeodesics& g) {
  Accuracy a;
  std::size_t covered = 0;
  double sum = 0;
  std::array<std::size_t, kCurvePoints> below{};
  for (std::size_t k = 0; k < truth.size(); ++k) {
    if (predicted[k] < 0) continue;
    const double e = g.distance(truth[k], predicted[k]) / x.sqrt_area;
    ++covered;
    sum += e;
    for (int i = 0; i < kCurvePoints; ++i)
      if (e <= curve_threshold(i)) ++below[std::size_t(i)];
  }
  a.coverage = double(covered) / double(truth.size());
  if (covered) {
    a.mean_error = sum / double(covered);
    for (int i = 0; i < kCurvePoints; ++i) a.curve[std::size_t(i)] = double(below[std::size_t(i)]) / double(covered);
  }
  return a;
}

/// T(y) for every source vertex y (−1 where the matcher gave none; the most confident pair where several).
std::vector<int> vertex_map(const Correspondences& c, Index num_source) {
  std::vector<int> map(std::size_t(num_source), -1);
  std::vector<float> best(std::size_t(num_source), -1.0f);
  for (Index k = 0; k < c.size(); ++k) {
    const auto y = std::size_t(c.source[k]);
    if (c.confidence[k] > best[y]) {
      best[y] = c.confidence[k];
      map[y] = c.target[k];
    }
  }
  return map;
}

std::vector<int> predicted_rows(const std::vector<int>& map, const Shape& y, std::size_t rows) {
  std::vector<int> out(rows, -1);
  for (std::size_t k = 0; k < rows && k < y.vts.size(); ++k) out[k] = map[std::size_t(y.vts[k])];
  return out;
}

// ------------------------------------------------------------------------------------------- the methods

struct Method {
  std::string id, descriptor, matcher;
  std::string params;              ///< YAML map entries (no braces) besides the dense switch
  std::vector<std::string> dense;  ///< ways to ask for the dense map, tried in order ("" = none)
  std::string note;
  bool by_default = true;
};

// The dense map: functional_map with closed_loop_check: false. nearest_neighbour's δ is in bounding-box diagonals and a
// loop is never longer than one, so δ = 10 keeps every vertex.
const std::vector<Method>& all_methods() {
  const std::vector<std::string> fmap_dense = {"closed_loop_check: false"};
  static const std::vector<Method> m = {
      {"wks_fmap", "wks", "functional_map", "initialization: functional_map, refinement: none", fmap_dense, ""},
      {"wks_zoomout", "wks", "functional_map",
       "initialization: functional_map, refinement: zoomout, spectral_start: 36, spectral_end: 50, spectral_step: 1, "
       "inner_iterations: 1",
       fmap_dense, "pyFM's ZoomOut: functional map at 35, then 36 … 50 one by one"},
      {"wks_default", "wks", "functional_map", "", fmap_dense, "default recipe (similarity init + smooth_discrete)"},
      {"wks_fmap_smooth", "wks", "functional_map", "initialization: functional_map, refinement: smooth_discrete",
       fmap_dense, "WKS functional map + the zoomout_rhm recipe"},
      {"wks_fmap_smooth_exact", "wks", "functional_map",
       "initialization: functional_map, refinement: smooth_discrete, search: exact, local_search: false", fmap_dense,
       "as wks_fmap_smooth with every nearest-neighbour step exact (the reference's search)", false},
      {"wks_fmap_smooth_kd", "wks", "functional_map",
       "initialization: functional_map, refinement: smooth_discrete, local_search: false", fmap_dense,
       "as wks_fmap_smooth, global k-d tree search at every iteration", false},
      {"wks_fmap_smooth_exact_local", "wks", "functional_map",
       "initialization: functional_map, refinement: smooth_discrete, search: exact", fmap_dense,
       "as wks_fmap_smooth, exact global search at the first iteration of each size", false},
      {"fpfh_fmap", "fpfh", "functional_map", "", fmap_dense, "default recipe"},
      {"shot_fmap", "shot", "functional_map", "", fmap_dense, "default recipe"},
      {"shot_fmap_whole", "shot{simplify_above: 0}", "functional_map", "simplify_above: 0", fmap_dense,
       "default recipe on every vertex of a dense mesh (no simplified copies)", false},
      {"shot_nocheck", "shot", "functional_map", "orientation_check: false", fmap_dense,
       "default recipe without the orientation check", false},
      {"shot_mirrored", "shot", "functional_map",
       "orientation_check: true, orientation_check_threshold: 1e-6, orientation_check_keep: repaired", fmap_dense,
       "default recipe, the turned-over regions always re-seeded from the symmetries and kept", false},
      {"shot_fminit", "shot", "functional_map", "initialization: functional_map, orientation_weight: 0", fmap_dense,
       "functional-map initialization without the orientation term + smooth_discrete", false},
      {"shot_fminit_orient", "shot", "functional_map", "initialization: functional_map, orientation_weight: 0.3",
       fmap_dense, "functional-map initialization with the orientation term + smooth_discrete", false},
      {"shot_fminit_check", "shot", "functional_map",
       "initialization: functional_map, orientation_weight: 0.3, orientation_check: true", fmap_dense,
       "shot_fminit_orient with the orientation check", false},
      {"shot_fminit_default", "shot", "functional_map", "initialization: functional_map", fmap_dense,
       "functional-map initialization (default orientation_weight) + smooth_discrete", false},
      {"shot_fmonly", "shot", "functional_map", "initialization: functional_map, refinement: none", fmap_dense,
       "functional map alone (default orientation_weight)", false},
      {"shot_fmonly_orient", "shot", "functional_map",
       "initialization: functional_map, refinement: none, orientation_weight: 0.3", fmap_dense,
       "functional map alone, with the orientation term", false},
      {"fpfh_nn", "fpfh", "nearest_neighbour", "", {"closed_loop_threshold: 10"}, "dense: no closed-loop filter"},
      {"shot_nn", "shot", "nearest_neighbour", "", {"closed_loop_threshold: 10"}, "dense: no closed-loop filter"},
      {"fpfh_nn_loop", "fpfh", "nearest_neighbour", "", {""}, "default closed-loop check: survivors only", false},
      {"shot_nn_loop", "shot", "nearest_neighbour", "", {""}, "default closed-loop check: survivors only", false},
      // diff3f_onnx with ISNet (--diff3f): one network pass per shape gives every decoder map; each row uses
      // one map (or several, or shot with one), each block L2-normalised per vertex (see diff3f_feature()).
      {"isnet_1252", "diff3f:input.1252", "functional_map", "", fmap_dense, "ISNet 64 x 512²", false},
      {"isnet_1088", "diff3f:input.1088", "functional_map", "", fmap_dense, "ISNet 64 x 256²", false},
      {"isnet_948", "diff3f:input.948", "functional_map", "", fmap_dense, "ISNet 128 x 128²", false},
      {"isnet_832", "diff3f:input.832", "functional_map", "", fmap_dense, "ISNet 256 x 64²", false},
      {"isnet_740", "diff3f:input.740", "functional_map", "", fmap_dense, "ISNet 512 x 32²", false},
      {"isnet_656", "diff3f:input.656", "functional_map", "", fmap_dense, "ISNet 512 x 16²", false},
      {"isnet_mid", "diff3f:input.948+input.832+input.740", "functional_map", "", fmap_dense,
       "ISNet 128 x 128² + 256 x 64² + 512 x 32²", false},
      {"shot_isnet_948", "shot+diff3f:input.948", "functional_map", "", fmap_dense, "shot and ISNet 128 x 128²", false},
      {"shot_isnet_mid", "shot+diff3f:input.948+input.832+input.740", "functional_map", "", fmap_dense,
       "shot and ISNet's three middle maps", false},
  };
  return m;
}

std::string g_fmap_params;        ///< --fmap-params: appended to every functional_map row's parameters
std::string g_descriptor_params;  ///< --descriptor-params: the fpfh / shot descriptors' parameters (YAML entries)

std::string yaml_params(const Method& m, const std::string& dense) {
  std::string entries = m.params;
  for (const std::string& more : {dense, m.matcher == "functional_map" ? g_fmap_params : std::string()})
    if (!more.empty()) entries += (entries.empty() ? "" : ", ") + more;
  return "{" + entries + "}";
}

struct Options {
  fs::path data;
  std::size_t pairs = 20;
  bool pairs_given = false;  ///< --pairs on the command line
  bool quick = false, self_check = false, symmetric = false, scaling = false;
  std::vector<std::string> methods;
  int threads = 2;
  fs::path diff3f_card;             ///< --diff3f: the ISNet model card
  std::vector<std::string> xs;      ///< --x: the X shapes (instead of the selection rule's)
  std::vector<std::string> select;  ///< --select: a listed set's pairs by label (X<-Y)
  int views = 4;                    ///< --views E: E elevations × E azimuths
  std::string diff3f_extra;         ///< --diff3f-params: more diff3f_onnx parameters ("unprojection: ball_query")
  int resolution = 512;
  std::vector<Index> scaling_sizes{0, 20000, 80000, 100000};         ///< --sizes (0: as given)
  std::pair<std::string, std::string> scaling_pair{"cat0", "cat1"};  ///< --pair X,Y
  std::size_t scaling_rows = 500;                                    ///< --rows
  std::string plot;                                                  ///< --plot FILE.png
};

// ISNet's decoder maps in the order of the bench card (diff3f_card_text), with their channel counts.
const std::vector<std::pair<std::string, int>> kIsnetMaps = {{"input.1252", 64}, {"input.1088", 64},
                                                             {"input.948", 128}, {"input.832", 256},
                                                             {"input.740", 512}, {"input.656", 512}};

/// The bench's model card: the given ISNet card's model and input, with every decoder map as an output (weight 1),
/// so that one network pass per shape serves every row.
fs::path write_all_maps_card(const fs::path& card) {
#if !TWOSQ_WITH_ONNX
  throw std::runtime_error("--diff3f needs twosquared::onnx, and this build has none (TWOSQ_WITH_ONNX=OFF): " +
                           card.string() + " is not read");
#else
  const onnx::ModelCard c = onnx::read_model_card(card);
  const fs::path out = fs::temp_directory_path() / ("twosq_bench_isnet_all_" + std::to_string(::getpid()) + ".yaml");
  std::ofstream f(out);
  const auto list = [&](const auto& values, auto&& text) {
    std::string s = "[";
    for (std::size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + text(values[i]);
    return s + "]";
  };
  const auto number = [](double v) { return std::to_string(v); };
  f << "model: " << c.model_file.string() << "\nname: " << c.name << " (all decoder maps)\nlicence: " << c.licence
    << "\ninput:\n  name: " << c.input.name << "\n  layout: " << to_string(c.input.layout) << "\n  size: ["
    << c.input.height << ", " << c.input.width
    << "]\n  channels: " << list(c.input.channels, [](onnx::Channel ch) { return to_string(ch); })
    << "\n  scale: " << c.input.scale << "\n  mean: " << list(c.input.mean, number)
    << "\n  std: " << list(c.input.std, number) << "\n  background: " << c.input.background << "\noutputs:\n";
  for (const auto& [name, channels] : kIsnetMaps) f << "  - {name: " << name << ", weight: 1}\n";
  return out;
#endif
}

/// Each block of columns L2-normalised per row (so blocks of different descriptors weigh the same).
FeatureMatrix normalised(const FeatureMatrix& f) {
  FeatureMatrix out = f;
  for (Index i = 0; i < out.rows(); ++i)
    if (const float n = out.row(i).norm(); n > 0) out.row(i) /= n;
  return out;
}

/// The columns of the all-maps features that belong to `maps` ("input.948+input.832"), each map's block
/// normalised per vertex; "shot+diff3f:…" puts shot's (normalised) in front.
FeatureMatrix diff3f_feature(const FeatureMatrix& all, const std::string& maps) {
  std::vector<FeatureMatrix> blocks;
  Index offset = 0, total = 0;
  for (const auto& [name, channels] : kIsnetMaps) {
    if (("+" + maps + "+").find("+" + name + "+") != std::string::npos)
      blocks.push_back(normalised(all.middleCols(offset, channels))), total += channels;
    offset += channels;
  }
  if (offset != all.cols())
    throw InputError("the all-maps features have " + std::to_string(all.cols()) + " columns, the bench expects " +
                     std::to_string(offset));
  if (blocks.empty()) throw InputError("no ISNet map named in '" + maps + "'");
  FeatureMatrix out(all.rows(), total);
  Index c = 0;
  for (const auto& b : blocks) out.middleCols(c, b.cols()) = b, c += b.cols();
  return out;
}

struct Timed {
  Features features;
  double seconds = 0;
};

struct PairResult {
  std::string label;
  bool ok = false;
  std::string error;
  Accuracy accuracy;
  std::optional<Accuracy> symmetric;  ///< against the mirrored ground truth (--symmetric)
  double flipped = NAN;               ///< rows closer to the mirrored ground truth (--symmetric)
  double describe_x = 0, describe_y = 0, match = 0;
  bool x_cached = false, y_cached = false;
  std::map<std::string, double> metrics;
  std::vector<std::string> log;
  double peak_mb = 0;
  double base_mb = 0;  ///< resident memory when the pair started (the bench's own: meshes, geodesic rows)
  double seconds_per_pair() const { return describe_x + describe_y + match; }
};

/// Runs every usable method, caching descriptors per shape.
class Runner {
 public:
  Runner(std::vector<const Method*> methods, int threads, std::string diff3f_params = {})
      : methods_(std::move(methods)), threads_(threads), diff3f_params_(std::move(diff3f_params)) {
    const auto descriptors = testing::registered_types(StageKind::descriptor);
    const auto matchers = testing::registered_types(StageKind::matcher);
    auto has = [](const std::vector<std::string>& v, const std::string& s) {
      return std::find(v.begin(), v.end(), s) != v.end();
    };
    for (const Method* m : methods_) {
      std::string why;
      const auto parts = parts_of(m->descriptor);
      if (!parts.maps.empty() && diff3f_params_.empty())
        why = "needs --diff3f CARD (the ISNet model card)";
      else if (!parts.maps.empty() && !has(descriptors, "diff3f_onnx"))
        why = "descriptor type 'diff3f_onnx' is not registered";
      else if (!parts.plain.empty() && !has(descriptors, type_of(parts.plain)))
        why = "descriptor type '" + type_of(parts.plain) + "' is not registered";
      else if (!has(matchers, m->matcher))
        why = "matcher type '" + m->matcher + "' is not registered";
      else
        for (const auto& dense : m->dense) {
          try {
            matcher_[m->id] = create<Matcher>(m->matcher, yaml_params(*m, dense));
            params_[m->id] = yaml_params(*m, dense);
            why.clear();
            break;
          } catch (const Error& e) {
            why = e.what();
          }
        }
      try {
        if (why.empty() && !parts.plain.empty() && !descriptor_.count(parts.plain))
          descriptor_[parts.plain] = create<Descriptor>(type_of(parts.plain), descriptor_params(parts.plain));
        if (why.empty() && !parts.maps.empty() && !descriptor_.count("diff3f_onnx"))
          descriptor_["diff3f_onnx"] = create<Descriptor>("diff3f_onnx", diff3f_params_);
      } catch (const Error& e) {
        why = e.what();
      }
      if (why.empty())
        usable_.push_back(m);
      else
        std::printf("  skipped %-15s %s\n", m->id.c_str(), why.c_str());
    }
  }

  const std::vector<const Method*>& usable() const { return usable_; }
  /// The matcher parameters in use (the dense switch the plugin accepted).
  const std::string& params(const Method& m) const { return params_.at(m.id); }

  PairResult run(const Method& m, const Shape& x, const Shape& y, const XGeodesics& g, bool symmetric) {
    PairResult r;
    r.label = x.name + "<-" + y.name;
    bench::reset_peak_rss();
    r.base_mb = bench::peak_rss_mb();
    try {
      const Timed& fx = describe(m.descriptor, x, &r.x_cached);
      const Timed& fy = describe(m.descriptor, y, &r.y_cached);
      r.describe_x = fx.seconds;
      r.describe_y = fy.seconds;
      BasicContext context({}, 0, threads_);
      const auto t0 = std::chrono::steady_clock::now();
      const Correspondences c = matcher_.at(m.id)->match(y.mesh, x.mesh, &fy.features, &fx.features, context);
      r.match = bench::seconds_since(t0);
      r.metrics = context.metrics();
      r.log = context.lines();
      const std::vector<int> predicted = predicted_rows(vertex_map(c, y.mesh.num_vertices()), y, x.vts.size());
      r.accuracy = accuracy(predicted, x.vts, x, g);
      if (symmetric) r.symmetric = accuracy(predicted, x.sym_vts, x, g), r.flipped = flipped_fraction(predicted, x, g);
      r.ok = true;
    } catch (const std::exception& e) {
      r.error = e.what();
    }
    r.peak_mb = bench::peak_rss_mb();
    return r;
  }

  /// Drops the cached features of every shape not in `keep`.
  void forget_except(const std::set<std::string>& keep) {
    for (auto it = features_.begin(); it != features_.end();)
      it = keep.count(it->first.second) ? std::next(it) : features_.erase(it);
  }

 private:
  /// "shot+diff3f:input.948+input.832" → plain "shot", maps "input.948+input.832"; "diff3f:…" has no plain part.
  struct Parts {
    std::string plain, maps;
  };
  /// A descriptor row's type and parameters: "shot" or "shot{simplify_above: 0}" (YAML map entries in braces);
  /// --descriptor-params adds to the fpfh / shot rows'.
  static std::string type_of(const std::string& plain) { return plain.substr(0, plain.find('{')); }
  static std::string descriptor_params(const std::string& plain) {
    const std::size_t brace = plain.find('{');
    std::string entries = brace == std::string::npos ? "" : plain.substr(brace + 1, plain.size() - brace - 2);
    const std::string type = type_of(plain);
    if ((type == "shot" || type == "fpfh") && !g_descriptor_params.empty())
      entries += (entries.empty() ? "" : ", ") + g_descriptor_params;
    return "{" + entries + "}";
  }
  static Parts parts_of(const std::string& type) {
    const std::size_t colon = type.find("diff3f:");
    if (colon == std::string::npos) return {type, ""};
    Parts p{type.substr(0, colon), type.substr(colon + 7)};
    if (!p.plain.empty() && p.plain.back() == '+') p.plain.pop_back();
    return p;
  }

  const Timed& describe(const std::string& type, const Shape& s, bool* cached) {
    const auto key = std::make_pair(type, s.name);
    auto it = features_.find(key);
    *cached = it != features_.end();
    if (*cached) return it->second;
    const Parts parts = parts_of(type);
    Timed t;
    if (parts.maps.empty()) {
      BasicContext context({}, 0, threads_);
      const auto t0 = std::chrono::steady_clock::now();
      t.features = descriptor_.at(type)->describe(s.mesh, context);
      t.seconds = bench::seconds_since(t0);
      return features_.emplace(key, std::move(t)).first->second;
    }
    // One diff3f_onnx pass per shape gives every map (the all-maps card); the rows take their columns.
    bool base_cached = false;
    const Timed& all = describe("diff3f_onnx", s, &base_cached);
    if (!base_cached) diff3f_seconds_.push_back(all.seconds);
    FeatureMatrix mine = diff3f_feature(all.features.values, parts.maps);
    t.seconds = all.seconds;
    if (!parts.plain.empty()) {
      bool plain_cached = false;
      const Timed& plain = describe(parts.plain, s, &plain_cached);
      FeatureMatrix both(mine.rows(), plain.features.dimension() + mine.cols());
      both << normalised(plain.features.values), mine;
      mine = std::move(both);
      t.seconds += plain.seconds;
    }
    t.features.descriptor = type;
    t.features.values = std::move(mine);
    return features_.emplace(key, std::move(t)).first->second;
  }

 public:
  /// Seconds of each diff3f_onnx pass (one per shape).
  const std::vector<double>& diff3f_seconds() const { return diff3f_seconds_; }

 private:
  std::vector<const Method*> methods_, usable_;
  int threads_;
  std::string diff3f_params_;
  std::vector<double> diff3f_seconds_;
  std::map<std::string, std::unique_ptr<Matcher>> matcher_;
  std::map<std::string, std::string> params_;
  std::map<std::string, std::unique_ptr<Descriptor>> descriptor_;
  std::map<std::pair<std::string, std::string>, Timed> features_;
};

// -------------------------------------------------------------------------------------------- printing

void print_curve_header(const char* first_column) {
  std::printf("  %-22s %8s %7s", first_column, "error", "cover");
  for (int i = 0; i < kCurvePoints; ++i) std::printf(" %5.3f", curve_threshold(i));
  std::printf(" %8s\n", "s/pair");
}

void print_curve_row(const std::string& label, const Accuracy& a, double seconds) {
  std::printf("  %-22s %8.5f %7.4f", label.c_str(), a.mean_error, a.coverage);
  for (double v : a.curve) std::printf(" %5.3f", v);
  std::printf(" %8.3f\n", seconds);
}

double g_sgemm_peak = 0;  ///< GFLOP/s, measured at start

/// GFLOP/s of twosq::multiply (2048×352) · (2048×352)ᵀ at `threads` threads, best of 5 (a 4096-row product spends
/// half its time faulting in its 64 MiB result).
double measure_sgemm_peak(int threads) {
  FeatureMatrix a = FeatureMatrix::Random(2048, 352), b = FeatureMatrix::Random(2048, 352);
  double best = 0;
  for (int round = 0; round < 5; ++round) {
    const auto t0 = std::chrono::steady_clock::now();
    const FeatureMatrix c = multiply(a, false, b, true, threads);
    const double s = bench::seconds_since(t0);
    if (c(0, 0) != c(0, 0)) return 0;  // keeps the product
    best = std::max(best, 2.0 * 2048 * 2048 * 352 / s * 1e-9);
  }
  return best;
}

/// Each step's floating-point work against its time and the sgemm peak (functional_map rows).
void print_work(const PairResult& r) {
  const std::array<std::array<const char*, 3>, 4> steps = {{
      {"initialization", "initialization_flop", "initialization_seconds"},
      {"searches", "refinement_search_flop", "refinement_search_seconds"},
      {"functional maps", "refinement_functional_map_flop", "refinement_functional_map_seconds"},
      {"embeddings", "refinement_embedding_flop", "refinement_embedding_seconds"},
  }};
  std::string line;
  for (const auto& [label, flop_key, seconds_key] : steps) {
    const auto flop = r.metrics.find(flop_key), seconds = r.metrics.find(seconds_key);
    if (flop == r.metrics.end() || seconds == r.metrics.end() || flop->second <= 0 || seconds->second <= 0) continue;
    const double rate = flop->second / seconds->second * 1e-9;
    char buffer[160];
    std::snprintf(buffer, sizeof buffer, "%s%s %.2f GFLOP / %.3f s = %.1f GFLOP/s (%.0f %%)", line.empty() ? "" : " · ",
                  label, flop->second * 1e-9, seconds->second, rate, 100 * rate / g_sgemm_peak);
    line += buffer;
  }
  if (!line.empty()) std::printf("  %-15s   work (%% of the sgemm peak): %s\n", "", line.c_str());
}

void print_speed(const Method& m, const PairResult& r) {
  std::printf("  %-15s %s: %s %.3f s (X%s) + %.3f s (Y%s)   %s %.3f s   peak RSS %.0f MiB\n", m.id.c_str(),
              r.label.c_str(), m.descriptor.c_str(), r.describe_x, r.x_cached ? ", cached" : "", r.describe_y,
              r.y_cached ? ", cached" : "", m.matcher.c_str(), r.match, r.peak_mb);
  if (r.metrics.empty()) return;
  std::printf("  %-15s   metrics:", "");
  int column = 0;
  for (const auto& [name, value] : r.metrics) {
    if (column++ && column % 4 == 1) std::printf("\n  %-15s           ", "");
    std::printf("  %s %.6g", name.c_str(), value);
  }
  std::printf("\n");
  print_work(r);
}

/// Heat method vs exact geodesics from a few sources on `x` (intrinsic Delaunay and direct).
void geodesic_sanity_check(const Shape& x) {
  const std::vector<int> sources = {x.vts.front(), x.vts[x.vts.size() / 2], x.vts.back()};
  std::printf("== heat-method geodesics vs exact (CGAL Surface_mesh_shortest_path) on %s, %zu sources\n",
              x.name.c_str(), sources.size());
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::vector<double>> exact;
  for (int s : sources) exact.push_back(bench::exact_geodesic_distances(x.mesh, s));
  std::printf("  exact: %.2f s for %zu sources\n", bench::seconds_since(t0), sources.size());
  // Also by distance band (in sqrt(area) units): near the source is where a good map's errors lie.
  const std::array<double, 5> bands = {0.025, 0.05, 0.1, 0.25, INFINITY};
  for (const bool idt : {true, false}) {
    const bench::HeatGeodesicRows heat = bench::heat_geodesic_rows(x.mesh, sources, 1, idt);
    double abs_sum = 0, exact_sum = 0, max_abs = 0;
    std::array<double, 5> band_abs{}, band_signed{};
    std::array<std::size_t, 5> band_n{};
    for (std::size_t s = 0; s < sources.size(); ++s)
      for (Index v = 0; v < x.mesh.num_vertices(); ++v) {
        const double e = exact[s][std::size_t(v)], h = double(heat.distance(s, v));
        const double d = std::abs(h - e);
        abs_sum += d;
        exact_sum += e;
        max_abs = std::max(max_abs, d);
        std::size_t b = 0;
        while (e / x.sqrt_area >= bands[b]) ++b;
        band_abs[b] += d / x.sqrt_area;
        band_signed[b] += (h - e) / x.sqrt_area;
        ++band_n[b];
      }
    std::printf("  %-18s  mean |heat - exact| / mean exact %.4f   max |heat - exact| / sqrt(area) %.4f\n",
                idt ? "intrinsic Delaunay" : "direct", abs_sum / exact_sum, max_abs / x.sqrt_area);
    std::printf("  %-18s  by exact distance / sqrt(area): mean |heat - exact| / sqrt(area) (mean signed)\n", "");
    for (std::size_t b = 0; b < bands.size(); ++b)
      if (band_n[b])
        std::printf("  %-18s    [%.3f, %5.3f): %.4f (%+.4f), %zu vertices\n", "", b ? bands[b - 1] : 0.0, bands[b],
                    band_abs[b] / double(band_n[b]), band_signed[b] / double(band_n[b]), band_n[b]);
  }
}

/// The harness on ground truth: must give error 0 and curve 1 (exit 1 otherwise).
bool self_check(const Shape& x, const Shape& y, const XGeodesics& g) {
  std::printf("== self-check on %s<-%s\n", x.name.c_str(), y.name.c_str());
  print_curve_header("map");
  // (a) the ground-truth rows themselves.
  const Accuracy a = accuracy(x.vts, x.vts, x, g);
  print_curve_row("ground-truth rows", a, 0);
  // (b) identity correspondences X←X through the correspondence → vertex-map → rows path.
  const Accuracy b = accuracy(
      predicted_rows(vertex_map(testing::identity_correspondences(x.mesh.num_vertices()), x.mesh.num_vertices()), x,
                     x.vts.size()),
      x.vts, x, g);
  print_curve_row("identity X<-X", b, 0);
  // (c) the ground truth as a vertex map of Y (first row per vertex): vts_Y repeats vertices with different
  //     partners, so no vertex map reaches 0; this is the floor a dense matcher's figure sits on.
  Correspondences c;
  std::vector<int> src, dst;
  std::set<int> seen;
  for (std::size_t k = 0; k < y.vts.size(); ++k)
    if (seen.insert(y.vts[k]).second) {
      src.push_back(y.vts[k]);
      dst.push_back(x.vts[k]);
    }
  c.source = Eigen::Map<Eigen::VectorXi>(src.data(), Index(src.size()));
  c.target = Eigen::Map<Eigen::VectorXi>(dst.data(), Index(dst.size()));
  c.confidence = Eigen::VectorXf::Ones(Index(src.size()));
  print_curve_row("gt as Y vertex map",
                  accuracy(predicted_rows(vertex_map(c, y.mesh.num_vertices()), y, x.vts.size()), x.vts, x, g), 0);
  auto exact = [](const Accuracy& r) {
    return r.mean_error == 0 && r.coverage == 1 &&
           std::all_of(r.curve.begin(), r.curve.end(), [](double v) { return v == 1; });
  };
  // (d) the cached rows are the rows: a few recomputed on one thread must agree exactly, and the heat
  //     distance between two sources should be nearly symmetric.
  const std::vector<int> probe = {x.vts.front(), x.vts[x.vts.size() / 2], x.vts.back()};
  const bench::HeatGeodesicRows fresh = bench::heat_geodesic_rows(x.mesh, probe, 1, true);
  double row_difference = 0;
  for (std::size_t s = 0; s < probe.size(); ++s)
    for (Index v = 0; v < x.mesh.num_vertices(); ++v)
      row_difference = std::max(row_difference, std::abs(double(fresh.distance(s, v)) - g.distance(probe[s], int(v))));
  double asymmetry = 0;
  for (std::size_t k = 0; k < x.vts.size(); k += 97) {
    const int p = x.vts[k], q = x.vts[(k * 7919 + 13) % x.vts.size()];
    asymmetry = std::max(asymmetry, std::abs(g.distance(p, q) - g.distance(q, p)) / x.sqrt_area);
  }
  std::printf("  cached rows vs recomputed (3 sources): max difference %g; max |d(p,q) - d(q,p)| / sqrt(area) %.4f\n",
              row_difference, asymmetry);
  const bool ok = exact(a) && exact(b) && row_difference == 0;
  std::printf("  self-check %s (ground-truth rows and identity must give error 0, coverage 1, curve 1)\n",
              ok ? "passed" : "FAILED");
  return ok;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(s);
  while (std::getline(in, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

/// FAUST's subject of a shape named tr_reg_NNN (NNN / 10), or −1 for any other name.
int faust_subject(const std::string& name) {
  const std::string prefix = "tr_reg_";
  if (name.rfind(prefix, 0) != 0 || name.size() == prefix.size()) return -1;
  const std::string digits = name.substr(prefix.size());
  if (digits.find_first_not_of("0123456789") != std::string::npos || digits.size() > 6) return -1;
  return std::stoi(digits) / 10;
}

/// A listed set's summary per group of pairs (FAUST: same subject / across subjects; every pair otherwise): pairs,
/// mean and largest error, the pairs above 0.05 and the flipped ones, the median seconds per pair; then the pairs
/// above 0.05 by name.
constexpr double kBadPair = 0.05;
void print_groups(const std::vector<const Method*>& methods, const std::vector<PairSpec>& pairs,
                  const std::map<std::string, std::map<std::string, PairResult>>& results) {
  auto group_of = [](const PairSpec& p) -> std::string {
    const int a = faust_subject(p.x), b = faust_subject(p.y);
    if (a < 0 || b < 0) return "all pairs";
    return a == b ? "same subject" : "across subjects";
  };
  std::vector<std::string> groups;
  for (const auto& p : pairs)
    if (std::find(groups.begin(), groups.end(), group_of(p)) == groups.end()) groups.push_back(group_of(p));
  if (groups.size() > 1) groups.push_back("all pairs");
  std::printf(
      "\n== per group (error / sqrt(area); > %.2f: pairs above it; flipped: more than %.0f %% of the rows closer "
      "to the mirrored truth; turned: the matcher's reversed_area_share)\n",
      kBadPair, 100 * kFlipRows);
  std::printf("  %-15s %-16s %6s %9s %9s %7s %8s %9s %9s\n", "method", "group", "pairs", "mean", "max", "> 0.05",
              "flipped", "median s", "mean s");
  for (const Method* m : methods) {
    const auto found = results.find(m->id);
    if (found == results.end()) continue;
    std::vector<std::string> bad;
    for (const auto& group : groups) {
      std::vector<double> seconds;
      double sum = 0, worst = 0;
      std::size_t n = 0, above = 0, flipped = 0;
      for (const auto& p : pairs) {
        if (group != "all pairs" && group_of(p) != group) continue;
        const auto it = found->second.find(p.label());
        if (it == found->second.end() || !it->second.ok) continue;
        const PairResult& r = it->second;
        ++n;
        sum += r.accuracy.mean_error;
        worst = std::max(worst, r.accuracy.mean_error);
        seconds.push_back(r.seconds_per_pair());
        if (r.flipped > kFlipRows) ++flipped;
        if (r.accuracy.mean_error > kBadPair) {
          ++above;
          if (group == groups.back()) {
            char line[200];
            const auto t = r.metrics.find("reversed_area_share");
            std::snprintf(line, sizeof line, "%s %.4f (flipped rows %.2f, turned %.3f)", r.label.c_str(),
                          r.accuracy.mean_error, r.flipped, t == r.metrics.end() ? NAN : t->second);
            bad.push_back(line);
          }
        }
      }
      if (n == 0) continue;
      double total = 0;
      for (double v : seconds) total += v;
      std::sort(seconds.begin(), seconds.end());
      const double median = seconds.size() % 2 ? seconds[seconds.size() / 2]
                                               : 0.5 * (seconds[seconds.size() / 2 - 1] + seconds[seconds.size() / 2]);
      std::printf("  %-15s %-16s %6zu %9.5f %9.5f %7zu %8zu %9.3f %9.3f\n", m->id.c_str(), group.c_str(), n,
                  sum / double(n), worst, above, flipped, median, total / double(n));
    }
    for (const auto& line : bad) std::printf("  %-15s   above %.2f: %s\n", "", kBadPair, line.c_str());
  }
  std::printf("  (s: the whole match, both meshes' descriptors + the matcher)\n");
}

int usage(const char* message) {
  if (message) std::fprintf(stderr, "twosq_bench_matching: %s\n", message);
  std::fprintf(
      stderr,
      "usage: twosq_bench_matching [DATA_DIR] [--pairs N] [--quick] [--symmetric] [--methods a,b,...] "
      "[--threads T]\n"
      "  DATA_DIR   TOSCA_r5k_isometric folder (default $TWOSQ_DATA/TOSCA_r5k_isometric)\n"
      "  --pairs N  test pairs averaged (default 20)\n"
      "  --quick    cat0<-cat1 and cat1<-cat0 only\n"
      "  --faust    DATA_DIR = $TWOSQ_DATA/FAUST_r5k_subjects0-4: its 97 listed pairs (pairs.txt), against the\n"
      "             mirrored truth too, per group (same subject / across subjects)\n"
      "  --select X<-Y,...  a listed set's pairs by label\n"
      "  --symmetric  also the error against the mirrored ground truth (<shape>.sym.vts): a map that\n"
      "             swaps left and right scores well there (more geodesic sources per X)\n"
      "  --diff3f CARD  the ISNet rows (implies --symmetric; default rows then: shot_fmap and the ISNet rows):\n"
      "             one diff3f_onnx pass per shape with every decoder map of the network CARD names\n"
      "  --diff3f-params P  more diff3f_onnx parameters, e.g. \"unprojection: ball_query, tile: false\"\n"
      "  --fmap-params P  more parameters for every functional_map row, e.g. \"orientation_weight: 2\"\n"
      "  --descriptor-params P  parameters of the fpfh / shot rows' descriptors, e.g. \"simplify_above: 0\"\n"
      "  --x A,B    the X shapes (e.g. david0,michael0,victoria0) instead of the selection rule's\n"
      "  --views E  diff3f_onnx: E elevations x E azimuths (default 4)   --resolution R (default 512)\n"
      "  --scaling  one pair (--pair X,Y, default cat0,cat1) at --sizes vertices (default 0,20000,80000,100000; 0: as\n"
      "             given; midpoint subdivision, then longest-edge splits): each step's time, peak memory, the error "
      "on\n"
      "             --rows ground-truth rows (default 500), the fitted exponent; --plot FILE.png: log-log plot\n"
      "  --methods  rows by id:");
  for (const auto& m : all_methods()) std::fprintf(stderr, " %s%s", m.id.c_str(), m.by_default ? "" : "(*)");
  std::fprintf(stderr, "\n             (*: not run by default)\n");
  return 2;
}

}  // namespace

/// Midpoint subdivision: every triangle into four at its edges' midpoints; the original vertices keep their ids (and
/// positions), the midpoints follow in edge order.
Mesh midpoint_subdivided(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> midpoint;
  std::vector<Eigen::RowVector3d> added;
  const int n = int(mesh.num_vertices());
  auto mid = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    auto [it, fresh] = midpoint.emplace(key, n + int(added.size()));
    if (fresh) added.push_back(0.5 * (mesh.vertices.row(a) + mesh.vertices.row(b)));
    return it->second;
  };
  Mesh out;
  out.name = mesh.name;
  out.triangles.resize(4 * mesh.num_triangles(), 3);
  for (Index f = 0; f < mesh.num_triangles(); ++f) {
    const int a = mesh.triangles(f, 0), b = mesh.triangles(f, 1), c = mesh.triangles(f, 2);
    const int ab = mid(a, b), bc = mid(b, c), ca = mid(c, a);
    out.triangles.row(4 * f) << a, ab, ca;
    out.triangles.row(4 * f + 1) << ab, b, bc;
    out.triangles.row(4 * f + 2) << ca, bc, c;
    out.triangles.row(4 * f + 3) << ab, bc, ca;
  }
  out.vertices.resize(n + Index(added.size()), 3);
  out.vertices.topRows(n) = mesh.vertices;
  for (std::size_t i = 0; i < added.size(); ++i) out.vertices.row(n + Index(i)) = added[i];
  return out;
}

/// The mesh at about `vertices` vertices: midpoint subdivisions while they stay within it, then longest-edge splits.
Mesh densified(const Mesh& mesh, Index vertices) {
  Mesh out = mesh;
  // One subdivision adds one vertex per edge (about 3 per 2 triangles).
  while (out.num_vertices() + 3 * out.num_triangles() / 2 <= vertices) out = midpoint_subdivided(out);
  return out.num_vertices() < vertices * 99 / 100 ? refined(out, vertices) : out;
}

/// The exponent p of t ∝ n^p, least squares on the logarithms.
double fitted_exponent(const std::vector<std::pair<double, double>>& points) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto& [n, t] : points) {
    const double x = std::log(n), y = std::log(t);
    sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  const double k = double(points.size());
  return (k * sxy - sx * sy) / (k * sxx - sx * sx);
}

/// `s` with only the ground-truth rows `rows` (the same rows of X and Y).
Shape with_rows(Shape s, const std::vector<std::size_t>& rows) {
  std::vector<int> vts, sym;
  for (std::size_t r : rows) {
    vts.push_back(s.vts[r]);
    if (!s.sym_vts.empty()) sym.push_back(s.sym_vts[r]);
  }
  s.vts = std::move(vts), s.sym_vts = std::move(sym);
  return s;
}

/// --scaling: one pair at the --sizes, shot_fmap (or the --methods rows): each step's time, peak memory, accuracy,
/// the fitted exponent and, with --plot, a log-log plot.
static int scaling(const Options& opt, std::vector<const Method*> methods) {
  if (opt.methods.empty())  // the default recipe only
    methods.erase(std::remove_if(methods.begin(), methods.end(), [](const Method* m) { return m->id != "shot_fmap"; }),
                  methods.end());
  Runner runner(methods, opt.threads);
  const std::string &xname = opt.scaling_pair.first, &yname = opt.scaling_pair.second;
  std::printf(
      "\n== scaling: %s<-%s refined by midpoint subdivision and longest-edge splits (shot on both meshes +\n"
      "   matcher), error on %zu ground-truth rows\n",
      xname.c_str(), yname.c_str(), opt.scaling_rows);
  struct Row {
    std::string method;
    Index wanted, vertices;  ///< the size asked for (0: as given) and the one reached
    double shot, match, peak, added, error;
    std::map<std::string, double> metrics;
  };
  std::vector<Row> rows;
  for (const Index wanted : opt.scaling_sizes) {
    Shape x = load_shape(opt.data, xname), y = load_shape(opt.data, yname);
    if (x.vts.size() != y.vts.size())
      throw InputError(xname + " and " + yname + " have ground truths of different lengths");
    std::vector<std::size_t> picked;
    const std::size_t total = x.vts.size(), count = std::min(opt.scaling_rows, total);
    for (std::size_t i = 0; i < count; ++i) picked.push_back(i * total / count);
    x = with_rows(std::move(x), picked), y = with_rows(std::move(y), picked);
    if (wanted) {
      x.mesh = densified(x.mesh, wanted), y.mesh = densified(y.mesh, wanted);
      x.name += "@" + std::to_string(wanted / 1000) + "k", y.name += "@" + std::to_string(wanted / 1000) + "k";
    }
    std::printf("\n  %s: %lld vertices, %s: %lld vertices\n", x.name.c_str(), (long long)x.mesh.num_vertices(),
                y.name.c_str(), (long long)y.mesh.num_vertices());
    const XGeodesics g = geodesics_for(x, opt.threads, false);
    for (const Method* m : runner.usable()) {
      const PairResult r = runner.run(*m, x, y, g, false);
      if (!r.ok) {
        std::printf("  %-15s failed: %s\n", m->id.c_str(), r.error.c_str());
        continue;
      }
      print_speed(*m, r);
      rows.push_back({m->id, wanted, x.mesh.num_vertices(), r.describe_x + r.describe_y, r.match, r.peak_mb,
                      r.peak_mb - r.base_mb, r.accuracy.mean_error, r.metrics});
    }
    runner.forget_except({});
  }
  const auto figure = [](const Row& r, const char* name) {
    const auto it = r.metrics.find(name);
    return it == r.metrics.end() ? NAN : it->second;
  };
  std::printf("\n  %-15s %9s %8s %8s %8s %8s %8s %8s %8s %8s %9s %9s %8s\n", "method", "vertices", "shot s", "simpl. s",
              "basis s", "init s", "refine s", "lift s", "match s", "whole s", "peak MiB", "added MiB", "error");
  for (const Row& r : rows)
    std::printf("  %-15s %9lld %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %9.0f %9.0f %8.5f\n", r.method.c_str(),
                (long long)r.vertices, r.shot, figure(r, "simplify_seconds"), figure(r, "basis_seconds"),
                figure(r, "initialization_seconds"), figure(r, "refinement_seconds"), figure(r, "lift_seconds"),
                r.match, r.shot + r.match, r.peak, r.added, r.error);
  std::printf(
      "  (shot: both meshes, their simplified copies included above simplify_above; simpl., basis, init, refine,\n"
      "   lift: the matcher's steps — simplified copies and carrying their maps back only above simplify_above;\n"
      "   peak: the process's resident peak during the pair; added: above its resident memory when the pair\n"
      "   started, which holds the meshes and the geodesic rows of the evaluation)\n");
  std::map<std::string, std::vector<const Row*>> by_method;
  for (const Row& r : rows) by_method[r.method].push_back(&r);
  for (const auto& [method, list] : by_method) {
    std::vector<std::pair<double, double>> whole, match;
    for (const Row* r : list)
      if (r->wanted >= 20000)
        whole.emplace_back(double(r->vertices), r->shot + r->match), match.emplace_back(double(r->vertices), r->match);
    if (whole.size() >= 2)
      std::printf("  %s: time ∝ n^%.2f (whole), n^%.2f (matcher), fitted over the %zu sizes asked for from 20k up\n",
                  method.c_str(), fitted_exponent(whole), fitted_exponent(match), whole.size());
  }
  if (!opt.plot.empty()) {
    const fs::path data = fs::path(opt.plot).replace_extension(".dat"),
                   script = fs::path(opt.plot).replace_extension(".gp");
    std::string table = "# method vertices shot_s match_s whole_s peak_mib error\n", plots;
    for (const auto& [method, list] : by_method) {
      table += "\n\n# " + method + "\n";
      for (const Row* r : list)
        table += method + " " + std::to_string(r->vertices) + " " + std::to_string(r->shot) + " " +
                 std::to_string(r->match) + " " + std::to_string(r->shot + r->match) + " " + std::to_string(r->peak) +
                 " " + std::to_string(r->error) + "\n";
    }
    write_file_atomically(data, table);
    std::string gp = "set terminal pngcairo size 800,560 noenhanced\nset output '" + opt.plot +
                     "'\nset logscale xy\nset grid\nset key top left\nset xlabel 'vertices per mesh'\n"
                     "set ylabel 'seconds'\nset title '" +
                     xname + "<-" + yname + ": time per pair'\nplot ";
    std::size_t block = 0;
    for (const auto& [method, list] : by_method) {
      const std::string index = " index " + std::to_string(block++);
      gp += std::string(block > 1 ? ", " : "") + "'" + data.string() + "'" + index +
            " using 2:5 with linespoints title '" + method + " whole', '" + data.string() + "'" + index +
            " using 2:4 with linespoints title '" + method + " matcher', '" + data.string() + "'" + index +
            " using 2:3 with linespoints title '" + method + " shot'";
    }
    write_file_atomically(script, gp + "\n");
    const int status = std::system(("gnuplot '" + script.string() + "'").c_str());
    std::printf("  plot: %s (%s; data %s)\n", opt.plot.c_str(), status == 0 ? "gnuplot" : "gnuplot failed",
                data.c_str());
  }
  return 0;
}

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress lines show up when piped
  Options opt;
  std::string subset = "TOSCA_r5k_isometric";  // under $TWOSQ_DATA, unless DATA_DIR is given
  opt.threads = int(std::clamp(std::thread::hardware_concurrency(), 1u, 64u));
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--quick") {
      opt.quick = true;
    } else if (arg == "--symmetric") {
      opt.symmetric = true;
    } else if (arg == "--scaling") {
      opt.scaling = true;
    } else if (arg == "--sizes" && i + 1 < argc) {
      opt.scaling_sizes.clear();
      for (const std::string& v : split(argv[++i], ',')) {
        const long long n = std::atoll(v.c_str());
        if (n < 0 || n > 2000000 || (n == 0 && v != "0"))
          return usage(("--sizes: '" + v + "' is not in 0 … 2000000").c_str());
        opt.scaling_sizes.push_back(Index(n));
      }
    } else if (arg == "--pair" && i + 1 < argc) {
      const std::vector<std::string> names = split(argv[++i], ',');
      if (names.size() != 2) return usage("--pair takes two shape names, X,Y");
      opt.scaling_pair = {names[0], names[1]};
    } else if (arg == "--rows" && i + 1 < argc) {
      const long long n = std::atoll(argv[++i]);
      if (n < 1 || n > 100000) return usage("--rows takes 1 … 100000");
      opt.scaling_rows = std::size_t(n);
    } else if (arg == "--plot" && i + 1 < argc) {
      opt.plot = argv[++i];
    } else if (arg == "--faust") {
      subset = "FAUST_r5k_subjects0-4";
    } else if (arg == "--self-check") {  // hidden: the harness on ground truth
      opt.self_check = true;
    } else if (arg == "--pairs" || arg == "--threads" || arg == "--methods" || arg == "--x" || arg == "--diff3f" ||
               arg == "--diff3f-params" || arg == "--fmap-params" || arg == "--descriptor-params" || arg == "--views" ||
               arg == "--resolution" || arg == "--select") {
      if (i + 1 >= argc) return usage((arg + " needs a value").c_str());
      const std::string v = argv[++i];
      if (arg == "--methods" || arg == "--x" || arg == "--select") {
        (arg == "--x" ? opt.xs : arg == "--select" ? opt.select : opt.methods) = split(v, ',');
        continue;
      }
      if (arg == "--diff3f-params") {
        opt.diff3f_extra = v;
        continue;
      }
      if (arg == "--fmap-params") {
        g_fmap_params = v;
        continue;
      }
      if (arg == "--descriptor-params") {
        g_descriptor_params = v;
        continue;
      }
      if (arg == "--diff3f") {
        opt.diff3f_card = v;
        opt.symmetric = true;
        continue;
      }
      const int n = std::atoi(v.c_str());
      if (n < 1) return usage((arg + " needs a positive integer").c_str());
      if (arg == "--pairs")
        opt.pairs = std::size_t(n), opt.pairs_given = true;
      else if (arg == "--views")
        opt.views = std::min(n, 64);
      else if (arg == "--resolution")
        opt.resolution = std::clamp(n, 8, 4096);
      else
        opt.threads = n;
    } else if (arg == "-h" || arg == "--help") {
      usage(nullptr);
      return 0;
    } else if (!arg.empty() && arg[0] == '-') {
      return usage(("unknown option " + arg).c_str());
    } else {
      opt.data = arg;
    }
  }
  if (opt.data.empty()) opt.data = bench::data_root() / subset;

  std::vector<const Method*> methods;
  const auto diff3f_row = [](const Method& m) { return m.descriptor.find("diff3f:") != std::string::npos; };
  for (const auto& m : all_methods())
    if (opt.methods.empty() ? (opt.diff3f_card.empty() ? m.by_default : diff3f_row(m) || m.id == "shot_fmap")
                            : std::count(opt.methods.begin(), opt.methods.end(), m.id) > 0)
      methods.push_back(&m);
  for (const auto& id : opt.methods)
    if (std::none_of(all_methods().begin(), all_methods().end(), [&](const Method& m) { return m.id == id; }))
      return usage(("unknown method " + id).c_str());

  try {
    g_sgemm_peak = measure_sgemm_peak(opt.threads);
    std::printf("sgemm peak (twosq::multiply 2048x352 . 352x2048 float, %s, %d threads): %.1f GFLOP/s\n",
                blas_is_openblas() ? "OpenBLAS" : "Eigen", opt.threads, g_sgemm_peak);
    if (opt.scaling) return scaling(opt, methods);
    const bool listed = fs::exists(opt.data / "pairs.txt") && !fs::exists(opt.data / "test_pairs.txt");
    if (listed) opt.symmetric = true;
    // The pairs, grouped by X (the geodesics are per X).
    std::vector<PairSpec> pairs;
    if (opt.quick || opt.self_check) {
      pairs = {{"cat0", "cat1"}};
      if (opt.quick) pairs.push_back({"cat1", "cat0"});
    } else if (listed) {
      pairs = read_test_pairs(opt.data / "pairs.txt");
      if (!opt.select.empty())
        pairs.erase(std::remove_if(pairs.begin(), pairs.end(),
                                   [&](const PairSpec& p) {
                                     return std::find(opt.select.begin(), opt.select.end(), p.label()) ==
                                            opt.select.end();
                                   }),
                    pairs.end());
      if (opt.pairs_given && pairs.size() > opt.pairs) pairs.resize(opt.pairs);
      opt.pairs = pairs.size();
    } else {
      pairs = select_pairs(read_test_pairs(opt.data / "test_pairs.txt"), opt.pairs, opt.xs);
    }
    std::printf("twosq_bench_matching: %s, %d threads\n", opt.data.c_str(), opt.threads);
    if (!opt.quick && !opt.self_check) {
      std::printf("pairs (X<-Y, the map is from Y to X): %s\n ",
                  listed           ? "the lines of pairs.txt in order (X = first shape, Y = second)"
                  : opt.xs.empty() ? kSelectionRule
                                   : "the X shapes given by --x, round-robin over test_pairs.txt");
      for (const auto& p : pairs) std::printf(" %s", p.label().c_str());
      std::printf("  (%zu pairs)\n", pairs.size());
      if (pairs.size() < opt.pairs) std::printf("  (only %zu pairs available)\n", pairs.size());
    }
    std::vector<std::string> xs;
    for (const auto& p : pairs)
      if (std::find(xs.begin(), xs.end(), p.x) == xs.end()) xs.push_back(p.x);

    std::printf("\n");
    {
      const Shape x = load_shape(opt.data, pairs.front().x);
      geodesic_sanity_check(x);
    }
    if (opt.self_check) {
      const Shape x = load_shape(opt.data, "cat0"), y = load_shape(opt.data, "cat1");
      const XGeodesics g = geodesics_for(x, opt.threads, false);
      std::printf("  geodesics on %s: %zu sources, %.2f s\n", x.name.c_str(), g.heat.sources.size(), g.heat.seconds);
      return self_check(x, y, g) ? 0 : 1;
    }

    std::string diff3f_params;
    if (!opt.diff3f_card.empty()) {
      const fs::path card = write_all_maps_card(opt.diff3f_card);
      diff3f_params = "{model: " + card.string() + ", elevations: " + std::to_string(opt.views) +
                      ", azimuths: " + std::to_string(opt.views) + ", resolution: " + std::to_string(opt.resolution) +
                      ", normalise: false" + (opt.diff3f_extra.empty() ? "" : ", " + opt.diff3f_extra) + "}";
      std::printf("diff3f_onnx: %s (every decoder map in one pass per shape)\n", diff3f_params.c_str());
    }
    std::printf("\n== methods\n");
    Runner runner(methods, opt.threads, diff3f_params);
    for (const Method* m : runner.usable())
      std::printf("  %-15s %s + %s %s%s%s\n", m->id.c_str(), m->descriptor.c_str(), m->matcher.c_str(),
                  runner.params(*m).c_str(), m->note.empty() ? "" : "  -- ", m->note.c_str());

    std::map<std::string, std::map<std::string, PairResult>> results;  // method → pair label → result
    double geodesic_seconds = 0;
    std::size_t geodesic_sources = 0;
    for (const auto& xname : xs) {
      const Shape x = load_shape(opt.data, xname);
      std::printf("\n== X = %s (%lld vertices, sqrt(area) %.4g)\n", x.name.c_str(),
                  static_cast<long long>(x.mesh.num_vertices()), x.sqrt_area);
      const XGeodesics g = geodesics_for(x, opt.threads, opt.symmetric);
      geodesic_seconds += g.heat.seconds;
      geodesic_sources += g.heat.sources.size();
      std::printf(
          "  geodesics: %zu distinct ground-truth sources, %.2f s (precomputation %.2f s per thread, %d threads, "
          "%.2f ms per source; %.0f MiB of rows)\n",
          g.heat.sources.size(), g.heat.seconds, g.heat.precompute_seconds, opt.threads,
          1e3 * g.heat.solve_seconds * opt.threads / double(g.heat.sources.size()),
          double(g.heat.rows.size()) * sizeof(float) / (1024.0 * 1024.0));
      for (const auto& p : pairs) {
        if (p.x != xname) continue;
        const Shape y = load_shape(opt.data, p.y);
        const bool detail = p.x == "cat0" && p.y == "cat1";
        for (const Method* m : runner.usable()) {
          PairResult r = runner.run(*m, x, y, g, opt.symmetric);
          if (!r.ok) {
            std::printf("  %-15s %s failed: %s\n", m->id.c_str(), r.label.c_str(), r.error.c_str());
          } else {
            std::printf("  %-15s %-20s error %.5f  coverage %.4f", m->id.c_str(), r.label.c_str(),
                        r.accuracy.mean_error, r.accuracy.coverage);
            if (r.symmetric)
              std::printf("  vs mirrored gt %.5f  flipped rows %.3f", r.symmetric->mean_error, r.flipped);
            if (const auto it = r.metrics.find("reversed_area_share"); it != r.metrics.end())
              std::printf("  turned over %.3f%s", it->second,
                          r.metrics.count("orientation_repaired") && r.metrics.at("orientation_repaired") > 0
                              ? " (repaired)"
                          : r.metrics.count("orientation_repair_tried") && r.metrics.at("orientation_repair_tried") > 0
                              ? " (repair rejected)"
                              : "");
            if (const auto it2 = r.metrics.find("turned_over_region_share"); it2 != r.metrics.end())
              std::printf("  region %.3f", it2->second);
            if (const auto it3 = r.metrics.find("intrinsic_distortion"); it3 != r.metrics.end())
              std::printf("  distortion %.4f", it3->second);
            std::printf("  (%.2f s)\n", r.seconds_per_pair());
            for (const auto& line : r.log)  // the orientation check's candidates
              if (line.find("turned-over regions") != std::string::npos)
                std::printf("  %-15s   %s\n", "", line.c_str());
          }
          if (detail && r.ok) print_speed(*m, r);
          results[m->id][r.label] = std::move(r);
        }
        runner.forget_except({x.name});
      }
      runner.forget_except({});
    }
    std::printf("\ngeodesics: %zu sources on %zu X shapes, %.2f s in all\n", geodesic_sources, xs.size(),
                geodesic_seconds);

    // Per method: every pair, then the mean over the pairs that ran.
    std::printf(
        "\n== accuracy per method (error: mean geodesic error / sqrt(area X) over the covered rows; "
        "cover: covered fraction of the ground-truth rows; then the fraction with error <= t)\n");
    struct Summary {
      std::optional<PairResult> cat;
      Accuracy mean, mirrored;
      double seconds = 0;
      std::size_t n = 0;
      std::size_t flipped_pairs = 0;  ///< pairs with more than kFlipRows of their rows closer to the mirror
    };
    std::map<std::string, Summary> summary;
    for (const Method* m : runner.usable()) {
      std::printf("\n %s: %s + %s %s\n", m->id.c_str(), m->descriptor.c_str(), m->matcher.c_str(),
                  runner.params(*m).c_str());
      print_curve_header("pair");
      Summary& s = summary[m->id];
      s.mean.mean_error = s.mirrored.mean_error = 0;
      for (const auto& p : pairs) {
        const auto it = results[m->id].find(p.label());
        if (it == results[m->id].end() || !it->second.ok) {
          std::printf("  %-22s failed\n", p.label().c_str());
          continue;
        }
        const PairResult& r = it->second;
        print_curve_row(r.label, r.accuracy, r.seconds_per_pair());
        if (p.x == "cat0" && p.y == "cat1") s.cat = r;
        ++s.n;
        s.mean.mean_error += r.accuracy.mean_error;
        s.mean.coverage += r.accuracy.coverage;
        for (int i = 0; i < kCurvePoints; ++i) s.mean.curve[std::size_t(i)] += r.accuracy.curve[std::size_t(i)];
        s.seconds += r.seconds_per_pair();
        if (r.flipped > kFlipRows) ++s.flipped_pairs;
        if (r.symmetric) {
          s.mirrored.mean_error += r.symmetric->mean_error;
          s.mirrored.coverage += r.symmetric->coverage;
          for (int i = 0; i < kCurvePoints; ++i) s.mirrored.curve[std::size_t(i)] += r.symmetric->curve[std::size_t(i)];
        }
      }
      if (s.n == 0) continue;
      s.mean.mean_error /= double(s.n);
      s.mean.coverage /= double(s.n);
      for (double& v : s.mean.curve) v /= double(s.n);
      s.seconds /= double(s.n);
      print_curve_row("mean (" + std::to_string(s.n) + " pairs)", s.mean, s.seconds);
      if (opt.symmetric) {
        s.mirrored.mean_error /= double(s.n);
        s.mirrored.coverage /= double(s.n);
        for (double& v : s.mirrored.curve) v /= double(s.n);
        print_curve_row("  vs mirrored gt", s.mirrored, s.seconds);
      }
    }

    std::printf("\n== summary (error / sqrt(area); cover; s/pair = descriptors of both meshes + matcher)\n");
    std::printf("  %-15s %10s %7s  %10s %7s %6s %6s %6s %6s %8s%s\n", "method", "cat0<-cat1", "cover",
                ("mean(" + std::to_string(pairs.size()) + ")").c_str(), "cover", "<=.025", "<=.05", "<=.10", "<=.25",
                "s/pair", opt.symmetric ? "  mirrored-gt error  flip rate" : "");
    for (const Method* m : runner.usable()) {
      const Summary& s = summary[m->id];
      std::printf("  %-15s", m->id.c_str());
      if (s.cat)
        std::printf(" %10.5f %7.4f ", s.cat->accuracy.mean_error, s.cat->accuracy.coverage);
      else
        std::printf(" %10s %7s ", "-", "-");
      if (s.n == 0) {
        std::printf(" %10s\n", "failed");
        continue;
      }
      std::printf(" %10.5f %7.4f %6.3f %6.3f %6.3f %6.3f %8.3f", s.mean.mean_error, s.mean.coverage, s.mean.curve[1],
                  s.mean.curve[2], s.mean.curve[4], s.mean.curve[10], s.seconds);
      if (opt.symmetric)
        std::printf("  %10.5f  %5.3f (%zu/%zu)", s.mirrored.mean_error, double(s.flipped_pairs) / double(s.n),
                    s.flipped_pairs, s.n);
      std::printf("\n");
    }
    if (opt.symmetric)
      std::printf(
          "  flip rate: the fraction of pairs with more than %.0f %% of their ground-truth rows matched closer "
          "to the left/right-mirrored truth than to the truth\n",
          100 * kFlipRows);
    if (listed) print_groups(runner.usable(), pairs, results);
    if (!runner.diff3f_seconds().empty()) {
      double sum = 0;
      for (double t : runner.diff3f_seconds()) sum += t;
      std::printf("  diff3f_onnx: %zu shapes, %.2f s per shape on average\n", runner.diff3f_seconds().size(),
                  sum / double(runner.diff3f_seconds().size()));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "twosq_bench_matching: %s\n", e.what());
    return 1;
  }
  return 0;
}
