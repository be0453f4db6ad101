// What the hostile-input tests share: a scratch folder per test and `twosq` run in it.
#pragma once
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "../test_support.hpp"

namespace twosq::hostile {

namespace fs = std::filesystem;
using twosq::test::quote;
using twosq::test::Result;

class Hostile : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = twosq::test::scratch_dir("hostile"); }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path write(const std::string& name, const std::string& content) const {
    std::ofstream(dir_ / name, std::ios::binary) << content;
    return dir_ / name;
  }
  /// `twosq <args>` in the scratch folder, with its own registry cache and `environment` (env's options and
  /// NAME=value words).
  Result twosq(const std::string& args, const std::string& environment = "-u TWOSQ_PLUGIN_PATH") const {
    return twosq::test::run_in(dir_, quote(TWOSQ_EXE) + " " + args,
                               environment + " TWOSQ_REGISTRY_CACHE=" + quote((dir_ / ".registry.json").string()));
  }

  fs::path dir_;
};

/// A tetrahedron and a moved copy, and a whole pipeline over them (lines as in the golden CLI tests).
inline const char* kTetrahedron = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
inline const char* kTetrahedronMoved =
    "OFF\n4 4 0\n2 0.5 -1\n3 0.5 -1\n2 1.5 -1\n2 0.5 0\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
inline std::string pipeline(const std::string& source = "tet.off", const std::string& target = "tet_moved.off",
                            int frames = 3) {
  return "nodes:\n"
         "  load0: {stage: generator, plugin: mesh_file, params: {path: " +
         source +
         "}}\n"
         "  load1: {stage: generator, plugin: mesh_file, params: {path: " +
         target +
         "}}\n"
         "  match: {stage: matcher, plugin: correspondence_file, inputs: {source: load0, target: load1}, params: "
         "{mode: identity}}\n"
         "  deform: {stage: deformer, plugin: linear_interpolation, inputs: {source: load0, target: load1, "
         "correspondences: match}}\n"
         "  export: {stage: exporter, plugin: ply_sequence, inputs: {deformation: deform}, params: {frames: " +
         std::to_string(frames) + "}}\n";
}

}  // namespace twosq::hostile
