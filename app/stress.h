// hvr stress: the numerical-stability suite (shared/HARD-CASES.md §3-4). Each hard case is a
// scene (or several) plus measures with gates, run against every method that can draw it; the
// report says pass or fail with the measured value. A failing case is information: gates change
// only with a measurement and its reasoning in docs/stress.md, never to hide a failure.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/common.h"
#include "core/metrics.h"
#include "core/renderer.h"
#include "core/scene.h"

namespace hvr::app::stress {

// One measured value of one case for one method and setting.
struct Row {
  std::string method;     // e.g. "slice3d"; "-" for a method-free check
  std::string setting;    // e.g. "step 0.5 rgba8", "view 45"; "" when there is one
  std::string measure;    // e.g. "max_lsb", "nan_pixels", "coverage_mismatch_%"
  double value = 0.0;
  std::string gate;       // the pass condition as text, e.g. "<= 3"; "report" for recorded-only values
  bool pass = true;       // report-only rows always pass
  std::string note;       // optional: why, e.g. "method refuses the scene: ..."
  // The row's identity in the expected-outcomes file: "case/method/setting/measure".
  std::string key(int case_number) const;
};

// What every case gets: the run's settings and helpers that render with error handling.
struct Context {
  int threads = 0;
  bool quick = false;    // smaller sizes and fewer settings (CI smoke); the gates stay the same
  int frames = 1;        // timed frames per render (stress gates accuracy, not speed)
};

using CaseFunction = std::function<std::vector<Row>(const Context&)>;

struct Case {
  int number = 0;         // HARD-CASES.md's number
  std::string name;       // short, e.g. "high-frequency transfer function"
  CaseFunction run;
};

// The registry: every case file calls register_case from a registration function that
// register_all_cases() calls (static initialisers are not used, so linking order cannot drop one).
void register_case(int number, std::string name, CaseFunction run);
const std::vector<Case>& cases();
void register_all_cases();

// ---- helpers for case implementations ----

// Gate helpers: a row whose pass is value <= limit (or >= for at_least), gate text filled in.
Row at_most(std::string method, std::string setting, std::string measure, double value, double limit);
Row at_least(std::string method, std::string setting, std::string measure, double value, double limit);
Row report(std::string method, std::string setting, std::string measure, double value);

// Renders `scene` with `method` and its options, one frame (no warm-up). When the method refuses
// the scene (InputError) or the machine has no GL context for it (GlError), returns nullopt and
// sets `why`; any other exception propagates.
std::optional<Image> try_render(const Scene& scene, const std::string& method, const nlohmann::json& options,
                                const Context& context, std::string& why);

// A scene from a JSON document (the scene-file format), validated as a scene file would be.
Scene scene_from(const nlohmann::json& doc, const std::string& name);

// A scene around an in-memory volume: window = its value range (min + 1 when constant), reference
// length its smallest spacing, everything else at the scene-file defaults.
Scene volume_scene(Volume volume, const std::string& name, int image_size);

// Every registered method that draws volumes, less raycast-analytic (it needs a phantom).
std::vector<std::string> volume_methods();

// Counts of non-finite values in an image (any channel).
std::size_t non_finite_pixels(const Image& image);

// Every key expected to pass ({"KEY": "pass" | "fail"}) that fails or is missing in `outcome`
// (key -> pass), as "KEY: passed before, fails now" / "... missing now".
std::vector<std::string> regressions(const nlohmann::json& expected, const std::map<std::string, bool>& outcome);

}  // namespace hvr::app::stress
