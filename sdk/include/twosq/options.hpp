// A plugin's parameters as an options struct, declared once per parameter (after Ceres' Solver::Options):
//
//   TWOSQ_ENUM(Metric, cosine, l2);
//   struct MatchOptions {
//     int k = 4;                      // the default lives here, and only here
//     Metric metric = Metric::cosine;
//   };
//   class MyMatcher final : public twosq::WithOptions<twosq::Matcher, MatchOptions> {
//     void declare(twosq::OptionSpecs<MatchOptions>& s) const override {
//       s.integer("k", &MatchOptions::k, "neighbours").at_least(1).at_most(64);
//       s.choice("metric", &MatchOptions::metric, "feature distance");   // choices: the enum's names
//     }
//     Correspondences do_match(...) override { ... options().k ... }
//   };
//
// The declaration is the spec (`twosq plugins` prints it, config validation checks it) and the binding
// (configure() fills options() from the validated YAML). A builder offers only the calls that apply to
// its type: ranges for numbers, a size for lists, required() for all.
#pragma once
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "twosq/enum.hpp"
#include "twosq/geometry.hpp"
#include "twosq/params.hpp"
#include "twosq/stage.hpp"

namespace twosq {

namespace detail {
/// What a declaration records: the specs, and per spec how to store its value into the options struct that
/// the declaration started from (the root). `defaults` is a value-initialised root, the source of defaults.
struct OptionState {
  ParamSpecs specs;
  std::vector<std::function<void(void* root, const ParamValue& value)>> assign;
  std::shared_ptr<void> defaults;
};
}  // namespace detail

/// The builder a declaration returns. It refers to its spec by index (declaring more never invalidates it).
class ParamBuilder {
 public:
  ParamBuilder(std::shared_ptr<detail::OptionState> state, std::size_t index)
      : state_(std::move(state)), index_(index) {}
  /// No default: the YAML must give the parameter.
  ParamBuilder& required();
  /// The parameter was called `old_name` before: the YAML may still use that name for one release (the value
  /// goes to this parameter, with a warning naming the new name).
  ParamBuilder& renamed_from(std::string old_name);

 protected:
  ParamSpec& spec() const { return state_->specs.at(index_); }
  /// Sets the lower or upper bound; throws Error if the default then violates it (a mistake in the plugin,
  /// not in the YAML).
  void bound(bool lower, double v, bool exclusive);
  void check_default() const;

 private:
  std::shared_ptr<detail::OptionState> state_;
  std::size_t index_;
};

/// Bounds (on a number, or on every element of a list of numbers).
template <class Self>
class BoundedBuilder : public ParamBuilder {
 public:
  using ParamBuilder::ParamBuilder;
  Self& at_least(double v) { return bound(true, v, false), self(); }
  Self& greater_than(double v) { return bound(true, v, true), self(); }
  Self& at_most(double v) { return bound(false, v, false), self(); }
  Self& less_than(double v) { return bound(false, v, true), self(); }
  Self& required() { return ParamBuilder::required(), self(); }
  Self& renamed_from(std::string old_name) { return ParamBuilder::renamed_from(std::move(old_name)), self(); }

 private:
  Self& self() { return static_cast<Self&>(*this); }
};

/// Builder of an integer or real parameter.
class NumberBuilder final : public BoundedBuilder<NumberBuilder> {
 public:
  using BoundedBuilder::BoundedBuilder;
};

/// Builder of a list of numbers: element bounds, and optionally a fixed length.
class ListBuilder final : public BoundedBuilder<ListBuilder> {
 public:
  using BoundedBuilder::BoundedBuilder;
  ListBuilder& size(std::size_t n);
};

/// Builder of a list of paths: optionally a fixed length.
class PathListBuilder final : public ParamBuilder {
 public:
  using ParamBuilder::ParamBuilder;
  PathListBuilder& size(std::size_t n);
  PathListBuilder& required() { return ParamBuilder::required(), *this; }
  PathListBuilder& renamed_from(std::string old_name) { return ParamBuilder::renamed_from(std::move(old_name)), *this; }
};

/// Declares the parameters of options struct O (or of a group of options inside it, see group()).
template <class O>
class OptionSpecs {
 public:
  ParamBuilder boolean(std::string name, bool O::*member, std::string doc) {
    return {state_, add(std::move(name), ParamType::boolean, member, std::move(doc), ParamValue(default_of(member)),
                        [](bool& m, const ParamValue& v) { m = std::get<bool>(v); })};
  }
  template <std::integral T>
  requires(!std::same_as<T, bool>) NumberBuilder integer(std::string name, T O::*member, std::string doc) {
    const std::size_t i = add(std::move(name), ParamType::integer, member, std::move(doc),
                              ParamValue(static_cast<std::int64_t>(default_of(member))),
                              [](T& m, const ParamValue& v) { m = static_cast<T>(std::get<std::int64_t>(v)); });
    ParamSpec& spec = state_->specs.at(i);
    spec.integer_min = std::int64_t(std::numeric_limits<T>::min());  // 0 for unsigned types
    spec.integer_max = std::cmp_greater(std::numeric_limits<T>::max(), INT64_MAX)
                           ? INT64_MAX
                           : std::int64_t(std::numeric_limits<T>::max());
    return {state_, i};
  }
  NumberBuilder real(std::string name, double O::*member, std::string doc) {
    return {state_, add(std::move(name), ParamType::real, member, std::move(doc), ParamValue(default_of(member)),
                        [](double& m, const ParamValue& v) { m = std::get<double>(v); })};
  }
  ParamBuilder string(std::string name, std::string O::*member, std::string doc) {
    return {state_, add(std::move(name), ParamType::string, member, std::move(doc), ParamValue(default_of(member)),
                        [](std::string& m, const ParamValue& v) { m = std::get<std::string>(v); })};
  }
  /// A filesystem path. Relative values are resolved against the directory of the file they were written
  /// in; an empty default means "no file" (declare required() when a file must be given).
  ParamBuilder path(std::string name, std::filesystem::path O::*member, std::string doc) {
    return {state_,
            add(std::move(name), ParamType::path, member, std::move(doc), ParamValue(default_of(member).string()),
                [](std::filesystem::path& m, const ParamValue& v) { m = std::get<std::string>(v); })};
  }
  /// One of the names of enum E (declared with TWOSQ_ENUM).
  template <NamedEnum E>
  ParamBuilder choice(std::string name, E O::*member, std::string doc) {
    const std::size_t i =
        add(std::move(name), ParamType::choice, member, std::move(doc), ParamValue(to_string(default_of(member))),
            [](E& m, const ParamValue& v) { m = *enum_from_string<E>(std::get<std::string>(v)); });
    state_->specs.at(i).choices = enum_names<E>();
    return {state_, i};
  }
  ListBuilder real_list(std::string name, std::vector<double> O::*member, std::string doc) {
    return {state_, add(std::move(name), ParamType::real_list, member, std::move(doc), ParamValue(default_of(member)),
                        [](std::vector<double>& m, const ParamValue& v) { m = std::get<std::vector<double>>(v); })};
  }
  /// A list of filesystem paths, each resolved like path()'s (relative to the file it was written in).
  PathListBuilder path_list(std::string name, std::vector<std::filesystem::path> O::*member, std::string doc) {
    std::vector<std::string> defaults;
    for (const auto& p : default_of(member)) defaults.push_back(p.string());
    return {state_, add(std::move(name), ParamType::path_list, member, std::move(doc), ParamValue(std::move(defaults)),
                        [](std::vector<std::filesystem::path>& m, const ParamValue& v) {
                          const auto& paths = std::get<std::vector<std::string>>(v);
                          m.assign(paths.begin(), paths.end());
                        })};
  }

  /// The declarations of a group of options (a struct member of O, e.g. shared ones the SDK declares, such
  /// as ClosedLoopParams): its parameters are keys of this node like any other; its defaults are those of
  /// O's value-initialised member.
  template <class G>
  OptionSpecs<G> group(G O::*member) {
    auto project = project_;
    return OptionSpecs<G>(state_, [project, member](void* root) { return &(project(root)->*member); });
  }

 private:
  template <class>
  friend class OptionSpecs;
  template <class>
  friend class BoundOptions;

  OptionSpecs(std::shared_ptr<detail::OptionState> state, std::function<O*(void*)> project)
      : state_(std::move(state)), project_(std::move(project)) {}

  template <class T>
  const T& default_of(T O::*member) const {
    return project_(state_->defaults.get())->*member;
  }

  template <class T, class Set>
  std::size_t add(std::string name, ParamType type, T O::*member, std::string doc, ParamValue default_value, Set set) {
    ParamSpec spec;
    spec.name = std::move(name);
    spec.type = type;
    spec.default_value = std::move(default_value);
    spec.doc = std::move(doc);
    state_->specs.add(std::move(spec));
    auto project = project_;
    state_->assign.push_back(
        [project, member, set](void* root, const ParamValue& value) { set(project(root)->*member, value); });
    return state_->specs.size() - 1;
  }

  std::shared_ptr<detail::OptionState> state_;
  std::function<O*(void*)> project_;
};

/// The parameters of options struct O as declared by `declare(OptionSpecs<O>&)`: their specs, and the
/// options a validated Params gives.
template <class O>
class BoundOptions {
 public:
  template <class Declare>
  explicit BoundOptions(Declare&& declare) : state_(std::make_shared<detail::OptionState>()) {
    state_->defaults = std::make_shared<O>();
    OptionSpecs<O> specs(state_, [](void* root) { return static_cast<O*>(root); });
    declare(specs);
  }
  const ParamSpecs& specs() const { return state_->specs; }
  /// O's defaults with every declared parameter set from `params` (validated against specs()).
  O read(const Params& params) const {
    O options{};
    const auto& specs = state_->specs.specs();
    for (std::size_t i = 0; i < specs.size(); ++i) state_->assign[i](&options, params.value(specs[i].name));
    return options;
  }

 private:
  std::shared_ptr<detail::OptionState> state_;
};

/// Reads a map of a document (a section of a model card, say) as options O declared by `declare` and checked as a
/// node's params are: unknown keys (with did-you-mean), types, ranges, required keys, paths resolved against the
/// file they were written in. `node` may be null (every default); `owner` names the map in messages ("the model
/// card"). ConfigError at the offending value otherwise.
template <class O, class Declare>
O read_options(const ConfigNode* node, std::string owner, Declare&& declare) {
  const BoundOptions<O> bound(std::forward<Declare>(declare));
  return bound.read(Params(bound.specs(), node, node ? node->path : std::string(), std::move(owner)));
}

/// A stage whose parameters are the options struct O: derive from WithOptions<Generator | Descriptor |
/// Matcher | Deformer | Exporter, O>, declare the parameters in declare(), read them with options().
template <class Interface, class O>
class WithOptions : public Interface {
 public:
  using Options = O;
  ParamSpecs parameters() const final { return bound().specs(); }
  /// The configured options (O's defaults before configure()).
  const O& options() const { return options_; }

 protected:
  virtual void declare(OptionSpecs<O>& specs) const = 0;
  /// After the options are read: checks that involve several of them (throw params.error(name, message))
  /// and values derived from them. Runs once, inside configure().
  virtual void check_options(O& options, const Params& params) const {
    (void)options;
    (void)params;
  }

 private:
  BoundOptions<O> bound() const {
    return BoundOptions<O>([this](OptionSpecs<O>& specs) { declare(specs); });
  }
  void do_configure(const Params& params) final {
    O options = bound().read(params);
    check_options(options, params);
    options_ = std::move(options);
  }

  O options_{};
};

// ---- options several plugins share, each declared in one place ------------------------------------------

/// Declares the usual `threads` option (doc: what the threads do); its value means what resolve_threads says.
template <class O>
NumberBuilder declare_threads(OptionSpecs<O>& specs, int O::*member, const std::string& what) {
  return specs.integer("threads", member, what + " (0: the run's thread count)").at_least(0);
}
/// The rule of every `threads` option: 0 means the run's thread count, anything else itself, at most
/// max_threads() (a larger value is clamped, and the context's log says so).
int resolve_threads(int requested, Context& context);

/// Declares ScaleGuard's `max_scale_ratio`.
template <class O>
void declare_scale_guard(OptionSpecs<O>& specs, ScaleGuard O::*member) {
  specs.group(member)
      .real("max_scale_ratio", &ScaleGuard::max_scale_ratio,
            "reject a pair whose bounding-box diagonals differ by more than this factor (a units mistake)")
      .at_least(1);
}

}  // namespace twosq
