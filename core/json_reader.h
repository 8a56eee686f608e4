// Strict reading of one JSON object: typed getters with defaults and ranges, and an unknown-key
// check, every error naming the file and the key path ("scene.json: camera.zoom: ...").
#pragma once

#include <initializer_list>
#include <set>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace hvr {

class JsonReader {
 public:
  // `file` prefixes every message; `path` is this object's key path ("" for the root).
  JsonReader(const nlohmann::json& object, std::string file, std::string path);

  bool has(std::string_view key) const;
  double number(std::string_view key, double fallback, double lo, double hi);
  int integer(std::string_view key, int fallback, int lo, int hi);
  bool boolean(std::string_view key, bool fallback);
  std::string string(std::string_view key, std::string fallback);
  // One of `allowed`; the message lists them.
  std::string choice(std::string_view key, std::string fallback, std::initializer_list<std::string_view> allowed);
  // A nested object (must be an object); an absent key gives an empty object.
  JsonReader object(std::string_view key);
  // The raw value, marked as read; absent gives null.
  const nlohmann::json& raw(std::string_view key);
  // Throws naming the first key nobody read, with a near spelling when there is one.
  void finish() const;

  std::string where(std::string_view key) const;  // "file: path.key"
  [[noreturn]] void fail(std::string_view key, const std::string& message) const;
  const std::string& file() const { return file_; }
  std::string path_of(std::string_view key) const;

 private:
  const nlohmann::json& get(std::string_view key);
  const nlohmann::json* object_;
  std::string file_, path_;
  std::set<std::string, std::less<>> read_;
};

// Edit distance for "did you mean" suggestions.
int edit_distance(std::string_view a, std::string_view b);

// Applies `key.path=value` to a JSON document; value is parsed as JSON when it parses, else it is
// a string. Throws InputError naming the override when it cannot be applied.
void apply_override(nlohmann::json& doc, std::string_view assignment);

}  // namespace hvr
