// The plugin handshake (after LLVM's PassPlugin): every plugin library exports one PluginInfo, the C symbol
// `twosq_plugin_info`, through TWOSQ_PLUGIN. The loader reads abi_version first and rejects a mismatch before
// touching anything else; then it calls register_types, which may register several stage types. This is the
// one header a plugin includes (it brings the stage interfaces and the options API).
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <type_traits>

#include "twosq/options.hpp"
#include "twosq/stage.hpp"
#include "twosq/version.hpp"

namespace twosq {

/// One registered stage type: its kind, name (the YAML `plugin:` value), doc and factory.
struct StageType {
  StageKind kind;
  std::string name;
  std::string doc;
  std::function<std::unique_ptr<Stage>()> create;
};

/// Passed to a plugin's register function; core implements it.
class Registrar {
 public:
  virtual ~Registrar();
  /// Registers stage class T (derived from one of Generator, Descriptor, Matcher, Deformer, Exporter, Metric).
  template <class T>
  void add(std::string name, std::string doc) {
    add_type(StageType{kind_of<T>(), std::move(name), std::move(doc), [] { return std::unique_ptr<Stage>(new T()); }});
  }
  virtual void add_type(StageType type) = 0;

 private:
  template <class T>
  static constexpr StageKind kind_of() {
    if constexpr (std::is_base_of_v<Generator, T>)
      return StageKind::generator;
    else if constexpr (std::is_base_of_v<Descriptor, T>)
      return StageKind::descriptor;
    else if constexpr (std::is_base_of_v<Matcher, T>)
      return StageKind::matcher;
    else if constexpr (std::is_base_of_v<Deformer, T>)
      return StageKind::deformer;
    else if constexpr (std::is_base_of_v<Metric, T>)
      return StageKind::metric;
    else {
      static_assert(std::is_base_of_v<Exporter, T>, "T must derive from a twosq stage interface");
      return StageKind::exporter;
    }
  }
};

/// The exported handshake. Field order is frozen: abi_version must stay first.
struct PluginInfo {
  std::uint32_t abi_version;
  const char* sdk_version;
  const char* name;
  const char* version;
  void (*register_types)(Registrar&);
};

}  // namespace twosq

/// The name of the exported PluginInfo.
#define TWOSQ_PLUGIN_SYMBOL "twosq_plugin_info"

/// Exports the plugin entry point. Use once per library, at namespace scope:
///   TWOSQ_PLUGIN("my_plugins", "1.0.0", [](twosq::Registrar& r) { r.add<MyDescriptor>("my_desc", "..."); })
#define TWOSQ_PLUGIN(NAME, VERSION, REGISTER)       \
  extern "C" __attribute__((visibility("default"))) \
  const ::twosq::PluginInfo twosq_plugin_info = {TWOSQ_ABI_VERSION, TWOSQ_SDK_VERSION, NAME, VERSION, REGISTER};
