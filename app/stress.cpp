// hvr stress: the case registry, the run, the report and the expected-outcomes check.
#include "app/stress.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "app/commands.h"
#include "core/errors.h"
#include "core/io/volume_io.h"
#include "gl/errors.h"

namespace hvr::app::stress {

namespace {
std::vector<Case>& registry() {
  static std::vector<Case> all;
  return all;
}

std::string format_value(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}
}  // namespace

std::string Row::key(int case_number) const {
  return std::to_string(case_number) + "/" + method + "/" + setting + "/" + measure;
}

void register_case(int number, std::string name, CaseFunction run) {
  auto& all = registry();
  for (const Case& c : all)
    if (c.number == number) throw InvariantError("stress case " + std::to_string(number) + " registered twice");
  all.push_back({number, std::move(name), std::move(run)});
  std::sort(all.begin(), all.end(), [](const Case& a, const Case& b) { return a.number < b.number; });
}

const std::vector<Case>& cases() { return registry(); }

Row at_most(std::string method, std::string setting, std::string measure, double value, double limit) {
  return {std::move(method), std::move(setting), std::move(measure), value, "<= " + format_value(limit),
          value <= limit, ""};  // NaN fails
}

Row at_least(std::string method, std::string setting, std::string measure, double value, double limit) {
  return {std::move(method), std::move(setting), std::move(measure), value, ">= " + format_value(limit),
          value >= limit, ""};
}

Row report(std::string method, std::string setting, std::string measure, double value) {
  return {std::move(method), std::move(setting), std::move(measure), value, "report", true, ""};
}

std::optional<Image> try_render(const Scene& scene, const std::string& method, const nlohmann::json& options,
                                const Context& context, std::string& why) {
  try {
    return render_timed(scene, method, options, context.threads, context.frames, 0).image;
  } catch (const InputError& e) {
    why = e.what();
  } catch (const gl::GlError& e) {
    why = e.what();
  }
  return std::nullopt;
}

Scene volume_scene(Volume volume, const std::string& name, int image_size) {
  Scene s;
  s.file = "<stress " + name + ">";
  const auto range = volume.range();
  s.window = range.max > range.min ? ValueWindow{range.min, range.max} : ValueWindow{range.min, range.min + 1.0};
  s.reference_length = volume.min_spacing();
  s.volume = std::make_shared<Volume>(std::move(volume));
  s.volume_name = name;
  s.width = s.height = image_size;
  return s;
}

std::vector<std::string> volume_methods() {
  std::vector<std::string> out;
  for (const std::string& m : registered_methods())
    if (!method_renders_meshes(m) && m != "raycast-analytic") out.push_back(m);
  return out;
}

Scene scene_from(const nlohmann::json& doc, const std::string& name) {
  return parse_scene(doc, "<stress " + name + ">", std::filesystem::current_path());
}

std::size_t non_finite_pixels(const Image& image) { return image.non_finite_count(); }

// The regressions of a run against an expected-outcomes document {"KEY": "pass" | "fail"}: every
// key expected to pass that now fails or is missing. Rows not in the document are new (reported).
std::vector<std::string> regressions(const nlohmann::json& expected, const std::map<std::string, bool>& outcome) {
  std::vector<std::string> out;
  for (auto it = expected.begin(); it != expected.end(); ++it) {
    if (it.value() != "pass") continue;
    const auto found = outcome.find(it.key());
    if (found == outcome.end()) out.push_back(it.key() + ": passed before, missing now");
    else if (!found->second) out.push_back(it.key() + ": passed before, fails now");
  }
  return out;
}

}  // namespace hvr::app::stress

namespace hvr::app {

void add_stress_command(CLI::App& app) {
  struct Args {
    std::string cases, output = "stress-out", expected, write_expected;
    bool quick = false;
    int threads = 0;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("stress", "The numerical-stability suite (shared/HARD-CASES.md): pass/fail per case and method");
  cmd->add_option("--cases", args->cases, "Comma-separated case numbers (default: all)");
  cmd->add_option("-o,--output", args->output, "Folder for stress.json and stress.md");
  cmd->add_flag("--quick", args->quick, "Smaller scenes and fewer settings (the same gates)");
  cmd->add_option("--expected", args->expected,
                  "Expected outcomes (JSON); exit 1 if a row that passed there fails or is missing now");
  cmd->add_option("--write-expected", args->write_expected, "Write this run's outcomes as an expected-outcomes file");
  cmd->add_option("--threads", args->threads, "Threads (0: all)")->check(CLI::Range(0, 1024));
  cmd->callback([args] {
    using namespace stress;
    register_all_cases();
    std::set<int> wanted;
    if (!args->cases.empty()) {
      std::stringstream in(args->cases);
      std::string item;
      while (std::getline(in, item, ',')) {
        int n = 0;
        try {
          std::size_t used = 0;
          n = std::stoi(item, &used);
          if (used != item.size()) throw std::invalid_argument(item);
        } catch (const std::exception&) {
          throw InputError("--cases: \"" + item + "\" is not a case number");
        }
        if (std::none_of(cases().begin(), cases().end(), [&](const Case& c) { return c.number == n; }))
          throw InputError("--cases: there is no case " + std::to_string(n));
        wanted.insert(n);
      }
    }
    nlohmann::json expected = nlohmann::json::object();
    if (!args->expected.empty()) {
      std::ifstream in(args->expected);
      if (!in) throw InputError(args->expected + ": cannot open the expected-outcomes file");
      try {
        expected = nlohmann::json::parse(in);
      } catch (const nlohmann::json::exception& e) {
        throw InputError(args->expected + ": not valid JSON: " + e.what());
      }
      if (!expected.is_object()) throw InputError(args->expected + ": expected an object of \"KEY\": \"pass\" | \"fail\"");
      for (auto it = expected.begin(); it != expected.end(); ++it)
        if (it.value() != "pass" && it.value() != "fail")
          throw InputError(args->expected + ": \"" + it.key() + "\": expected \"pass\" or \"fail\", got " + it.value().dump());
    }
    Context context;
    context.threads = args->threads;
    context.quick = args->quick;
    std::map<std::string, bool> outcome;
    nlohmann::json report_json = nlohmann::json::array();
    std::string markdown = "# hvr stress\n\n| case | method | setting | measure | value | gate | result |\n|---|---|---|---|---|---|---|\n";
    int failed = 0, passed = 0;
    for (const Case& c : cases()) {
      if (!wanted.empty() && !wanted.count(c.number)) continue;
      std::cerr << "stress " << c.number << ": " << c.name << " ...\n";
      const std::vector<Row> rows = c.run(context);
      for (const Row& r : rows) {
        const std::string key = r.key(c.number);
        if (outcome.count(key)) throw InvariantError("stress: row " + key + " reported twice");
        outcome[key] = r.pass;
        (r.pass ? passed : failed) += 1;
        report_json.push_back({{"case", c.number}, {"name", c.name}, {"method", r.method}, {"setting", r.setting},
                               {"measure", r.measure}, {"value", std::isfinite(r.value) ? nlohmann::json(r.value)
                                                                                          : nlohmann::json(format_value(r.value))},
                               {"gate", r.gate}, {"pass", r.pass}, {"note", r.note}});
        markdown += "| " + std::to_string(c.number) + " " + c.name + " | " + r.method + " | " + r.setting + " | " +
                    r.measure + " | " + format_value(r.value) + " | " + r.gate + " | " +
                    (r.gate == "report" ? "—" : r.pass ? "pass" : "**fail**") + (r.note.empty() ? "" : " (" + r.note + ")") +
                    " |\n";
        std::printf("%2d %-34s %-12s %-28s %-26s %12s %10s %s\n", c.number, c.name.substr(0, 34).c_str(),
                    r.method.c_str(), r.setting.substr(0, 28).c_str(), r.measure.substr(0, 26).c_str(),
                    format_value(r.value).c_str(), r.gate.c_str(), r.gate == "report" ? "" : r.pass ? "pass" : "FAIL");
      }
    }
    std::filesystem::create_directories(args->output);
    io::write_text_atomic(std::filesystem::path(args->output) / "stress.json", report_json.dump(1) + "\n");
    io::write_text_atomic(std::filesystem::path(args->output) / "stress.md", markdown);
    if (!args->write_expected.empty()) {
      nlohmann::json out = nlohmann::json::object();
      for (const auto& [key, pass] : outcome) out[key] = pass ? "pass" : "fail";
      io::write_text_atomic(args->write_expected, out.dump(1) + "\n");
    }
    std::printf("stress: %d rows pass, %d fail (failing cases are information: docs/stress.md)\n", passed, failed);
    if (!args->expected.empty()) {
      // With --cases, only the rows of the cases that ran are expected.
      if (!wanted.empty()) {
        nlohmann::json ran = nlohmann::json::object();
        for (auto it = expected.begin(); it != expected.end(); ++it) {
          const std::string& key = it.key();
          const int number = std::atoi(key.substr(0, key.find('/')).c_str());
          if (wanted.count(number)) ran[key] = it.value();
        }
        expected = std::move(ran);
      }
      const std::vector<std::string> lost = regressions(expected, outcome);
      std::size_t fresh = 0;
      for (const auto& [key, pass] : outcome) fresh += !expected.contains(key);
      if (fresh) std::printf("stress: %zu rows are not in %s (new)\n", fresh, args->expected.c_str());
      if (!lost.empty()) {
        for (const auto& l : lost) std::fprintf(stderr, "stress: regression: %s\n", l.c_str());
        throw RuntimeError("stress: " + std::to_string(lost.size()) + " row(s) that passed in " + args->expected +
                           " do not pass now");
      }
    }
  });
}

}  // namespace hvr::app
