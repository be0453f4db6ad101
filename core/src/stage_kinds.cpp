#include "stage_kinds.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"

namespace fs = std::filesystem;

namespace twosq::core::kinds {

namespace {

template <class T>
const T& input(const Outputs& outputs, const Node& node, std::string_view port) {
  return std::get<T>(outputs.at(node.inputs.at(std::string(port))));
}

bool connected(const Node& node, std::string_view port) { return node.inputs.count(std::string(port)) > 0; }

// ---- needs: the optional inputs a configured stage needs ---------------------------------------------------

bool needs_nothing(const Node&, const Port&) { return false; }

/// A matcher's features: as its options say.
bool matcher_needs(const Node& node, const Port& p) {
  return static_cast<const Matcher&>(*node.stage).needs_features() &&
         (p.name == port::source_features || p.name == port::target_features);
}

/// A metric's: as its needs() say, where source, target and correspondences also come through a connected
/// deformation.
bool metric_needs(const Node& node, const Port& p) {
  const auto needs = static_cast<const Metric&>(*node.stage).needs();
  return std::find(needs.begin(), needs.end(), p.name) != needs.end() &&
         (p.name == port::deformation || !connected(node, port::deformation));
}

// ---- run: the stage called on its inputs -------------------------------------------------------------------

Output generate(Node& node, const Graph&, const Outputs&, Context& context, NodeReport&) {
  return static_cast<Generator&>(*node.stage).generate(context);
}

Output describe(Node& node, const Graph&, const Outputs& outputs, Context& context, NodeReport&) {
  return static_cast<Descriptor&>(*node.stage).describe(input<Mesh>(outputs, node, port::mesh), context);
}

Output match(Node& node, const Graph&, const Outputs& outputs, Context& context, NodeReport&) {
  auto features = [&](std::string_view p) -> const Features* {
    return connected(node, p) ? &input<Features>(outputs, node, p) : nullptr;
  };
  return static_cast<Matcher&>(*node.stage)
      .match(input<Mesh>(outputs, node, port::source), input<Mesh>(outputs, node, port::target),
             features(port::source_features), features(port::target_features), context);
}

Output deform(Node& node, const Graph&, const Outputs& outputs, Context& context, NodeReport&) {
  return static_cast<Deformer&>(*node.stage)
      .deform(input<Mesh>(outputs, node, port::source), input<Mesh>(outputs, node, port::target),
              input<Correspondences>(outputs, node, port::correspondences), context);
}

Output write_frames(Node& node, const Graph& graph, const Outputs& outputs, Context& context, NodeReport& report) {
  const std::string& deformer_id = node.inputs.at(std::string(port::deformation));
  const Node& deformer = graph.node(deformer_id);
  // The mesh to move: the exporter's own `mesh` input, else the deformer's source.
  const Mesh& mesh = connected(node, port::mesh) ? input<Mesh>(outputs, node, port::mesh)
                                                 : input<Mesh>(outputs, deformer, port::source);
  ExportInputs in;
  in.deformation = std::get<std::shared_ptr<const Deformation>>(outputs.at(deformer_id)).get();
  in.mesh = &mesh;
  in.source = &input<Mesh>(outputs, deformer, port::source);
  in.target = &input<Mesh>(outputs, deformer, port::target);
  in.correspondences = &input<Correspondences>(outputs, deformer, port::correspondences);
  report.files = static_cast<Exporter&>(*node.stage).write(in, context);
  return Output();
}

Output evaluate(Node& node, const Graph& graph, const Outputs& outputs, Context& context, NodeReport&) {
  // Source, target and correspondences: the node's own inputs, else its deformer's.
  const auto d = node.inputs.find(std::string(port::deformation));
  const Node* deformer = d != node.inputs.end() ? &graph.node(d->second) : nullptr;
  auto from = [&]<class T>(std::string_view p) -> const T* {
    if (connected(node, p)) return &input<T>(outputs, node, p);
    return deformer ? &input<T>(outputs, *deformer, p) : nullptr;
  };
  MetricInputs in;
  if (deformer) in.deformation = std::get<std::shared_ptr<const Deformation>>(outputs.at(d->second)).get();
  in.source = from.operator()<Mesh>(port::source);
  in.target = from.operator()<Mesh>(port::target);
  in.correspondences = from.operator()<Correspondences>(port::correspondences);
  Evaluation e = static_cast<Metric&>(*node.stage).evaluate(in, context);
  for (const auto& [name, value] : e.summary) context.metric(name, value);
  return Output(std::move(e));
}

// ---- the files outputs are kept in -------------------------------------------------------------------------

void write_mesh_file(const fs::path& file, const Output& o) { write_mesh(file, std::get<Mesh>(o)); }
void write_features(const fs::path& file, const Output& o) { write_npy(file, std::get<Features>(o).values); }
void write_correspondences(const fs::path& file, const Output& o) {
  write_correspondences_csv(file, std::get<Correspondences>(o));
}
void write_evaluation(const fs::path& file, const Output& o) {
  const auto& e = std::get<Evaluation>(o);
  const nlohmann::json j = {{"summary", e.summary}, {"times", e.times}, {"per_frame", e.per_frame}};
  write_file_atomically(file, j.dump(2) + "\n");
}

Output read_features(const fs::path& file, std::string descriptor) {
  Features f;
  f.descriptor = std::move(descriptor);
  f.values = read_npy(file);
  return Output(std::move(f));
}
Output read_correspondences(const fs::path& file, std::string) { return Output(read_correspondences_csv(file)); }

}  // namespace

const KindRules& rules(StageKind kind) {
  // Generators are recomputed on resume (cheap, and their meshes carry more than mesh.ply keeps); deformers have
  // no file form yet; a metric's deformer is recomputed, so is it (cheap beside the deformer).
  static const KindRules table[] = {
      {StageKind::generator, input_ports(StageKind::generator), "mesh.ply", Resume::recompute, false, true,
       needs_nothing, generate, write_mesh_file, nullptr},
      {StageKind::descriptor, input_ports(StageKind::descriptor), "features.npy", Resume::read_back, true, false,
       needs_nothing, describe, write_features, read_features},
      {StageKind::matcher, input_ports(StageKind::matcher), "correspondences.csv", Resume::read_back, true, false,
       matcher_needs, match, write_correspondences, read_correspondences},
      {StageKind::deformer, input_ports(StageKind::deformer), "", Resume::recompute, false, false, needs_nothing,
       deform, nullptr, nullptr},
      {StageKind::exporter, input_ports(StageKind::exporter), "", Resume::skip, false, false, needs_nothing,
       write_frames, nullptr, nullptr},
      {StageKind::metric, input_ports(StageKind::metric), "evaluation.json", Resume::recompute, false, false,
       metric_needs, evaluate, write_evaluation, nullptr},
  };
  for (const KindRules& r : table)
    if (r.kind == kind) return r;
  throw std::logic_error("twosq core: no rules for stage kind " + std::string(to_string(kind)));
}

}  // namespace twosq::core::kinds
