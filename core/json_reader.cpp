// Strict JSON object reader and command-line overrides.
#include "core/json_reader.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/errors.h"

namespace hvr {

namespace {
const nlohmann::json& null_json() {
  static const nlohmann::json null_value;
  return null_value;
}
const nlohmann::json& empty_object() {
  static const nlohmann::json value = nlohmann::json::object();
  return value;
}
std::string type_name(const nlohmann::json& j) { return j.type_name(); }
}  // namespace

JsonReader::JsonReader(const nlohmann::json& object, std::string file, std::string path)
    : object_(&object), file_(std::move(file)), path_(std::move(path)) {
  if (!object.is_object()) {
    std::string where_text = file_ + ": " + (path_.empty() ? std::string("top level") : path_);
    throw InputError(where_text + ": expected an object, found " + type_name(object));
  }
}

std::string JsonReader::path_of(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

std::string JsonReader::where(std::string_view key) const {
  return file_ + ": " + path_of(key);
}

void JsonReader::fail(std::string_view key, const std::string& message) const {
  throw InputError(where(key) + ": " + message);
}

bool JsonReader::has(std::string_view key) const { return object_->contains(key); }

const nlohmann::json& JsonReader::get(std::string_view key) {
  read_.insert(std::string(key));
  auto it = object_->find(key);
  return it == object_->end() ? null_json() : *it;
}

double JsonReader::number(std::string_view key, double fallback, double lo, double hi) {
  const auto& j = get(key);
  if (j.is_null()) return fallback;
  if (!j.is_number()) fail(key, "expected a number, found " + type_name(j));
  const double v = j.get<double>();
  if (!std::isfinite(v) || v < lo || v > hi) {
    std::ostringstream out;
    out << v << " is outside [" << lo << ", " << hi << "]";
    fail(key, out.str());
  }
  return v;
}

int JsonReader::integer(std::string_view key, int fallback, int lo, int hi) {
  const auto& j = get(key);
  if (j.is_null()) return fallback;
  if (!j.is_number_integer() && !(j.is_number_float() && j.get<double>() == std::floor(j.get<double>())))
    fail(key, "expected an integer, found " + (j.is_number() ? j.dump() : type_name(j)));
  const double v = j.get<double>();
  if (v < lo || v > hi) {
    std::ostringstream out;
    out << j.dump() << " is outside [" << lo << ", " << hi << "]";
    fail(key, out.str());
  }
  return static_cast<int>(v);
}

bool JsonReader::boolean(std::string_view key, bool fallback) {
  const auto& j = get(key);
  if (j.is_null()) return fallback;
  if (!j.is_boolean()) fail(key, "expected true or false, found " + type_name(j));
  return j.get<bool>();
}

std::string JsonReader::string(std::string_view key, std::string fallback) {
  const auto& j = get(key);
  if (j.is_null()) return fallback;
  if (!j.is_string()) fail(key, "expected a string, found " + type_name(j));
  return j.get<std::string>();
}

std::string JsonReader::choice(std::string_view key, std::string fallback,
                               std::initializer_list<std::string_view> allowed) {
  std::string v = string(key, std::move(fallback));
  if (std::find(allowed.begin(), allowed.end(), v) != allowed.end()) return v;
  std::string list;
  for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string("\"") + std::string(a) + "\"";
  fail(key, "\"" + v + "\" is not one of " + list);
}

JsonReader JsonReader::object(std::string_view key) {
  const auto& j = get(key);
  if (j.is_null()) return JsonReader(empty_object(), file_, path_of(key));
  if (!j.is_object()) fail(key, "expected an object, found " + type_name(j));
  return JsonReader(j, file_, path_of(key));
}

const nlohmann::json& JsonReader::raw(std::string_view key) { return get(key); }

void JsonReader::finish() const {
  for (auto it = object_->begin(); it != object_->end(); ++it) {
    if (read_.count(it.key())) continue;
    std::string best;
    int best_d = 3;  // suggest only close spellings
    for (const auto& k : read_) {
      const int d = edit_distance(it.key(), k);
      if (d < best_d) { best_d = d; best = k; }
    }
    std::string message = (path_.empty() ? std::string() : path_ + ": ") + "unknown key \"" + it.key() + "\"";
    if (!best.empty()) message += " (did you mean \"" + best + "\"?)";
    throw InputError(file_ + ": " + message);
  }
}

int edit_distance(std::string_view a, std::string_view b) {
  std::vector<int> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = static_cast<int>(j);
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = static_cast<int>(i);
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

void apply_override(nlohmann::json& doc, std::string_view assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string_view::npos || eq == 0)
    throw InputError("--set " + std::string(assignment) + ": expected key.path=value");
  const std::string path(assignment.substr(0, eq));
  const std::string text(assignment.substr(eq + 1));
  nlohmann::json value = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) value = text;
  nlohmann::json* node = &doc;
  std::size_t start = 0;
  while (true) {
    const auto dot = path.find('.', start);
    const std::string key = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (key.empty()) throw InputError("--set " + std::string(assignment) + ": empty key in \"" + path + "\"");
    if (node->is_null()) *node = nlohmann::json::object();
    if (!node->is_object())
      throw InputError("--set " + std::string(assignment) + ": \"" + path.substr(0, start ? start - 1 : 0) +
                       "\" is not an object");
    if (dot == std::string::npos) {
      (*node)[key] = value;
      return;
    }
    node = &(*node)[key];
    start = dot + 1;
  }
}

}  // namespace hvr
