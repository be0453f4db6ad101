// twosquared._core: the stages, the mesh files and run_graph for Python (the public API is python/twosquared).
// Arrays come in as numpy arrays of float32/float64 or int32/int64 in any memory order and are checked before any
// stage sees them; results go out as numpy arrays over the C++ results' own memory (no copy). Every long call
// releases the GIL; a stage's progress reports take it back for the progress callback and for Ctrl-C, which stops
// the stage at its next report (core::Interrupted) and raises KeyboardInterrupt.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "twosq/core/config.hpp"
#include "twosq/core/describe.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/core/loader.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/resources.hpp"
#include "twosq/stage.hpp"
#include "twosq/version.hpp"

namespace py = pybind11;
namespace fs = std::filesystem;
using namespace twosq;

namespace {

// ---- Python's exceptions and the interrupt ---------------------------------------------------------------

PyObject* g_error = nullptr;
PyObject* g_config_error = nullptr;
PyObject* g_input_error = nullptr;
PyObject* g_plugin_error = nullptr;
PyObject* g_run_error = nullptr;

/// The Python exception that stopped a stage (KeyboardInterrupt, or what the progress callback raised), kept from
/// the progress report that saw it to the translator that raises it again, on the same thread.
struct PendingError {
  PyObject *type = nullptr, *value = nullptr, *traceback = nullptr;
};
thread_local PendingError t_pending;

/// Called with the GIL held and a Python error set: keeps it and stops the stage.
[[noreturn]] void interrupt() {
  PyErr_Fetch(&t_pending.type, &t_pending.value, &t_pending.traceback);
  throw core::Interrupted("interrupted");
}

/// Progress of a long call: at most every 50 ms (and at the end of a task) it takes the GIL, runs Python's signal
/// handlers (Ctrl-C) and calls `callback(task, done, total, status)` when one is given.
class Progress {
 public:
  explicit Progress(py::object callback) : callback_(std::move(callback)) {}
  ~Progress() {
    py::gil_scoped_acquire gil;
    callback_ = py::object();
  }
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void operator()(std::string_view task, std::int64_t done, std::int64_t total, std::string_view status) {
    const auto now = std::chrono::steady_clock::now();
    if (done < total && now - last_ < std::chrono::milliseconds(50)) return;
    last_ = now;
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) interrupt();
    if (!callback_.is_none()) {
      try {
        callback_(std::string(task), done, total, std::string(status));
      } catch (py::error_already_set& e) {
        e.restore();
        interrupt();
      }
    }
  }

 private:
  py::object callback_;
  std::chrono::steady_clock::time_point last_{};
};

/// The worker threads of a stage called from Python: set_threads(n), 0 (the default) for all cores as a graph's
/// `run.threads: 0`.
std::atomic<int> g_threads{0};
int call_threads() {
  const int n = g_threads.load();
  return n > 0 ? n : int(std::max(1u, std::thread::hardware_concurrency()));
}

/// A stage's Context for a call from Python: the log and metrics kept for the result, progress as above.
class PyContext final : public Context {
 public:
  PyContext(Progress& progress, fs::path output_dir, std::uint64_t seed)
      : progress_(progress), output_dir_(std::move(output_dir)), seed_(seed) {}
  void log(const std::string& line) override {
    const std::lock_guard<std::mutex> lock(mutex_);
    lines_.push_back(line);
  }
  void metric(const std::string& name, double value) override {
    const std::lock_guard<std::mutex> lock(mutex_);
    metrics_[name] = value;
  }
  std::uint64_t seed() const override { return seed_; }
  int threads() const override { return call_threads(); }
  const fs::path& output_dir() const override { return output_dir_; }
  void progress(std::string_view task, std::int64_t done, std::int64_t total, std::string_view status) override {
    progress_(task, done, total, status);
  }
  py::dict metrics() const {
    py::dict out;
    for (const auto& [name, value] : metrics_) out[py::str(name)] = value;
    return out;
  }
  std::vector<std::string> lines() const { return lines_; }

 private:
  Progress& progress_;
  fs::path output_dir_;
  std::uint64_t seed_;
  std::mutex mutex_;
  std::vector<std::string> lines_;
  std::map<std::string, double> metrics_;
};

void translate(std::exception_ptr p) {
  try {
    if (p) std::rethrow_exception(p);
  } catch (const core::Interrupted&) {
    if (t_pending.type) {
      PyErr_Restore(t_pending.type, t_pending.value, t_pending.traceback);
      t_pending = {};
    } else {
      PyErr_SetNone(PyExc_KeyboardInterrupt);
    }
  } catch (const ConfigError& e) {
    PyErr_SetString(g_config_error, e.what());
  } catch (const InputError& e) {
    PyErr_SetString(g_input_error, e.what());
  } catch (const PluginError& e) {
    PyErr_SetString(g_plugin_error, e.what());
  } catch (const Error& e) {  // RunError, GridRefused, and a stage's own failures
    PyErr_SetString(g_run_error, e.what());
  }
}

// ---- Arrays in -------------------------------------------------------------------------------------------

py::array as_array(const py::handle& value, const std::string& name) {
  if (value.is_none()) throw py::value_error(name + ": expected an array, got None");
  if (py::isinstance<py::array>(value)) return py::reinterpret_borrow<py::array>(value);
  try {
    return py::module_::import("numpy").attr("asarray")(value);
  } catch (py::error_already_set&) {
    throw py::value_error(name + ": expected an array, got " +
                          std::string(py::str(py::type::of(value).attr("__name__"))));
  }
}

std::string shape_text(const py::array& a) {
  std::string out = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) out += (i ? ", " : "") + std::to_string(a.shape(i));
  return out + (a.ndim() == 1 ? ",)" : ")");
}
std::string dtype_text(const py::array& a) { return py::str(a.dtype()); }

/// A (rows, cols) float32/float64 array (rows = -1: any) as doubles, every value finite.
template <class Matrix>
Matrix real_matrix(const py::handle& value, const std::string& name, Index rows, Index cols, const std::string& shape) {
  const py::array a = as_array(value, name);
  const char kind = a.dtype().kind();
  if (kind != 'f' || (a.itemsize() != 4 && a.itemsize() != 8))
    throw py::value_error(name + ": expected float32 or float64 values, got " + dtype_text(a));
  if (a.ndim() != 2 || (rows >= 0 && a.shape(0) != rows) || (cols >= 0 && a.shape(1) != cols) || a.shape(0) == 0 ||
      a.shape(1) == 0)
    throw py::value_error(name + ": expected shape " + shape + ", got " + shape_text(a));
  Matrix out(a.shape(0), a.shape(1));
  auto fill = [&](auto view) {
    for (py::ssize_t i = 0; i < view.shape(0); ++i)
      for (py::ssize_t j = 0; j < view.shape(1); ++j) {
        const double v = double(view(i, j));
        if (!std::isfinite(v))
          throw py::value_error(name + ": row " + std::to_string(i) + " holds " + format_number(v, 6) +
                                " (every value must be finite)");
        out(i, j) = typename Matrix::Scalar(v);
      }
  };
  if (a.itemsize() == 4)
    fill(a.unchecked<float, 2>());
  else
    fill(a.unchecked<double, 2>());
  return out;
}

/// An integer array of `ndim` dimensions (its last of `cols` entries unless -1) as int64 values.
std::vector<std::int64_t> integers(const py::handle& value, const std::string& name, int ndim, Index cols,
                                   const std::string& shape) {
  const py::array array = as_array(value, name);
  const char kind = array.dtype().kind();
  if ((kind != 'i' && kind != 'u') || (array.itemsize() != 4 && array.itemsize() != 8))
    throw py::value_error(name + ": expected int32 or int64 values, got " + dtype_text(array));
  if (array.ndim() != ndim || (cols >= 0 && array.shape(ndim - 1) != cols) || array.shape(0) == 0)
    throw py::value_error(name + ": expected shape " + shape + ", got " + shape_text(array));
  // As int64 (a uint64 above 2^63 - 1 turns negative, which every caller refuses as out of range).
  const py::array flat = py::module_::import("numpy").attr("ascontiguousarray")(array.attr("astype")("int64"));
  const auto* data = static_cast<const std::int64_t*>(flat.data());
  return std::vector<std::int64_t>(data, data + flat.size());
}

Mesh to_mesh(const py::handle& V, const py::handle& F, const std::string& vname, const std::string& fname) {
  Mesh mesh;
  mesh.vertices = real_matrix<Points>(V, vname, -1, 3, "(n, 3)");
  mesh.name = vname;
  const std::vector<std::int64_t> ids = integers(F, fname, 2, 3, "(m, 3)");
  const Index n = mesh.vertices.rows();
  mesh.triangles.resize(Index(ids.size() / 3), 3);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    if (ids[k] < 0 || ids[k] >= n)
      throw py::value_error(fname + ": face " + std::to_string(k / 3) + " has vertex id " + std::to_string(ids[k]) +
                            ", outside [0, " + std::to_string(n - 1) + "] (" + vname + " has " + std::to_string(n) +
                            " rows)");
    mesh.triangles(Index(k / 3), Index(k % 3)) = std::int32_t(ids[k]);
  }
  validate(mesh, vname + "/" + fname);
  return mesh;
}

Features to_features(const py::handle& value, const std::string& name, const Mesh& mesh, const std::string& vname) {
  Features f;
  f.descriptor = "array";
  f.values = real_matrix<FeatureMatrix>(
      value, name, mesh.num_vertices(), -1,
      "(" + std::to_string(mesh.num_vertices()) + ", d) (one row per vertex of " + vname + ")");
  return f;
}

// ---- Parameters: Python values as a config tree ----------------------------------------------------------

ConfigNode scalar_node(std::string text, const Mark& mark, const std::string& path) {
  ConfigNode node;
  node.kind = ConfigNode::Kind::scalar;
  node.scalar = std::move(text);
  node.mark = mark;
  node.path = path;
  return node;
}

ConfigNode to_config(const py::handle& value, const Mark& mark, const std::string& path) {
  ConfigNode node;
  node.mark = mark;
  node.path = path;
  if (value.is_none()) return node;
  if (py::isinstance<py::bool_>(value)) return scalar_node(value.cast<bool>() ? "true" : "false", mark, path);
  if (py::isinstance<py::int_>(value)) return scalar_node(py::str(value), mark, path);
  if (py::isinstance<py::float_>(value)) {
    const double v = value.cast<double>();
    if (std::isnan(v)) return scalar_node(".nan", mark, path);
    if (std::isinf(v)) return scalar_node(v > 0 ? ".inf" : "-.inf", mark, path);
    return scalar_node(py::repr(py::float_(v)), mark, path);  // a numpy float64 as the Python float it is
  }
  if (py::isinstance<py::str>(value)) return scalar_node(value.cast<std::string>(), mark, path);
  if (py::hasattr(value, "__fspath__"))
    return scalar_node(py::str(py::module_::import("os").attr("fspath")(value)), mark, path);
  if (py::isinstance<py::dict>(value)) {
    node.kind = ConfigNode::Kind::map;
    for (const auto& [k, v] : py::reinterpret_borrow<py::dict>(value)) {
      const std::string key = py::str(k);
      ConfigNode child = to_config(v, mark, join_path(path, key));
      child.key_mark = mark;
      node.entries.emplace_back(key, std::move(child));
    }
    return node;
  }
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value) || py::isinstance<py::array>(value)) {
    node.kind = ConfigNode::Kind::sequence;
    std::size_t i = 0;
    for (const auto& item : py::iter(value)) {
      // numpy scalars become Python numbers first
      py::object plain = py::hasattr(item, "item") && !py::isinstance<py::str>(item)
                             ? item.attr("item")()
                             : py::reinterpret_borrow<py::object>(item);
      node.items.push_back(to_config(plain, mark, path + "[" + std::to_string(i++) + "]"));
    }
    return node;
  }
  if (py::hasattr(value, "item")) return to_config(value.attr("item")(), mark, path);  // a numpy scalar
  throw ConfigError(mark, path,
                    "a " + std::string(py::str(py::type::of(value).attr("__name__"))) +
                        " is not a parameter value (accepted: bool, int, float, str, os.PathLike, a list of these)");
}

const core::Registry& registry() {
  static std::unique_ptr<core::Registry> loaded;
  if (!loaded) {
    auto fresh = std::make_unique<core::Registry>();
    std::vector<std::string> warnings;
    core::load_plugins(core::plugin_search_path(), *fresh, core::registry_cache_path(),
                       [&](const std::string& w) { warnings.push_back(w); });
    loaded = std::move(fresh);
    for (const auto& w : warnings)
      if (PyErr_WarnEx(PyExc_RuntimeWarning, ("twosquared: " + w).c_str(), 2) != 0) throw py::error_already_set();
  }
  return *loaded;
}

/// A configured stage of `kind` and type `plugin`, its parameters read from `params` as a node's are; errors at
/// `call` (the Python call, as a file position would be).
std::shared_ptr<Stage> make_stage(StageKind kind, const std::string& plugin, const py::dict& params,
                                  const std::string& call) {
  const Mark mark{call, 0, 0};
  const core::RegisteredType* type = &registry().find(kind, plugin, mark, "plugin");
  const ConfigNode node = to_config(params, mark, "");
  std::shared_ptr<Stage> stage = type->create();
  const Params values(stage->parameters(), &node, "", plugin);
  for (const std::string& w : values.warnings())
    if (PyErr_WarnEx(PyExc_DeprecationWarning, w.c_str(), 3) != 0) throw py::error_already_set();
  stage->configure(values);
  return stage;
}

std::string call_text(const std::string& function, const std::string& plugin) {
  return function + "(plugin='" + plugin + "')";
}

// ---- Arrays out ------------------------------------------------------------------------------------------

template <class Matrix>
py::array owned(Matrix&& m) {
  using M = std::decay_t<Matrix>;
  using T = typename M::Scalar;
  auto* held = new M(std::forward<Matrix>(m));
  py::capsule owner(held, [](void* p) { delete static_cast<M*>(p); });
  return py::array_t<T>({py::ssize_t(held->rows()), py::ssize_t(held->cols())},
                        {py::ssize_t(held->cols() * sizeof(T)), py::ssize_t(sizeof(T))}, held->data(), owner);
}

template <class Vector>
py::array owned_vector(Vector&& v) {
  using V = std::decay_t<Vector>;
  auto* held = new V(std::forward<Vector>(v));
  py::capsule owner(held, [](void* p) { delete static_cast<V*>(p); });
  return py::array_t<typename V::value_type>({py::ssize_t(held->size())}, {py::ssize_t(sizeof(typename V::value_type))},
                                             held->data(), owner);
}

// ---- Matches and deformations ----------------------------------------------------------------------------

/// Correspondences with the sizes of the two meshes, seen per source vertex: target (−1 where none) and confidence.
struct Matches {
  Correspondences pairs;
  Index source_size = 0, target_size = -1;  ///< target_size −1: not known (matches made in Python)
  py::dict metrics;
  std::vector<std::string> log;

  py::array target() const {
    std::vector<std::int64_t> t(std::size_t(source_size), -1);
    std::vector<float> best(std::size_t(source_size), -1.0f);
    for (Index k = 0; k < pairs.size(); ++k) {
      const auto s = std::size_t(pairs.source[k]);
      if (pairs.confidence[k] > best[s]) best[s] = pairs.confidence[k], t[s] = pairs.target[k];
    }
    return owned_vector(std::move(t));
  }
  py::array confidence() const {
    std::vector<float> c(std::size_t(source_size), 0.0f);
    for (Index k = 0; k < pairs.size(); ++k)
      c[std::size_t(pairs.source[k])] = std::max(c[std::size_t(pairs.source[k])], pairs.confidence[k]);
    return owned_vector(std::move(c));
  }
};

Matches matches_from_target(const py::handle& target, const py::handle& confidence, Index target_size) {
  const std::vector<std::int64_t> t = integers(target, "target", 1, -1, "(n,)");
  std::vector<float> c(t.size(), 1.0f);
  if (!confidence.is_none()) {
    const auto m = real_matrix<Eigen::MatrixXd>(
        py::module_::import("numpy").attr("asarray")(confidence).attr("reshape")(-1, 1), "confidence", Index(t.size()),
        1, "(" + std::to_string(t.size()) + ",) (one per entry of target)");
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (m(Index(i), 0) < 0 || m(Index(i), 0) > 1)
        throw py::value_error("confidence: entry " + std::to_string(i) + " is " + format_number(m(Index(i), 0), 6) +
                              ", outside [0, 1]");
      c[i] = float(m(Index(i), 0));
    }
  }
  Matches out;
  out.source_size = Index(t.size());
  out.target_size = target_size;
  std::vector<int> s, d;
  std::vector<float> w;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] == -1) continue;
    if (t[i] < -1 || t[i] > INT32_MAX || (target_size >= 0 && t[i] >= target_size))
      throw py::value_error("target: entry " + std::to_string(i) + " is " + std::to_string(t[i]) +
                            " (accepted: -1 for no match, or a vertex id in [0, " +
                            (target_size >= 0 ? std::to_string(target_size - 1) : std::string("n1 - 1")) + "])");
    s.push_back(int(i)), d.push_back(int(t[i])), w.push_back(c[i]);
  }
  out.pairs.source = Eigen::Map<Eigen::VectorXi>(s.data(), Index(s.size()));
  out.pairs.target = Eigen::Map<Eigen::VectorXi>(d.data(), Index(d.size()));
  out.pairs.confidence = Eigen::Map<Eigen::VectorXf>(w.data(), Index(w.size()));
  return out;
}

/// A deformation with the meshes and matches it was made from (what exporters and metrics also read).
struct PyDeformation {
  std::shared_ptr<Stage> stage;  // keeps the deformer alive as long as its deformation
  std::shared_ptr<const Deformation> deformation;
  Mesh source, target;
  Correspondences correspondences;
  py::dict metrics;
  std::vector<std::string> log;

  py::array positions(const Points& points, double t) const {
    if (!(t >= 0 && t <= 1)) throw py::value_error("t: " + format_number(t, 6) + " is outside [0, 1]");
    Points out;
    {
      py::gil_scoped_release release;
      out = deformation->positions(points, t);
    }
    return owned(std::move(out));
  }
  py::array frames(long long count, const Points& points) const {
    if (count < 2) throw py::value_error("k: " + std::to_string(count) + " frames (accepted: at least 2)");
    if (count > (1 << 20)) throw py::value_error("k: " + std::to_string(count) + " frames (accepted: at most 1048576)");
    const double bytes = double(count) * double(points.rows()) * 3 * sizeof(double);
    check_memory(bytes, "Deformation.frames",
                 std::to_string(count) + " frames of " + std::to_string(points.rows()) + " points");
    py::array_t<double> out({py::ssize_t(count), py::ssize_t(points.rows()), py::ssize_t(3)});
    double* data = out.mutable_data();
    {
      py::gil_scoped_release release;
      deformation->for_each_frame(points, int(count), [&](Index k, double, const Points& p) {
        std::copy(p.data(), p.data() + p.size(), data + k * p.size());
      });
    }
    return out;
  }
};

py::tuple mesh_tuple(Mesh mesh) {
  py::dict extras;
  extras["name"] = mesh.name;
  if (mesh.has_normals()) extras["normals"] = owned(std::move(mesh.normals));
  if (mesh.has_uvs()) extras["uvs"] = owned(std::move(mesh.uvs));
  if (mesh.has_colours()) extras["colours"] = owned(std::move(mesh.colours));
  if (!mesh.texture.empty()) {
    auto* pixels = new std::vector<std::uint8_t>(std::move(mesh.texture.pixels));
    py::capsule owner(pixels, [](void* p) { delete static_cast<std::vector<std::uint8_t>*>(p); });
    const auto w = py::ssize_t(mesh.texture.width), c = py::ssize_t(mesh.texture.channels);
    extras["texture"] = py::array_t<std::uint8_t>({py::ssize_t(mesh.texture.height), w, c}, {w * c, c, py::ssize_t(1)},
                                                  pixels->data(), owner);
  }
  return py::make_tuple(owned(std::move(mesh.vertices)), owned(std::move(mesh.triangles)), extras);
}

// ---- The calls -------------------------------------------------------------------------------------------

py::tuple describe(const py::handle& V, const py::handle& F, const std::string& plugin, const py::dict& params,
                   std::uint64_t seed, const py::object& progress) {
  const auto stage = make_stage(StageKind::descriptor, plugin, params, call_text("describe", plugin));
  const Mesh mesh = to_mesh(V, F, "V", "F");
  Progress report(progress);
  PyContext context(report, {}, seed);
  Features features;
  {
    py::gil_scoped_release release;
    features = static_cast<Descriptor&>(*stage).describe(mesh, context);
  }
  return py::make_tuple(owned(std::move(features.values)), context.lines());
}

Matches match(const py::handle& V0, const py::handle& F0, const py::handle& V1, const py::handle& F1,
              const py::handle& features0, const py::handle& features1, const std::string& plugin,
              const py::dict& params, std::uint64_t seed, const py::object& progress) {
  const auto stage = make_stage(StageKind::matcher, plugin, params, call_text("match", plugin));
  auto& matcher = static_cast<Matcher&>(*stage);
  const Mesh source = to_mesh(V0, F0, "V0", "F0"), target = to_mesh(V1, F1, "V1", "F1");
  if (features0.is_none() != features1.is_none())
    throw py::value_error(std::string(features0.is_none() ? "features0" : "features1") +
                          ": None while the other is given (give features for both meshes or for neither)");
  std::optional<Features> f0, f1;
  if (!features0.is_none()) {
    f0 = to_features(features0, "features0", source, "V0");
    f1 = to_features(features1, "features1", target, "V1");
    if (f0->dimension() != f1->dimension())
      throw py::value_error("features1: expected " + std::to_string(f0->dimension()) + " columns (as features0), got " +
                            std::to_string(f1->dimension()));
  } else if (matcher.needs_features()) {
    throw py::value_error("features0, features1: the matcher '" + plugin +
                          "' needs features of both meshes (e.g. twosquared.describe(V, F, plugin='shot'))");
  }
  Progress report(progress);
  PyContext context(report, {}, seed);
  Matches out;
  {
    py::gil_scoped_release release;
    out.pairs = matcher.match(source, target, f0 ? &*f0 : nullptr, f1 ? &*f1 : nullptr, context);
  }
  out.source_size = source.num_vertices();
  out.target_size = target.num_vertices();
  out.metrics = context.metrics();
  out.log = context.lines();
  return out;
}

PyDeformation deform(const py::handle& V0, const py::handle& F0, const py::handle& V1, const py::handle& F1,
                     const Matches& matches, const std::string& plugin, const py::dict& params, std::uint64_t seed,
                     const std::string& output_dir, const py::object& progress) {
  PyDeformation out;
  out.stage = make_stage(StageKind::deformer, plugin, params, call_text("deform", plugin));
  out.source = to_mesh(V0, F0, "V0", "F0");
  out.target = to_mesh(V1, F1, "V1", "F1");
  if (matches.source_size != out.source.num_vertices())
    throw py::value_error("matches: made for " + std::to_string(matches.source_size) + " source vertices, V0 has " +
                          std::to_string(out.source.num_vertices()));
  if (matches.target_size >= 0 && matches.target_size != out.target.num_vertices())
    throw py::value_error("matches: made for " + std::to_string(matches.target_size) + " target vertices, V1 has " +
                          std::to_string(out.target.num_vertices()));
  out.correspondences = matches.pairs;
  validate(out.correspondences, out.source.num_vertices(), out.target.num_vertices(), "matches");
  Progress report(progress);
  PyContext context(report, output_dir, seed);
  {
    py::gil_scoped_release release;
    out.deformation = static_cast<Deformer&>(*out.stage).deform(out.source, out.target, out.correspondences, context);
  }
  out.metrics = context.metrics();
  out.log = context.lines();
  return out;
}

py::tuple evaluate(const std::string& plugin, const py::dict& params, const PyDeformation* deformation,
                   const py::handle& V0, const py::handle& F0, const py::handle& V1, const py::handle& F1,
                   const Matches* matches, std::uint64_t seed, const py::object& progress) {
  const auto stage = make_stage(StageKind::metric, plugin, params, call_text("metric", plugin));
  std::optional<Mesh> source, target;
  if (!V0.is_none() || !F0.is_none()) source = to_mesh(V0, F0, "V0", "F0");
  if (!V1.is_none() || !F1.is_none()) target = to_mesh(V1, F1, "V1", "F1");
  MetricInputs inputs;
  if (deformation) {
    inputs.deformation = deformation->deformation.get();
    inputs.source = &deformation->source;
    inputs.target = &deformation->target;
    inputs.correspondences = &deformation->correspondences;
  }
  if (source) inputs.source = &*source;
  if (target) inputs.target = &*target;
  if (matches) inputs.correspondences = &matches->pairs;
  auto& m = static_cast<Metric&>(*stage);
  for (const std::string_view need : m.needs()) {
    const bool given = need == port::deformation ? inputs.deformation != nullptr
                       : need == port::source    ? inputs.source != nullptr
                       : need == port::target    ? inputs.target != nullptr
                                                 : inputs.correspondences != nullptr;
    if (!given) {
      const std::string what = need == port::deformation ? "deformation"
                               : need == port::source    ? "V0, F0 (or deformation)"
                               : need == port::target    ? "V1, F1 (or deformation)"
                                                         : "matches (or deformation)";
      throw py::value_error(what + ": the metric '" + plugin + "' needs its " + std::string(need));
    }
  }
  Progress report(progress);
  PyContext context(report, {}, seed);
  Evaluation e;
  {
    py::gil_scoped_release release;
    e = m.evaluate(inputs, context);
  }
  py::dict per_frame;
  for (auto& [name, series] : e.per_frame) per_frame[py::str(name)] = owned_vector(std::move(series));
  return py::make_tuple(e.summary, owned_vector(std::move(e.times)), per_frame, context.lines());
}

/// A folder argument that exists must be a directory (as twosq run's --out).
void require_directory(const std::string& path, const std::string& name) {
  if (path.empty()) throw py::value_error(name + ": is empty (it names a folder)");
  if (std::error_code ec; fs::exists(path, ec) && !fs::is_directory(path, ec))
    throw py::value_error(name + ": " + path + " is " + file_kind(path) + ", not a directory");
}

py::tuple export_deformation(const PyDeformation& deformation, const std::string& out, const std::string& plugin,
                             const py::dict& params, const py::handle& V, const py::handle& F, std::uint64_t seed,
                             const py::object& progress) {
  const auto stage = make_stage(StageKind::exporter, plugin, params, call_text("export", plugin));
  std::optional<Mesh> mesh;
  if (!V.is_none() || !F.is_none()) mesh = to_mesh(V, F, "V", "F");
  ExportInputs inputs;
  inputs.deformation = deformation.deformation.get();
  inputs.mesh = mesh ? &*mesh : &deformation.source;
  inputs.source = &deformation.source;
  inputs.target = &deformation.target;
  inputs.correspondences = &deformation.correspondences;
  require_directory(out, "out");
  fs::create_directories(out);
  Progress report(progress);
  PyContext context(report, out, seed);
  std::vector<fs::path> files;
  {
    py::gil_scoped_release release;
    files = static_cast<Exporter&>(*stage).write(inputs, context);
  }
  std::vector<std::string> names;
  for (const auto& f : files) names.push_back(f.string());
  return py::make_tuple(names, context.lines());
}

/// run_graph on a YAML file or a dict; returns the run's report as a dict.
py::dict run(const py::handle& graph, const std::string& out, const std::vector<std::string>& overrides,
             const std::string& existing, const std::string& cache, const py::object& progress) {
  ConfigNode root;
  if (py::isinstance<py::dict>(graph)) {
    root = to_config(graph, Mark{"<graph>", 0, 0}, "");
  } else {
    root = core::load_config(py::str(py::module_::import("os").attr("fspath")(graph)).cast<std::string>());
  }
  for (const auto& o : overrides) core::apply_override(root, o);
  core::Graph built = core::build_graph(root, registry());
  for (const std::string& w : built.warnings)
    if (PyErr_WarnEx(PyExc_DeprecationWarning, w.c_str(), 2) != 0) throw py::error_already_set();
  require_directory(out, "out");
  if (!cache.empty()) require_directory(cache, "cache");
  Progress report(progress);
  core::RunOptions options;
  options.out = out;
  options.overrides = overrides;
  options.existing = existing == "resume"      ? core::ExistingRun::resume
                     : existing == "overwrite" ? core::ExistingRun::overwrite
                                               : core::ExistingRun::refuse;
  options.cache = cache;
  options.on_progress = [&](std::string_view node, std::string_view task, std::int64_t done, std::int64_t total,
                            std::string_view status) {
    report(std::string(node) + ": " + std::string(task), done, total, status);
  };
  core::RunReport result;
  {
    py::gil_scoped_release release;
    result = core::run_graph(built, options);
  }
  py::list nodes;
  for (const auto& n : result.nodes) {
    const core::Node& node = built.node(n.id);
    py::list files;
    for (const auto& f : n.files) files.append(f.string());
    py::dict d;
    d["id"] = n.id;
    d["kind"] = std::string(to_string(node.kind));
    d["plugin"] = node.plugin;
    d["resumed"] = n.resumed;
    d["cached"] = n.cached;
    d["wall_seconds"] = n.wall_seconds;
    d["files"] = files;
    nodes.append(d);
  }
  py::dict d;
  d["nodes"] = nodes;
  d["wall_seconds"] = result.wall_seconds;
  return d;
}

/// The nodes of a run's config.yaml: id -> {kind, plugin, inputs: {port: node}}.
py::dict graph_nodes(const std::string& path) {
  const ConfigNode root = core::parse_yaml_file(path);
  const ConfigNode* nodes = root.find("nodes");
  if (!nodes || !nodes->is_map()) throw InputError(path + ": has no map of nodes (is it a run's config.yaml?)");
  py::dict out;
  for (const auto& [id, node] : nodes->entries) {
    const ConfigNode* stage = node.find("stage");
    const ConfigNode* plugin = node.find("plugin");
    py::dict inputs;
    if (const ConfigNode* in = node.find("inputs"); in && in->is_map())
      for (const auto& [port, from] : in->entries) inputs[py::str(port)] = from.scalar;
    py::dict d;
    d["kind"] = stage ? stage->scalar : std::string();
    d["plugin"] = plugin ? plugin->scalar : std::string();
    d["inputs"] = inputs;
    out[py::str(id)] = d;
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "twosquared's C++ core (use the twosquared package)";
  g_error = PyErr_NewExceptionWithDoc("twosquared.Error", "Every error twosquared raises for what a user did.",
                                      PyExc_Exception, nullptr);
  const py::tuple config_bases = py::make_tuple(py::handle(g_error), py::handle(PyExc_ValueError));
  const py::tuple runtime_bases = py::make_tuple(py::handle(g_error), py::handle(PyExc_RuntimeError));
  g_config_error =
      PyErr_NewExceptionWithDoc("twosquared.ConfigError",
                                "A parameter, graph or option that cannot be used, found before anything "
                                "runs; the text names where (file:line:col or the call) and what is accepted.",
                                config_bases.ptr(), nullptr);
  g_input_error = PyErr_NewExceptionWithDoc("twosquared.InputError",
                                            "Bad data: an unreadable or malformed file, an empty mesh, sizes that do "
                                            "not agree.",
                                            config_bases.ptr(), nullptr);
  g_plugin_error = PyErr_NewExceptionWithDoc("twosquared.PluginError", "A plugin library that cannot be loaded.",
                                             runtime_bases.ptr(), nullptr);
  g_run_error = PyErr_NewExceptionWithDoc("twosquared.RunError", "A stage or a run that failed while running.",
                                          runtime_bases.ptr(), nullptr);
  m.attr("Error") = py::handle(g_error);
  m.attr("ConfigError") = py::handle(g_config_error);
  m.attr("InputError") = py::handle(g_input_error);
  m.attr("PluginError") = py::handle(g_plugin_error);
  m.attr("RunError") = py::handle(g_run_error);
  py::register_exception_translator(translate);

  m.attr("__version__") = TWOSQ_SDK_VERSION;
  m.def("plugins", [] {
    std::vector<std::string> out;
    for (const auto* t : registry().all()) out.push_back(core::describe_json(*t));
    return out;
  });
  m.def("plugin_search_path", [] {
    std::vector<std::string> out;
    for (const auto& p : core::plugin_search_path()) out.push_back(p.string());
    return out;
  });
  m.def("load_types", [](const std::vector<std::string>& names) {  // loads their libraries now, as a graph's build does
    for (const auto& name : names) {
      const core::RegisteredType* type = registry().find(name);
      if (!type) throw py::value_error("no plugin type '" + name + "'");
      type->create();
    }
  });
  m.def("twosq_executable", [] { return core::twosq_executable().string(); });
  m.def("max_threads", &max_threads);
  m.def("set_threads", [](int n) {
    if (n < 0 || n > max_threads())
      throw py::value_error("threads: " + std::to_string(n) + " is outside [0, " + std::to_string(max_threads()) +
                            "] (0: all cores; at most 4 × the cores)");
    g_threads = n;
  });
  m.def("threads", &call_threads);

  py::class_<Matches>(m, "Matches")
      .def(py::init([](const py::handle& target, const py::handle& confidence, Index target_size) {
             return matches_from_target(target, confidence, target_size);
           }),
           py::arg("target"), py::arg("confidence") = py::none(), py::arg("target_size") = -1)
      .def_property_readonly("target", &Matches::target)
      .def_property_readonly("confidence", &Matches::confidence)
      .def_property_readonly("pairs",
                             [](const Matches& m) {
                               Eigen::Matrix<std::int64_t, Eigen::Dynamic, 2, Eigen::RowMajor> p(m.pairs.size(), 2);
                               p.col(0) = m.pairs.source.cast<std::int64_t>();
                               p.col(1) = m.pairs.target.cast<std::int64_t>();
                               return owned(std::move(p));
                             })
      .def_property_readonly("pair_confidence",
                             [](const Matches& m) { return owned(Eigen::MatrixXf(m.pairs.confidence)); })
      .def_property_readonly("direction", [](const Matches& m) { return std::string(to_string(m.pairs.direction)); })
      .def_property_readonly("source_size", [](const Matches& m) { return m.source_size; })
      .def_property_readonly(
          "target_size",
          [](const Matches& m) { return m.target_size < 0 ? py::object(py::none()) : py::int_(m.target_size); })
      .def_readonly("metrics", &Matches::metrics)
      .def_readonly("log", &Matches::log)
      .def("__len__", [](const Matches& m) { return m.source_size; });

  py::class_<PyDeformation>(m, "Deformation")
      .def("positions", [](const PyDeformation& d, const py::handle& points,
                           double t) { return d.positions(real_matrix<Points>(points, "points", -1, 3, "(n, 3)"), t); })
      .def("at", [](const PyDeformation& d, double t) { return d.positions(d.source.vertices, t); })
      .def("frames", [](const PyDeformation& d, long long k) { return d.frames(k, d.source.vertices); })
      .def("frames_of", [](const PyDeformation& d, const py::handle& points,
                           long long k) { return d.frames(k, real_matrix<Points>(points, "points", -1, 3, "(n, 3)")); })
      .def_property_readonly("source", [](const PyDeformation& d) { return mesh_tuple(d.source); })
      .def_property_readonly("target", [](const PyDeformation& d) { return mesh_tuple(d.target); })
      .def_property_readonly("matches",
                             [](const PyDeformation& d) {
                               Matches m;
                               m.pairs = d.correspondences;
                               m.source_size = d.source.num_vertices();
                               m.target_size = d.target.num_vertices();
                               return m;
                             })
      .def_readonly("metrics", &PyDeformation::metrics)
      .def_readonly("log", &PyDeformation::log);

  m.def("describe", &describe);
  m.def("match", &match);
  m.def("deform", &deform);
  m.def("metric", [](const std::string& plugin, const py::dict& params, const PyDeformation* deformation,
                     const py::handle& V0, const py::handle& F0, const py::handle& V1, const py::handle& F1,
                     const Matches* matches, std::uint64_t seed, const py::object& progress) {
    return evaluate(plugin, params, deformation, V0, F0, V1, F1, matches, seed, progress);
  });
  m.def("export", &export_deformation);
  m.def("run", &run);
  m.def("graph_nodes", &graph_nodes);
  m.def("read_mesh", [](const std::string& path) {
    Mesh mesh;
    {
      py::gil_scoped_release release;
      mesh = twosq::read_mesh(path);
      validate(mesh, path);
    }
    return mesh_tuple(std::move(mesh));
  });
  m.def("write_mesh", [](const std::string& path, const py::handle& V, const py::handle& F, const py::handle& normals,
                         const py::handle& uvs, const py::handle& colours, bool binary) {
    Mesh mesh = to_mesh(V, F, "V", "F");
    const Index n = mesh.num_vertices();
    if (!normals.is_none())
      mesh.normals = real_matrix<Points>(normals, "normals", n, 3, "(" + std::to_string(n) + ", 3)");
    if (!uvs.is_none()) mesh.uvs = real_matrix<UVs>(uvs, "uvs", n, 2, "(" + std::to_string(n) + ", 2)");
    if (!colours.is_none())
      mesh.colours = real_matrix<Points>(colours, "colours", n, 3, "(" + std::to_string(n) + ", 3)");
    validate(mesh, path);
    MeshWriteOptions options;
    options.binary = binary;
    py::gil_scoped_release release;
    twosq::write_mesh(path, mesh, options);
  });
  m.def("read_correspondences", [](const std::string& path, Index source_size, Index target_size) {
    Matches m;
    m.pairs = read_correspondences_csv(path);
    m.source_size = source_size;
    m.target_size = target_size;
    validate(m.pairs, source_size, target_size < 0 ? INT32_MAX : target_size, path);
    return m;
  });
}
