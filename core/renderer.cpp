// Method registry.
#include "core/renderer.h"

#include <map>
#include <mutex>

#include "core/errors.h"

namespace hvr {

double FrameStats::total_ms() const {
  double t = 0.0;
  for (const auto& [name, ms] : phases_ms) t += ms;
  return t;
}

namespace {
struct Entry {
  std::string help;
  RendererFactory factory;
  bool renders_meshes = false;
};
std::map<std::string, Entry, std::less<>>& registry() {
  static std::map<std::string, Entry, std::less<>> r;
  return r;
}
std::mutex& registry_mutex() {
  static std::mutex m;
  return m;
}
}  // namespace

void register_method(std::string name, std::string help, RendererFactory factory, bool renders_meshes) {
  std::lock_guard lock(registry_mutex());
  registry()[std::move(name)] = Entry{std::move(help), std::move(factory), renders_meshes};
}

bool method_renders_meshes(std::string_view method) {
  std::lock_guard lock(registry_mutex());
  auto it = registry().find(method);
  if (it == registry().end()) throw InputError("unknown method \"" + std::string(method) + "\"");
  return it->second.renders_meshes;
}

std::vector<std::string> registered_methods() {
  std::lock_guard lock(registry_mutex());
  std::vector<std::string> names;
  for (const auto& [name, entry] : registry()) names.push_back(name);
  return names;
}

std::string method_help(std::string_view method) {
  std::lock_guard lock(registry_mutex());
  auto it = registry().find(method);
  if (it == registry().end()) throw InputError("--help-method: unknown method \"" + std::string(method) + "\"");
  return it->second.help;
}

std::unique_ptr<Renderer> make_renderer(std::string_view method, const MethodOptions& options) {
  RendererFactory factory;
  {
    std::lock_guard lock(registry_mutex());
    auto it = registry().find(method);
    if (it == registry().end()) {
      std::string list;
      for (const auto& [name, entry] : registry()) list += (list.empty() ? "" : ", ") + name;
      throw InputError(options.file + ": method.name: unknown method \"" + std::string(method) +
                       "\" (available: " + list + ")");
    }
    factory = it->second.factory;
  }
  return factory(options);
}

}  // namespace hvr
