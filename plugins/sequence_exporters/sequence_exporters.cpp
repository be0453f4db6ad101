// `ply_sequence` and `obj_sequence` exporters (one library, two types): sample the deformation at
// `frames` evenly spaced times and write frame_0000.<ext> … plus sequence.json, each file atomically. Textured
// OBJ frames share one material and texture (sequence.mtl, sequence_texture.png) written before the first frame.
#include <cstdio>

#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/plugin.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

struct SequenceOptions {
  int frames = 10;
  bool normals = true;
  bool binary = true;  ///< PLY only
};

class SequenceExporter : public WithOptions<Exporter, SequenceOptions> {
 public:
  explicit SequenceExporter(std::string extension) : extension_(std::move(extension)) {}

 private:
  using O = SequenceOptions;
  void declare(OptionSpecs<O>& s) const override {
    s.integer("frames", &O::frames, "number of frames, t = 0 … 1 inclusive").at_least(2).at_most(100000);
    s.boolean("normals", &O::normals, "write per-frame area-weighted vertex normals");
    if (extension_ == "ply") s.boolean("binary", &O::binary, "binary little-endian PLY (false: ascii)");
  }

  std::vector<fs::path> do_write(const ExportInputs& inputs, Context& context) override {
    const Deformation& deformation = *inputs.deformation;
    const Mesh& mesh = *inputs.mesh;
    const O& o = options();
    MeshWriteOptions write_options;
    write_options.normals = o.normals;
    write_options.binary = o.binary;
    std::vector<fs::path> files;
    // OBJ frames of a textured mesh share one material and texture (sequence.mtl, sequence_texture.png).
    const bool shared_texture = extension_ == "obj" && mesh.has_uvs() && !mesh.texture.empty();
    if (shared_texture) {
      write_obj_material(context.output_dir(), "sequence", mesh.texture);
      files.push_back(context.output_dir() / "sequence_texture.png");
      files.push_back(context.output_dir() / "sequence.mtl");
    }
    Mesh frame;  // the mesh without its texture: frames copy positions, not pixels
    frame.triangles = mesh.triangles;
    frame.uvs = mesh.uvs;
    frame.colours = mesh.colours;
    frame.name = mesh.name;
    if (!shared_texture) frame.texture = mesh.texture;
    std::string index = "{\n  \"frames\": [\n";
    // Each frame is written as soon as the deformation produces it: memory stays at one frame.
    deformation.for_each_frame(mesh.vertices, o.frames, [&](Index k, double t, const Points& positions) {
      context.progress("frames", k + 1, o.frames, "");  // frame k is computed
      char name[64];
      std::snprintf(name, sizeof name, "frame_%04d.%s", int(k), extension_.c_str());
      frame.vertices = positions;
      frame.normals = o.normals ? vertex_normals(frame) : Points();
      files.push_back(context.output_dir() / name);
      if (shared_texture)
        write_obj_frame(files.back(), frame, "sequence", write_options);
      else
        write_mesh(files.back(), frame, write_options);
      index += "    {\"file\": \"" + std::string(name) + "\", \"t\": " + std::to_string(t) + "}" +
               (k + 1 < o.frames ? ",\n" : "\n");
    });
    index += "  ]\n}\n";
    files.push_back(context.output_dir() / "sequence.json");
    write_file_atomically(files.back(), index);
    context.metric("frames", double(o.frames));
    return files;
  }

  std::string extension_;
};

class PlySequence final : public SequenceExporter {
 public:
  PlySequence() : SequenceExporter("ply") {}
};
class ObjSequence final : public SequenceExporter {
 public:
  ObjSequence() : SequenceExporter("obj") {}
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("sequence_exporters", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::PlySequence>("ply_sequence", "writes the sequence as frame_0000.ply …");
  r.add<twosq::plugins::ObjSequence>("obj_sequence",
                                     "writes the sequence as frame_0000.obj … (UVs and texture carried through)");
})
