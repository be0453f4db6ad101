#include "twosq/stage.hpp"

#include "twosq/error.hpp"
#include "twosq/plugin.hpp"

namespace twosq {

const std::vector<StageKind>& all_stage_kinds() {
  static const std::vector<StageKind> kinds = {StageKind::generator, StageKind::descriptor, StageKind::matcher,
                                               StageKind::deformer,  StageKind::exporter,   StageKind::metric};
  return kinds;
}

const std::vector<Port>& input_ports(StageKind kind) {
  static const std::vector<Port> none;
  static const std::vector<Port> descriptor = {{port::mesh, StageKind::generator, true, "the mesh to describe"}};
  static const std::vector<Port> matcher = {
      {port::source, StageKind::generator, true, "source mesh"},
      {port::target, StageKind::generator, true, "target mesh"},
      {port::source_features, StageKind::descriptor, false, "features of the source mesh"},
      {port::target_features, StageKind::descriptor, false, "features of the target mesh"}};
  static const std::vector<Port> deformer = {
      {port::source, StageKind::generator, true, "source mesh S0"},
      {port::target, StageKind::generator, true, "target mesh S1"},
      {port::correspondences, StageKind::matcher, true, "matches from source to target"}};
  static const std::vector<Port> exporter = {
      {port::deformation, StageKind::deformer, true, "the deformation to export"},
      {port::mesh, StageKind::generator, false, "mesh to move (default: the deformer's source)"}};
  static const std::vector<Port> metric = {
      {port::deformation, StageKind::deformer, false, "the deformation to evaluate"},
      {port::source, StageKind::generator, false, "the mesh it moves (default: the deformer's source)"},
      {port::target, StageKind::generator, false, "the target mesh (default: the deformer's target)"},
      {port::correspondences, StageKind::matcher, false, "matches to evaluate (default: the deformer's)"}};
  switch (kind) {
    case StageKind::generator:
      return none;
    case StageKind::descriptor:
      return descriptor;
    case StageKind::matcher:
      return matcher;
    case StageKind::deformer:
      return deformer;
    case StageKind::exporter:
      return exporter;
    case StageKind::metric:
      return metric;
  }
  return none;
}

Context::~Context() = default;
void Context::progress(std::string_view, std::int64_t, std::int64_t, std::string_view) {}
Registrar::~Registrar() = default;

BasicContext::BasicContext(std::filesystem::path output_dir, std::uint64_t seed, int threads)
    : output_dir_(std::move(output_dir)), seed_(seed), threads_(threads) {}
void BasicContext::log(const std::string& line) { lines_.push_back(line); }
void BasicContext::metric(const std::string& name, double value) { metrics_[name] = value; }
void BasicContext::progress(std::string_view task, std::int64_t done, std::int64_t total, std::string_view status) {
  progress_.push_back({std::string(task), done, total, std::string(status)});
}

Stage::~Stage() = default;
Generator::~Generator() = default;
Descriptor::~Descriptor() = default;
Matcher::~Matcher() = default;
Deformer::~Deformer() = default;
Exporter::~Exporter() = default;
Metric::~Metric() = default;

void Stage::configure(const Params& params) {
  if (configured_) throw Error(params.owner() + ": configure() called twice");
  do_configure(params);
  configured_ = true;
}

void Stage::require_configured() const {
  if (!configured_) throw Error(std::string(to_string(kind())) + " used before configure()");
}

Mesh Generator::generate(Context& context) {
  require_configured();
  Mesh mesh = do_generate(context);
  validate(mesh, mesh.name.empty() ? "generated mesh" : mesh.name);
  return mesh;
}

Features Descriptor::describe(const Mesh& mesh, Context& context) {
  require_configured();
  validate(mesh, mesh.name.empty() ? "descriptor input" : mesh.name);
  Features f = do_describe(mesh, context);
  validate(f, mesh.num_vertices(), "descriptor '" + f.descriptor + "' output");
  return f;
}

Correspondences Matcher::match(const Mesh& source, const Mesh& target, const Features* source_features,
                               const Features* target_features, Context& context) {
  require_configured();
  validate(source, source.name.empty() ? "source mesh" : source.name);
  validate(target, target.name.empty() ? "target mesh" : target.name);
  if (needs_features() && (!source_features || !target_features))
    throw InputError("matcher needs source and target features");
  if (source_features) validate(*source_features, source.num_vertices(), "source features");
  if (target_features) validate(*target_features, target.num_vertices(), "target features");
  if (source_features && target_features) {
    if (source_features->dimension() != target_features->dimension())
      throw InputError("source and target features differ in dimension: " +
                       std::to_string(source_features->dimension()) + " ('" + source_features->descriptor + "') vs " +
                       std::to_string(target_features->dimension()) + " ('" + target_features->descriptor + "')");
    if (source_features->descriptor != target_features->descriptor)
      throw InputError("source and target features come from different descriptors: '" + source_features->descriptor +
                       "' vs '" + target_features->descriptor + "'");
  }
  Correspondences c = do_match(source, target, source_features, target_features, context);
  validate(c, source.num_vertices(), target.num_vertices(), "matcher output");
  return c;
}

std::shared_ptr<const Deformation> Deformer::deform(const Mesh& source, const Mesh& target,
                                                    const Correspondences& correspondences, Context& context) {
  require_configured();
  validate(source, source.name.empty() ? "source mesh" : source.name);
  validate(target, target.name.empty() ? "target mesh" : target.name);
  validate(correspondences, source.num_vertices(), target.num_vertices(), "correspondences");
  if (correspondences.size() == 0) throw InputError("deformer received no correspondences");
  auto d = do_deform(source, target, correspondences, context);
  if (!d) throw Error("deformer returned no deformation");
  return d;
}

std::vector<std::filesystem::path> Exporter::write(const ExportInputs& inputs, Context& context) {
  require_configured();
  if (!inputs.deformation) throw InputError("exporter: no deformation given");
  if (!inputs.mesh) throw InputError("exporter: no mesh given");
  validate(*inputs.mesh, inputs.mesh->name.empty() ? "exported mesh" : inputs.mesh->name);
  for (const Mesh* m : {inputs.source, inputs.target})
    if (m) validate(*m, m->name.empty() ? "exporter input" : m->name);
  if (inputs.correspondences && inputs.source && inputs.target)
    validate(*inputs.correspondences, inputs.source->num_vertices(), inputs.target->num_vertices(),
             "exporter input correspondences");
  return do_write(inputs, context);
}

std::vector<std::filesystem::path> Exporter::write(const Deformation& deformation, const Mesh& mesh, Context& context) {
  ExportInputs inputs;
  inputs.deformation = &deformation;
  inputs.mesh = &mesh;
  return write(inputs, context);
}

Evaluation Metric::evaluate(const MetricInputs& inputs, Context& context) {
  require_configured();
  for (std::string_view p : needs()) {
    const bool given = p == port::deformation ? inputs.deformation != nullptr
                       : p == port::source    ? inputs.source != nullptr
                       : p == port::target    ? inputs.target != nullptr
                                              : inputs.correspondences != nullptr;
    if (!given) throw InputError("metric: its input '" + std::string(p) + "' is not given");
  }
  for (const Mesh* m : {inputs.source, inputs.target})
    if (m) validate(*m, m->name.empty() ? "metric input" : m->name);
  if (inputs.correspondences && inputs.source && inputs.target)
    validate(*inputs.correspondences, inputs.source->num_vertices(), inputs.target->num_vertices(),
             "metric input correspondences");
  Evaluation e = do_evaluate(inputs, context);
  for (const auto& [name, value] : e.summary)
    if (!std::isfinite(value)) throw RunError("metric: its figure '" + name + "' is not finite");
  for (double t : e.times)
    if (!std::isfinite(t)) throw RunError("metric: a frame time is not finite");
  for (const auto& [name, series] : e.per_frame) {
    if (series.size() != e.times.size())
      throw RunError("metric: its series '" + name + "' has " + std::to_string(series.size()) + " values for " +
                     std::to_string(e.times.size()) + " frame times");
    for (double v : series)
      if (!std::isfinite(v)) throw RunError("metric: its series '" + name + "' has a value that is not finite");
  }
  return e;
}

}  // namespace twosq
