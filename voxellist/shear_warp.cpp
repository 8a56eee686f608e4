// The shear/warp projection of RenderLists. docs/shearwarp.md has the factorisation, the
// per-view opacity correction, the LUT modes, two-level compositing and the measured figures.
#include "voxellist/shear_warp.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>

#include <omp.h>

#include "core/errors.h"
#include "core/io/mesh_io.h"
#include "core/io/volume_io.h"
#include "core/json_reader.h"
#include "core/memory_budget.h"
#include "voxellist/shear_factorization.h"

namespace hvr::voxellist {

namespace {

using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

constexpr int kLut = 4096;  // the 12-bit value channel
inline unsigned q12(std::uint16_t v) { return (v * 4095u + 32767u) / 65535u; }

bool uses_contour(LutMode m) { return m == LutMode::kOutline || m == LutMode::kContour; }
bool uses_phong(LutMode m) { return m == LutMode::kShadedValue || m == LutMode::kPhong || m == LutMode::kContour; }

// The hull of the values a transfer function gives non-zero opacity.
std::pair<float, float> opacity_support(const TransferFunction& tf) {
  const auto& p = tf.points();
  float lo = 2.0f, hi = -1.0f;
  if (p.front().rgba.a > 0.0) lo = 0.0f;
  if (p.back().rgba.a > 0.0) hi = 1.0f;
  for (std::size_t i = 0; i + 1 < p.size(); ++i)
    if (p[i].rgba.a > 0.0 || p[i + 1].rgba.a > 0.0) {
      lo = std::min(lo, static_cast<float>(p[i].s));
      hi = std::max(hi, static_cast<float>(p[i + 1].s));
    }
  for (const TfPoint& q : p)
    if (q.rgba.a > 0.0) lo = std::min(lo, static_cast<float>(q.s)), hi = std::max(hi, static_cast<float>(q.s));
  return {lo, hi};
}

// The default object's rule: the voxels a transfer function can show (MIP: anything at or above
// the first visible value, which may be the maximum).
ObjectRule support_rule(const TransferFunction& tf, bool mip) {
  const auto [lo, hi] = opacity_support(tf);
  ObjectRule rule;
  rule.has_range = true;
  rule.range_lo = lo;
  rule.range_hi = mip ? 1.0f : hi;
  if (lo > hi) rule.range_lo = rule.range_hi = 2.0f;  // nothing is visible
  return rule;
}

LutMode parse_lut(const std::string& s) {
  if (s == "value") return LutMode::kValue;
  if (s == "shaded") return LutMode::kShadedValue;
  if (s == "gradient_opacity") return LutMode::kGradientOpacity;
  if (s == "phong") return LutMode::kPhong;
  if (s == "outline") return LutMode::kOutline;
  return LutMode::kContour;
}

glm::vec3 read_color(JsonReader& r, std::string_view key, glm::vec3 fallback) {
  const nlohmann::json& v = r.raw(key);
  if (v.is_null()) return fallback;
  if (!v.is_array() || v.size() != 3) r.fail(key, "must be [r, g, b] with each in [0, 1]");
  glm::vec3 c;
  for (int i = 0; i < 3; ++i) {
    if (!v[static_cast<std::size_t>(i)].is_number()) r.fail(key, "must be [r, g, b] with each in [0, 1]");
    const double x = v[static_cast<std::size_t>(i)].get<double>();
    if (!(x >= 0.0 && x <= 1.0)) r.fail(key, "must be [r, g, b] with each in [0, 1]");
    c[i] = static_cast<float>(x);
  }
  return c;
}

Appearance read_appearance(JsonReader& r, Appearance a, bool& lut_given) {
  lut_given = r.has("lut");
  a.lut = parse_lut(r.choice("lut", "value", {"value", "shaded", "gradient_opacity", "phong", "outline", "contour"}));
  a.opacity = static_cast<float>(r.number("opacity", a.opacity, 0.0, 1.0));
  a.outline_opacity = r.boolean("outline_opacity", a.outline_opacity);
  return a;
}

ObjectSpec read_object(const nlohmann::json& json, const std::string& file, const std::string& path) {
  JsonReader r(json, file, path);
  ObjectSpec o;
  o.name = r.string("name", path);
  const nlohmann::json& labels = r.raw("labels");
  if (!labels.is_null()) {
    if (!labels.is_array() || labels.empty()) r.fail("labels", "must be a non-empty array of label values");
    for (const auto& l : labels) {
      if (!l.is_number_integer()) r.fail("labels", "must be a non-empty array of integer label values");
      o.rule.labels.push_back(l.get<int>());
    }
  }
  const nlohmann::json& range = r.raw("range");
  if (!range.is_null()) {
    if (!range.is_array() || range.size() != 2 || !range[0].is_number() || !range[1].is_number())
      r.fail("range", "must be [lo, hi], normalised values in [0, 1]");
    const double lo = range[0].get<double>(), hi = range[1].get<double>();
    if (!(lo >= 0.0 && hi <= 1.0 && lo <= hi)) r.fail("range", "must be [lo, hi] with 0 <= lo <= hi <= 1");
    o.rule.has_range = true;
    o.rule.range_lo = static_cast<float>(lo);
    o.rule.range_hi = static_cast<float>(hi);
  }
  const std::string extract = r.choice("extract", "all", {"all", "iso", "gradient"});
  o.rule.criterion = extract == "all" ? Criterion::kAll : extract == "iso" ? Criterion::kIso : Criterion::kGradient;
  o.rule.iso = static_cast<float>(r.number("iso", 0.5, 0.0, 1.0));
  o.rule.gradient_threshold = static_cast<float>(r.number("gradient_threshold", 0.0, 0.0, 1e30));
  const std::string composite = r.choice("composite", extract == "iso" ? "surface" : "dvr", {"dvr", "mip", "surface"});
  o.composite = composite == "dvr" ? Composite::kDvr : composite == "mip" ? Composite::kMip : Composite::kSurface;
  bool lut_given = false;
  Appearance base;
  base.lut = extract == "iso" ? LutMode::kPhong : LutMode::kValue;
  o.appearance = read_appearance(r, base, lut_given);
  if (!lut_given) o.appearance.lut = base.lut;
  if (o.composite == Composite::kMip && o.appearance.lut != LutMode::kValue)
    r.fail("lut", "a mip object composites its values: its lut must be \"value\"");
  if (r.has("clipped")) {
    JsonReader c = r.object("clipped");
    Appearance clipped = o.clipped;
    clipped.lut = o.appearance.lut;
    o.clipped = read_appearance(c, clipped, o.clipped_lut_given);
    if (!o.clipped_lut_given) o.clipped.lut = o.appearance.lut;
    if (o.composite == Composite::kMip && o.clipped.lut != LutMode::kValue)
      c.fail("lut", "a mip object composites its values: its lut must be \"value\"");
    if (o.composite == Composite::kMip && o.clipped.opacity != 0.0f && o.clipped.opacity != o.appearance.opacity)
      c.fail("opacity", "a mip object's clipped voxels are removed (0) or drawn like the rest (the object's opacity): "
                        "its maximum is classified once");
    c.finish();
  } else {
    o.clipped.lut = o.appearance.lut;
  }
  if (r.has("transfer_function")) {
    JsonReader t = r.object("transfer_function");
    o.transfer_function = read_transfer_function(t);
    o.has_transfer_function = true;
    t.finish();
  }
  o.has_color = r.has("color");
  o.color = read_color(r, "color", o.color);
  o.contour_color = read_color(r, "contour_color", o.contour_color);
  o.contour_exponent = static_cast<float>(r.number("contour_exponent", o.contour_exponent, 0.5, 64.0));
  r.finish();
  return o;
}

}  // namespace

ShearWarpOptions parse_shear_warp_options(const MethodOptions& options) {
  ShearWarpOptions o;
  JsonReader r(options.json, options.file, "method");
  const nlohmann::json& objects = r.raw("objects");
  if (!objects.is_null()) {
    if (!objects.is_array() || objects.empty()) r.fail("objects", "must be a non-empty array of objects");
    if (objects.size() > 4096) r.fail("objects", "at most 4096 objects");
    for (std::size_t i = 0; i < objects.size(); ++i)
      o.objects.push_back(read_object(objects[i], options.file, "method.objects[" + std::to_string(i) + "]"));
  }
  o.global = r.choice("global", "dvr", {"dvr", "mip"}) == "dvr" ? Global::kDvr : Global::kMip;
  o.force_two_level = r.choice("buffers", "auto", {"auto", "two_level"}) == "two_level";
  const nlohmann::json& planes = r.raw("clip_planes");
  if (!planes.is_null()) {
    if (!planes.is_array()) r.fail("clip_planes", "must be an array of {\"normal\": [x, y, z], \"offset\": d}");
    for (std::size_t i = 0; i < planes.size(); ++i) {
      JsonReader p(planes[i], options.file, "method.clip_planes[" + std::to_string(i) + "]");
      const nlohmann::json& n = p.raw("normal");
      if (!n.is_array() || n.size() != 3 || !n[0].is_number() || !n[1].is_number() || !n[2].is_number())
        p.fail("normal", "must be [x, y, z]");
      ClipPlane plane;
      plane.normal = glm::dvec3(n[0].get<double>(), n[1].get<double>(), n[2].get<double>());
      const double len = glm::length(plane.normal);
      if (!(len > 1e-12) || !std::isfinite(len)) p.fail("normal", "must be a finite, non-zero vector");
      plane.normal /= len;
      plane.offset = p.number("offset", 0.0, -1e30, 1e30);
      p.finish();
      o.clip_planes.push_back(plane);
    }
  }
  const nlohmann::json& meshes = r.raw("clip_meshes");
  if (!meshes.is_null()) {
    if (!meshes.is_array()) r.fail("clip_meshes", "must be an array of {\"file\": \"mesh.obj\", \"keep\": \"outside\"}");
    for (std::size_t i = 0; i < meshes.size(); ++i) {
      JsonReader m(meshes[i], options.file, "method.clip_meshes[" + std::to_string(i) + "]");
      ClipMesh mesh;
      mesh.file = m.string("file", "");
      if (mesh.file.empty()) m.fail("file", "names the closed mesh (.obj or .stl)");
      mesh.keep_inside = m.choice("keep", "outside", {"outside", "inside"}) == "inside";
      m.finish();
      o.clip_meshes.push_back(mesh);
    }
  }
  const int bits = r.integer("gradient_bits", 12, 12, 14);
  if (bits != 12 && bits != 14) r.fail("gradient_bits", "must be 12 (octahedral) or 14 (polar, 7 + 7 bits)");
  o.gradient_bits = bits;
  o.early_termination = r.number("early_termination", o.early_termination, 0.5, 1.0);
  o.back_to_front = r.choice("order", "front_to_back", {"front_to_back", "back_to_front"}) == "back_to_front";
  o.optimize = r.boolean("optimize", o.optimize);
  const nlohmann::json& series = r.raw("series");
  if (!series.is_null()) {
    if (!series.is_array()) r.fail("series", "must be an array of volume file names");
    for (const auto& f : series) {
      if (!f.is_string() || f.get<std::string>().empty()) r.fail("series", "must be an array of volume file names");
      o.series.push_back(f.get<std::string>());
    }
  }
  o.series_index = r.integer("series_index", 0, 0, static_cast<int>(o.series.size()));
  read_value_sorted_options(r, o.value_sorted);
  r.finish();
  o.threads = options.threads;
  return o;
}

// ---------------------------------------------------------------------------------------------

// One object: its settings, its three axis copies and their arrangement state.
struct ObjectState {
  ObjectSpec spec;
  TransferFunction tf;
  float max_magnitude = 0.0f;
  bool cluster_culling = false;  // ExtractedObject::cluster_culling
  std::array<RenderList, 3> copies;
  std::array<std::uint64_t, 3> arranged{0, 0, 0};  // the generation each copy's blocks reflect
  std::array<int, 3> arranged_cluster{-1, -1, -1};   // and the direction cluster they were culled for
};

namespace {


// What one block's voxels need this frame.
struct BlockLut {
  LutMode mode = LutMode::kValue;
  const glm::vec4* straight = nullptr;  // straight rgb, corrected alpha x opacity (per view)
  const glm::vec4* raw = nullptr;       // straight rgb, alpha x opacity before correction
  const glm::vec4* associated = nullptr;  // kValue: premultiplied `straight`
  const float* diffuse = nullptr;       // Phong: ambient + diffuse * max(0, n.l), per code
  const float* specular = nullptr;      // specular * max(0, n.h)^shininess, per code
  const float* contour = nullptr;       // (1 - |n.v|)^p, per code
  const OpacityCorrection* correction = nullptr;
  std::array<float, 16> weight{};       // LUT1: gradient-magnitude opacity weight
  glm::vec3 color{0.0f}, contour_color{0.0f};
  float opacity = 1.0f;
  bool outline_opacity = false;
  bool code14 = false;
  unsigned mip_floor = 0;               // MIP: the smallest 12-bit value with non-zero opacity
};

template <LutMode M>
[[gnu::always_inline]] inline glm::vec4 voxel_color(const BlockLut& L, std::uint32_t w, std::uint16_t value) {
  const unsigned code = L.code14 ? Packed::code14(w) : Packed::main12(w);
  if constexpr (M == LutMode::kValue) {
    return L.associated[Packed::main12(w)];
  } else if constexpr (M == LutMode::kShadedValue) {
    const glm::vec4& c = L.straight[q12(value)];
    const glm::vec3 rgb = glm::min(glm::vec3(c) * L.diffuse[code] + L.specular[code], glm::vec3(1.0f));
    return glm::vec4(rgb * c.a, c.a);
  } else if constexpr (M == LutMode::kGradientOpacity) {
    const glm::vec4& c = L.raw[Packed::main12(w)];
    const float a = L.correction->alpha(c.a * L.weight[Packed::second4(w)]);
    return glm::vec4(glm::vec3(c) * a, a);
  } else if constexpr (M == LutMode::kPhong) {
    const glm::vec3 rgb = glm::min(L.color * L.diffuse[code] + L.specular[code], glm::vec3(1.0f));
    return glm::vec4(rgb * L.opacity, L.opacity);
  } else if constexpr (M == LutMode::kOutline) {
    const float i = L.contour[code];
    const float a = L.outline_opacity ? L.opacity * i : L.opacity;
    return glm::vec4(glm::min(L.color * i, glm::vec3(1.0f)) * a, a);
  } else {
    const float i = L.contour[code];
    const glm::vec3 phong = glm::min(L.color * L.diffuse[code] + L.specular[code], glm::vec3(1.0f));
    return glm::vec4((L.contour_color * i + phong * (1.0f - i)) * L.opacity, L.opacity);
  }
}

// The renderable word of one voxel under a LUT mode.
std::uint32_t make_word(std::uint32_t old, LutMode mode, std::uint16_t value, std::uint16_t gradient, float magnitude,
                        float largest) {
  const std::uint32_t position = Packed::position(old);
  if (mode == LutMode::kValue) return position | (q12(value) << 16);
  if (mode == LutMode::kGradientOpacity) {
    const float m = largest > 0.0f ? magnitude / largest : 0.0f;
    const unsigned m4 = static_cast<unsigned>(std::clamp(m * 16.0f, 0.0f, 15.0f));
    return position | (q12(value) << 16) | (m4 << 28);
  }
  return position | (static_cast<std::uint32_t>(gradient) << 16);
}

}  // namespace

namespace {
struct LoadedClipMesh {
  std::shared_ptr<const InsideTest> test;
  bool keep_inside = false;
};
}  // namespace

struct ShearWarpRenderer::Extracted {
  Grid grid;
  std::vector<ObjectState> objects;
  double seconds = 0.0;
  std::size_t scanned = 0, voxels = 0;
};

struct ShearWarpRenderer::State {
  const Scene* scene = nullptr;
  std::string scene_file;
  Grid grid;
  GradientCodec codec{12};
  std::vector<ObjectState> objects;
  std::vector<ClipPlane> planes;
  std::vector<LoadedClipMesh> meshes;
  bool needs_extraction = false;  // a transfer-function change widened the default object's support
  bool clipping() const { return !planes.empty() || !meshes.empty(); }
  std::uint64_t generation = 1;  // bumped by every change that moves voxels between blocks
  bool empty = false;
  bool two_level = false;
  // Per-frame tables.
  std::vector<std::array<std::vector<glm::vec4>, 2>> straight, raw, associated;  // [object][block]
  std::vector<float> diffuse, specular;
  std::vector<std::vector<float>> contour;  // per object
  std::vector<std::array<BlockLut, 2>> luts;
  std::vector<OpacityCorrection> corrections;
  // The series: volume 0 is the scene's; the lists of the volumes not shown wait in `cache`.
  std::vector<ObjectSpec> specs;
  std::vector<ObjectRule> rules;
  std::vector<std::shared_ptr<const Volume>> volumes;
  std::vector<std::filesystem::path> series_files;
  struct Cached {
    bool extracted = false;
    Grid grid;
    std::vector<ObjectState> objects;
  };
  std::vector<Cached> cache;
  std::size_t active = 0;
  // Base-plane buffers.
  std::vector<glm::vec4> global, local;
  std::vector<std::int32_t> id, qmax;
  std::vector<std::uint8_t> hit;
  // Single-buffer DVR: per base-plane pixel, the next pixel of its row that is not saturated (has
  // not reached the early-termination opacity), itself when it is not: a union-find over each row,
  // so a run of voxels over saturated pixels is skipped with one search, not voxel by voxel.
  std::vector<std::uint32_t> next_open;
  // The region of global/next_open the last frame wrote (padded coordinates), so that only it is
  // cleared; everything else is still zero. Reset when the base plane's shape changes.
  std::size_t buffer_stride = 0, buffer_pixels = 0;
  int dirty_r0 = 0, dirty_r1 = -1, dirty_c0 = 0, dirty_c1 = -1;
};

namespace {

std::filesystem::path relative_to_scene(const std::string& file, const std::string& scene_file) {
  std::filesystem::path p = file;
  // "<built-in scene>" and other names in angle brackets: the working folder.
  if (p.is_relative() && !scene_file.starts_with("<")) p = std::filesystem::path(scene_file).parent_path() / p;
  return p;
}

}  // namespace

static std::vector<LoadedClipMesh> load_meshes(const std::vector<ClipMesh>& meshes, const std::string& scene_file) {
  std::vector<LoadedClipMesh> out;
  for (const ClipMesh& m : meshes) {
    const std::filesystem::path path = relative_to_scene(m.file, scene_file);
    const TriangleMesh mesh = io::read_mesh(path);
    check_closed(mesh, path.string());
    out.push_back({std::make_shared<const InsideTest>(mesh), m.keep_inside});
  }
  return out;
}

ShearWarpRenderer::ShearWarpRenderer(const ShearWarpOptions& options)
    : state_(std::make_unique<State>()), options_(options) {}
ShearWarpRenderer::~ShearWarpRenderer() = default;

std::size_t ShearWarpRenderer::object_count() const { return state_->objects.size(); }

std::uint64_t ShearWarpRenderer::memory_bytes() const {
  if (value_sorted_) return value_sorted_->memory_bytes();
  std::uint64_t bytes = 0;
  for (const ObjectState& o : state_->objects)
    for (const RenderList& list : o.copies) {
      const Attributes& a = list.attributes;
      bytes += list.entries.size() * sizeof(RenderListEntry) + list.words.size() * sizeof(std::uint32_t) +
               (a.value.size() + a.gradient.size()) * sizeof(std::uint16_t) + a.magnitude.size() * sizeof(float) +
               a.hidden.size();
    }
  return bytes;
}
const RenderList& ShearWarpRenderer::render_list(std::size_t object, int axis) const {
  return state_->objects.at(object).copies.at(static_cast<std::size_t>(axis));
}

namespace {

// The first option that needs the object path, or "".
std::string object_path_key(const ShearWarpOptions& o) {
  if (!o.objects.empty()) return "objects";
  if (!o.clip_planes.empty()) return "clip_planes";
  if (!o.clip_meshes.empty()) return "clip_meshes";
  if (!o.series.empty()) return "series";
  if (o.force_two_level) return "buffers";
  if (o.global == Global::kMip) return "global";
  if (o.back_to_front) return "order";
  return "";
}

// The first option only the value-sorted path has, or "".
std::string value_sorted_key(const ValueSortedOptions& o) {
  if (o.has_window) return "window";
  if (o.elimination.test != EliminationOptions::Test::kNone || o.elimination.view_sets) return "elimination";
  if (o.preview_voxels > 0) return "preview_voxels";
  if (o.preview_ms > 0.0) return "preview_ms";
  if (o.lmip_rule != LmipRule::kExact) return "lmip_rule";
  return "";
}

}  // namespace

void ShearWarpRenderer::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  require_support(scene, name(), {.local_mip = true});
  State& st = *state_;
  st = State{};
  value_sorted_.reset();
  // Modes mip, lmip and dmip take the value-sorted path unless the options need the objects'.
  const ValueSortedOptions& vo = options_.value_sorted;
  const bool mip_family = scene.mode == Mode::kMip || scene.mode == Mode::kLmip || scene.mode == Mode::kDmip;
  const std::string object_key = object_path_key(options_), sorted_key = value_sorted_key(vo);
  if (!mip_family && (vo.path != MipPath::kAuto || !sorted_key.empty()))
    throw InputError(scene.file + ": method." + (sorted_key.empty() ? std::string("mip") : sorted_key) +
                     ": applies to modes mip, lmip and dmip, and the mode is " + std::string(to_string(scene.mode)));
  if (mip_family) {
    const bool local = scene.mode != Mode::kMip;
    if (local && vo.path == MipPath::kComposite)
      throw InputError(scene.file + ": method.mip: composite renders mode mip only; " + std::string(to_string(scene.mode)) +
                       " takes the value-sorted path");
    const bool sorted = vo.path == MipPath::kValueSorted || vo.path == MipPath::kContours ||
                        (vo.path == MipPath::kAuto && (object_key.empty() || local));
    if (sorted && !object_key.empty())
      throw InputError(scene.file + ": method." + object_key + ": needs the object path, and " +
                       (local ? "mode " + std::string(to_string(scene.mode)) + " takes the value-sorted path, which"
                              : std::string("mip: value_sorted")) +
                       " renders the scene's volume as one object (no objects, clipping, series, buffers, global or order)");
    if (!sorted && !sorted_key.empty())
      throw InputError(scene.file + ": method." + sorted_key + ": is an option of the value-sorted path, and method." +
                       object_key + " selects the object path (mip: composite)");
    if (sorted) {
      ValueSortedOptions o = vo;
      o.optimize = options_.optimize;
      o.gradient_bits = options_.gradient_bits;
      o.threads = options_.threads;
      o.keep = options_.keep;
      st.scene = &scene;
      value_sorted_ = std::make_unique<ValueSortedMip>(o);
      value_sorted_->prepare(scene);
      counters_ = ShearWarpCounters{};
      counters_.extractions = value_sorted_->counters().extractions;
      counters_.extraction_s = value_sorted_->counters().extraction_s;
      counters_.voxels_extracted = value_sorted_->counters().candidates;
      return;
    }
  }
  st.scene = &scene;
  st.codec = GradientCodec(options_.gradient_bits);
  st.planes = options_.clip_planes;
  st.scene_file = scene.file;
  st.meshes = load_meshes(options_.clip_meshes, scene.file);
  const Volume& volume = *scene.volume;
  st.empty = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  std::vector<ObjectSpec> specs = options_.objects;
  if (specs.empty()) {
    // One object from the scene's mode: the voxels that can contribute to it.
    ObjectSpec o;
    o.name = "volume";
    if (scene.mode == Mode::kIso) {
      o.rule.criterion = Criterion::kIso;
      o.rule.iso = scene.iso_value;
      o.composite = Composite::kDvr;  // opaque surface voxels: front to back, the first one wins
      o.appearance.lut = LutMode::kPhong;
    } else {
      o.rule = support_rule(scene.transfer_function, scene.mode == Mode::kMip);
      o.range_from_transfer_function = true;
      o.composite = scene.mode == Mode::kMip ? Composite::kMip : Composite::kDvr;
      o.appearance.lut = scene.mode == Mode::kDvr && scene.shading.enabled ? LutMode::kShadedValue : LutMode::kValue;
    }
    o.clipped.lut = o.appearance.lut;
    specs.push_back(o);
  }
  std::vector<ObjectRule> rules;
  for (const ObjectSpec& s : specs) {
    if (!s.rule.labels.empty() && !scene.labels)
      throw InputError(scene.file + ": method.objects: " + s.name + " selects labels, but the scene has no volume.labels");
    rules.push_back(s.rule);
  }
  const bool any_mip = std::any_of(specs.begin(), specs.end(), [](const ObjectSpec& s) { return s.composite == Composite::kMip; });
  st.two_level = options_.force_two_level || specs.size() > 1 || options_.global == Global::kMip ||
                 specs.front().composite == Composite::kSurface;
  // The single-buffer paths: DVR objects under global DVR, or one MIP object.
  if (!options_.force_two_level) {
    const bool all_dvr = std::all_of(specs.begin(), specs.end(), [](const ObjectSpec& s) { return s.composite == Composite::kDvr; });
    if (all_dvr && options_.global == Global::kDvr) st.two_level = false;
    if (specs.size() == 1 && specs.front().composite == Composite::kMip) st.two_level = false;
  }
  if (options_.back_to_front && (st.two_level || any_mip))
    throw InputError(options_.objects.empty() ? scene.file + ": method.order: back_to_front is for single-buffer DVR scenes"
                                              : scene.file + ": method.order: back_to_front is for single-buffer DVR scenes "
                                                             "(every object dvr, global dvr)");
  st.specs = specs;
  st.rules = rules;
  st.volumes.assign(1 + options_.series.size(), nullptr);
  st.volumes[0] = scene.volume;
  for (const std::string& f : options_.series) {
    st.series_files.push_back(relative_to_scene(f, scene.file));
  }
  st.cache.assign(st.volumes.size(), {});
  st.active = 0;
  if (st.empty) return;
  show(extract_volume(*st.volumes[0], nullptr, scene.volume_name));
  if (options_.series_index > 0) select_volume(static_cast<std::size_t>(options_.series_index));
}

// Extracts `volume` for the current rules, the objects' settings taken from `settings` (the
// volume shown before) or from the scene; touches no state, so a failure leaves the renderer as
// it was.
ShearWarpRenderer::Extracted ShearWarpRenderer::extract_volume(const Volume& volume, const std::vector<ObjectState>* settings,
                                                               const std::string& what) const {
  const State& st = *state_;
  const Scene& scene = *st.scene;
  if (scene.labels && scene.labels->dims() != volume.dims())
    throw InputError(what + ": dimensions differ from the label volume's");
  return adopt(extract(volume, scene.labels.get(), scene.window, st.rules, st.codec, options_.threads, options_.keep),
               settings);
}

ShearWarpRenderer::Extracted ShearWarpRenderer::adopt(Extraction ex, const std::vector<ObjectState>* settings) const {
  const State& st = *state_;
  const Scene& scene = *st.scene;
  Extracted out;
  out.grid = ex.grid;
  out.seconds = ex.seconds;
  out.scanned = ex.scanned;
  for (std::size_t i = 0; i < st.specs.size(); ++i) {
    ObjectState os;
    if (settings && i < settings->size()) {  // the settings of the volume shown before carry over
      os.spec = (*settings)[i].spec;
      os.tf = (*settings)[i].tf;
    } else {
      os.spec = st.specs[i];
      if (!os.spec.has_color) os.spec.color = scene.iso_color;
      os.tf = st.specs[i].has_transfer_function ? st.specs[i].transfer_function : scene.transfer_function;
    }
    os.max_magnitude = ex.objects[i].max_magnitude;
    os.cluster_culling = ex.objects[i].cluster_culling;
    os.copies = std::move(ex.objects[i].copies);
    out.voxels += ex.objects[i].voxels;
    out.objects.push_back(std::move(os));
  }
  return out;
}

void ShearWarpRenderer::show(Extracted fresh) {
  State& st = *state_;
  st.grid = fresh.grid;
  st.objects = std::move(fresh.objects);
  ++counters_.extractions;
  counters_.extraction_s = fresh.seconds;
  counters_.voxels_scanned = fresh.scanned;
  counters_.voxels_extracted = fresh.voxels;
  ++st.generation;
}

std::size_t ShearWarpRenderer::volume_count() const { return state_->volumes.size(); }

void ShearWarpRenderer::select_volume(std::size_t index) {
  State& st = *state_;
  if (value_sorted_) {
    if (index != 0) throw InputError(st.scene_file + ": method.series_index: a series needs the object path (mip: composite)");
    return;
  }
  if (index >= st.volumes.size())
    throw InputError(st.scene_file + ": method.series_index: " + std::to_string(index) + " is beyond the series (" +
                     std::to_string(st.volumes.size() - 1) + " files)");
  if (index == st.active || st.empty) return;
  State::Cached& in = st.cache[index];
  if (in.extracted) {
    std::vector<ObjectState> objects = std::move(in.objects);
    for (std::size_t i = 0; i < objects.size(); ++i) {
      objects[i].spec = st.objects[i].spec;
      objects[i].tf = st.objects[i].tf;
    }
    in.extracted = false;
    State::Cached& out = st.cache[st.active];
    out = {true, st.grid, std::move(st.objects)};
    st.grid = in.grid;
    st.objects = std::move(objects);
    st.active = index;
    ++st.generation;
    return;
  }
  // Load and extract before changing anything: a missing or bad file leaves the current volume.
  std::shared_ptr<const Volume> volume = st.volumes[index];
  const std::string what = st.series_files[index - 1].string();
  if (!volume) {
    auto v = std::make_shared<Volume>(io::read_volume(st.series_files[index - 1]));
    if (glm::any(glm::lessThan(v->dims(), glm::ivec3(2))))
      throw InputError(what + ": needs at least 2 voxels per axis for shearwarp");
    volume = std::move(v);
  }
  Extracted fresh = extract_volume(*volume, &st.objects, what);
  st.volumes[index] = volume;
  st.cache[st.active] = {true, st.grid, std::move(st.objects)};
  st.active = index;
  show(std::move(fresh));
}

std::vector<std::pair<std::string, double>> ShearWarpRenderer::prepare_stats() const {
  if (value_sorted_) return value_sorted_->prepare_stats();
  std::vector<std::pair<std::string, double>> out = {{"extraction_s", counters_.extraction_s},
                                                     {"scanned_voxels", static_cast<double>(counters_.voxels_scanned)},
                                                     {"extracted_voxels", static_cast<double>(counters_.voxels_extracted)}};
  for (const ObjectState& o : state_->objects)
    out.push_back({"voxels:" + o.spec.name, static_cast<double>(o.copies[2].size())});
  return out;
}

void ShearWarpRenderer::set_clip_planes(std::vector<ClipPlane> planes) {
  if (value_sorted_) throw InputError("shearwarp: clip_planes: clipping needs the object path (mip: composite)");
  state_->planes = std::move(planes);
  ++state_->generation;
}

void ShearWarpRenderer::set_clip_meshes(const std::vector<ClipMesh>& meshes) {
  if (value_sorted_) throw InputError("shearwarp: clip_meshes: clipping needs the object path (mip: composite)");
  state_->meshes = load_meshes(meshes, state_->scene_file);
  ++state_->generation;
}

void ShearWarpRenderer::set_appearance(std::size_t object, const Appearance& normal, const Appearance& clipped) {
  if (value_sorted_) throw InputError("shearwarp: the value-sorted path has no object appearance (mip: composite has)");
  ObjectState& o = state_->objects.at(object);
  if (o.spec.composite == Composite::kMip && (normal.lut != LutMode::kValue || clipped.lut != LutMode::kValue))
    throw InputError("shearwarp: " + o.spec.name + ": a mip object's lut must be value");
  if (o.spec.composite == Composite::kMip && clipped.opacity != 0.0f && clipped.opacity != normal.opacity)
    throw InputError("shearwarp: " + o.spec.name + ": a mip object's clipped voxels are removed (opacity 0) or drawn like the rest");
  o.spec.appearance = normal;
  o.spec.clipped = clipped;
  ++state_->generation;
}

void ShearWarpRenderer::set_transfer_function(std::size_t object, const TransferFunction& tf) {
  if (value_sorted_) {
    if (object != 0) throw std::out_of_range("shearwarp: the value-sorted path has one object");
    value_sorted_->set_transfer_function(tf);
    return;
  }
  State& st = *state_;
  ObjectState& o = st.objects.at(object);
  o.tf = tf;
  ++st.generation;
  // The scene-derived object holds the old function's opacity support only: a function visible
  // outside it needs those voxels, so the volume is extracted again before the next frame.
  if (o.spec.range_from_transfer_function) {
    const ObjectRule wider = support_rule(tf, o.spec.composite == Composite::kMip);
    const ObjectRule& now = st.rules.at(object);
    if (wider.range_lo < now.range_lo || wider.range_hi > now.range_hi) {
      st.rules[object] = wider;
      st.specs[object].rule = wider;
      o.spec.rule = wider;
      st.needs_extraction = true;
    }
  }
}

namespace {

// Whether a voxel can change the image under an appearance (001 §3.5). View-dependent tables
// (the contour intensity) are not consulted: the optimiser's result must hold for every view.
struct Contribution {
  Composite composite;
  Appearance appearance;
  const TransferFunction* tf;
  float max_magnitude;
  unsigned mip_floor = 0;  // MIP: the smallest 12-bit value with non-zero opacity
  std::vector<std::uint8_t> visible;  // per 12-bit value: alpha > 0
  std::uint8_t hidden_mask = 0;       // the direction cluster's bit of Attributes::hidden, when it applies

  bool operator()(std::uint16_t value, float magnitude, std::uint8_t hidden) const {
    if (!(appearance.opacity > 0.0f)) return false;
    if (hidden & hidden_mask) return false;
    if (composite == Composite::kMip) return q12(value) >= mip_floor;
    switch (appearance.lut) {
      case LutMode::kValue:
      case LutMode::kShadedValue:
        return visible[q12(value)] != 0;
      case LutMode::kGradientOpacity: {
        const float m = max_magnitude > 0.0f ? magnitude / max_magnitude : 0.0f;
        return visible[q12(value)] != 0 && static_cast<unsigned>(std::clamp(m * 16.0f, 0.0f, 15.0f)) > 0;
      }
      default:
        return true;
    }
  }
};

Contribution make_contribution(const ObjectState& o, const Appearance& a, bool optimize) {
  Contribution c{o.spec.composite, a, &o.tf, o.max_magnitude, 0, {}, 0};
  c.visible.assign(kLut, 1);
  if (!optimize) {
    c.appearance.opacity = 1.0f;
    c.appearance.lut = LutMode::kPhong;  // everything contributes
    c.composite = Composite::kDvr;
    return c;
  }
  c.mip_floor = kLut;
  for (int q = 0; q < kLut; ++q) {
    const float s = static_cast<float>(q) / (kLut - 1);
    c.visible[static_cast<std::size_t>(q)] = o.tf.evaluate(s).a > 0.0f;
    if (c.visible[static_cast<std::size_t>(q)] && c.mip_floor == static_cast<unsigned>(kLut)) c.mip_floor = static_cast<unsigned>(q);
  }
  return c;
}

}  // namespace

// Reorders every entry of one copy into its four blocks (clipped or not, contributing or not),
// keeping each block in extraction order, and rebuilds the renderable words of each block for
// its LUT mode. One scan with a counting sort per entry; no re-extraction.
// Whether an object's iso voxels may be culled per direction cluster: exact only while every voxel
// of the occluding layer is drawn opaque (opacity 1, a colour-only LUT mode, DVR or surface
// compositing) and nothing is clipped away (clipping would open the layer), and only where the
// extraction found it sound (ExtractedObject::cluster_culling).
static bool cluster_culling_applies(const ObjectState& o, bool clipping) {
  const LutMode lut = o.spec.appearance.lut;
  return o.cluster_culling && !clipping && o.spec.appearance.opacity >= 1.0f && o.spec.composite != Composite::kMip &&
         (lut == LutMode::kPhong || lut == LutMode::kContour || (lut == LutMode::kOutline && !o.spec.appearance.outline_opacity));
}

// `cluster`: the view's direction cluster, 4 * (ray travels -axis) + 2 * (s_u < 0) + (s_v < 0).
static void arrange_copy(ObjectState& o, int axis, int cluster, const std::vector<ClipPlane>& planes,
                         const std::vector<LoadedClipMesh>& meshes, const Grid& grid,
                         bool optimize, int threads) {
  RenderList& list = o.copies[static_cast<std::size_t>(axis)];
  Contribution normal = make_contribution(o, o.spec.appearance, optimize);
  const Contribution clipped = make_contribution(o, o.spec.clipped, optimize);
  // Iso-surface voxels behind an opaque layer of their own object, for this direction cluster.
  if (optimize && cluster_culling_applies(o, !planes.empty() || !meshes.empty()))
    normal.hidden_mask = static_cast<std::uint8_t>(1u << cluster);
  const std::array<int, 3> axes = copy_axes(axis);
  const int n = static_cast<int>(list.entries.size());
#pragma omp parallel num_threads(threads)
  {
    std::vector<std::uint32_t> words;
    std::vector<std::uint16_t> value, gradient;
    std::vector<float> magnitude;
    std::vector<std::uint8_t> key, hidden;
#pragma omp for schedule(dynamic, 4)
    for (int e = 0; e < n; ++e) {
      RenderListEntry& entry = list.entries[static_cast<std::size_t>(e)];
      const std::uint32_t b = entry.first, end = entry.last_in_slice, count = end - b;
      key.resize(count);
      std::array<std::uint32_t, 4> bucket{0, 0, 0, 0};
      for (std::uint32_t i = 0; i < count; ++i) {
        const std::uint32_t at = b + i;
        bool is_clipped = false;
        if (!planes.empty() || !meshes.empty()) {
          glm::dvec3 idx;
          idx[axes[0]] = entry.offset_u + Packed::u(list.words[at]);
          idx[axes[1]] = entry.offset_v + Packed::v(list.words[at]);
          idx[axes[2]] = entry.slice;
          const glm::dvec3 p = grid.origin + idx * grid.spacing;
          for (const ClipPlane& plane : planes)
            if (glm::dot(plane.normal, p) > plane.offset) {
              is_clipped = true;
              break;
            }
          for (std::size_t m = 0; m < meshes.size() && !is_clipped; ++m)
            is_clipped = meshes[m].test->inside(p) != meshes[m].keep_inside;
        }
        const Contribution& c = is_clipped ? clipped : normal;
        const bool contributes = c(list.attributes.value[at], list.attributes.magnitude[at], list.attributes.hidden[at]);
        key[i] = static_cast<std::uint8_t>((is_clipped ? 2 : 0) + (contributes ? 0 : 1));
        ++bucket[key[i]];
      }
      std::array<std::uint32_t, 4> start{0, bucket[0], bucket[0] + bucket[1], bucket[0] + bucket[1] + bucket[2]};
      entry.last = b + start[1];
      entry.first_clipped = b + start[2];
      entry.last_clipped = b + start[3];
      words.resize(count);
      value.resize(count);
      gradient.resize(count);
      magnitude.resize(count);
      hidden.resize(count);
      for (std::uint32_t i = 0; i < count; ++i) {
        const std::uint32_t to = start[key[i]]++;
        const std::uint32_t at = b + i;
        words[to] = list.words[at];
        value[to] = list.attributes.value[at];
        gradient[to] = list.attributes.gradient[at];
        magnitude[to] = list.attributes.magnitude[at];
        hidden[to] = list.attributes.hidden[at];
      }
      for (std::uint32_t i = 0; i < count; ++i) {
        const bool in_clipped = b + i >= entry.first_clipped;
        const LutMode mode = in_clipped ? o.spec.clipped.lut : o.spec.appearance.lut;
        list.words[b + i] = make_word(words[i], mode, value[i], gradient[i], magnitude[i], o.max_magnitude);
        list.attributes.value[b + i] = value[i];
        list.attributes.gradient[b + i] = gradient[i];
        list.attributes.magnitude[b + i] = magnitude[i];
        list.attributes.hidden[b + i] = hidden[i];
      }
    }
  }
}

void warp_base_plane(const View& view, const Grid& g, const ShearFactorization& f, const glm::vec4* base,
                     const BaseBox& box, const glm::vec4& background, Image& image, int threads) {
  // The ray of a pixel meets the base plane (w = 0) at (P_u + s_u P_w + t_u, P_v + s_v P_w + t_v),
  // P the ray origin in grid coordinates.
  const int W = f.width, H = f.height;
  const std::size_t stride = f.stride();
  const auto base_point = [&](double px, double py) {
    const Ray ray = view.pixel_ray(px, py);
    const glm::dvec3 P = (ray.origin - g.origin) / g.spacing;
    return glm::dvec2(P[f.u_axis] + f.su * P[f.w_axis] + f.tu, P[f.v_axis] + f.sv * P[f.w_axis] + f.tv);
  };
  const glm::dvec2 b00 = base_point(0.5, 0.5);
  const glm::dvec2 bx = base_point(1.5, 0.5) - b00, by = base_point(0.5, 1.5) - b00;
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int y = 0; y < view.height; ++y) {
    const glm::dvec2 row = b00 + by * static_cast<double>(y);
    glm::vec4* out = &image.at(0, y);
    // The x for which (bu, bv) is within a pixel of the box: two linear inequalities each.
    double x0 = 0.0, x1 = view.width - 1.0;
    const auto clip = [&x0, &x1](double start, double slope, double lo, double hi) {
      if (std::abs(slope) < 1e-12) {
        if (!(start > lo && start < hi)) x1 = -1.0;
        return;
      }
      double a = (lo - start) / slope, b = (hi - start) / slope;
      if (a > b) std::swap(a, b);
      x0 = std::max(x0, std::floor(a));
      x1 = std::min(x1, std::ceil(b));
    };
    clip(row.x, bx.x, box.u0 - 1.0, box.u1 + 1.0);
    clip(row.y, bx.y, box.v0 - 1.0, box.v1 + 1.0);
    if (x1 < x0) continue;
    double bu = row.x + bx.x * x0, bv = row.y + bx.y * x0;
    for (int x = static_cast<int>(x0); x <= static_cast<int>(x1); ++x, bu += bx.x, bv += bx.y) {
      if (!(bu > -1.0 && bv > -1.0 && bu < W && bv < H)) continue;
      const int iu = std::min(static_cast<int>(std::floor(bu)), W - 1), iv = std::min(static_cast<int>(std::floor(bv)), H - 1);
      const float au = std::min(1.0f, static_cast<float>(bu - iu)), av = std::min(1.0f, static_cast<float>(bv - iv));
      const glm::vec4* p = base + static_cast<std::size_t>(iv + 1) * stride + static_cast<std::size_t>(iu + 1);
      const glm::vec4 c = (p[0] * (1.0f - au) + p[1] * au) * (1.0f - av) + (p[stride] * (1.0f - au) + p[stride + 1] * au) * av;
      out[x] = c + (1.0f - c.a) * background;
    }
  }
}

Image ShearWarpRenderer::render(const View& view, FrameStats& stats) {
  State& st = *state_;
  const Scene& scene = *st.scene;
  if (value_sorted_) {
    Image image = value_sorted_->render(view, stats);
    counters_.extractions = value_sorted_->counters().extractions;
    counters_.extraction_s = value_sorted_->counters().extraction_s;
    counters_.voxels_extracted = value_sorted_->counters().candidates;
    return image;
  }
  const glm::vec4 background = scene.background;
  const auto t_start = Clock::now();
  Image image(view.width, view.height, background);
  if (st.empty || st.objects.empty()) return image;
  if (view.projection != Projection::kOrthographic)
    throw InputError(scene.file + ": camera.projection: shearwarp renders parallel projections "
                     "(docs/shearwarp.md says what perspective would take)");
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  if (st.needs_extraction) {
    show(extract_volume(*st.volumes[st.active], &st.objects, scene.volume_name));
    for (State::Cached& c : st.cache) c = {};  // the other volumes' lists have the old support too
    st.needs_extraction = false;
  }
  const auto t0 = Clock::now();

  // The factorisation (shear_factorization.h): principal axis w, the shear (s_u, s_v) per slice,
  // the translation that keeps the base plane non-negative.
  const glm::dvec3 d = glm::normalize(view.forward);
  const Grid& g = st.grid;
  const ShearFactorization sf = factorize(view.forward, g.dims);
  const int w_axis = sf.w_axis;
  const double su = sf.su, sv = sf.sv, tu = sf.tu, tv = sf.tv;
  const int W = sf.width, H = sf.height;
  const bool forward_w = sf.forward_w;

  // Lazy reordering (clipping and the optimiser) of the copy this view uses.
  const int cluster = sf.cluster();
  for (ObjectState& o : st.objects) {
    const std::size_t a = static_cast<std::size_t>(w_axis);
    const bool cluster_matters = options_.optimize && cluster_culling_applies(o, st.clipping());
    if (o.arranged[a] != st.generation || (cluster_matters && o.arranged_cluster[a] != cluster)) {
      arrange_copy(o, w_axis, cluster, st.planes, st.meshes, g, options_.optimize, threads);
      o.arranged[a] = st.generation;
      o.arranged_cluster[a] = cluster;
      ++counters_.reorders;
    }
  }
  const auto t1 = Clock::now();

  // Per-view tables: opacity corrected for the slice spacing along the rays, h / |d_w|.
  const double slice_distance = g.spacing / std::abs(d[w_axis]);
  const float k = static_cast<float>(slice_distance / scene.reference_length);
  const std::size_t n_objects = st.objects.size();
  st.straight.assign(n_objects, {});
  st.raw.assign(n_objects, {});
  st.associated.assign(n_objects, {});
  st.contour.assign(n_objects, {});
  st.luts.assign(n_objects, {});
  bool need_correction_table = false;  // only the gradient-opacity mode corrects per voxel
  for (const ObjectState& o : st.objects)
    need_correction_table = need_correction_table || o.spec.appearance.lut == LutMode::kGradientOpacity ||
                            (st.clipping() && o.spec.clipped.lut == LutMode::kGradientOpacity);
  st.corrections.clear();
  if (need_correction_table) st.corrections.emplace_back(k);
  const glm::vec3 to_viewer = glm::vec3(-d);
  const glm::vec3 light = light_to_world(view, scene.shading);
  bool need_phong = false;
  for (const ObjectState& o : st.objects)
    need_phong = need_phong || uses_phong(o.spec.appearance.lut) || uses_phong(o.spec.clipped.lut);
  const int codes = st.codec.size();
  if (need_phong) {
    st.diffuse.assign(static_cast<std::size_t>(codes), 1.0f);
    st.specular.assign(static_cast<std::size_t>(codes), 0.0f);
    const Shading& sh = scene.shading;
    const bool lit = scene.shading.enabled;
    const glm::vec3 h = glm::normalize(light + to_viewer);
    for (int c = 0; c < codes && lit; ++c) {
      glm::vec3 n = c == GradientCodec::kZero ? to_viewer : st.codec.direction(static_cast<std::uint16_t>(c));
      if (glm::dot(n, to_viewer) < 0.0f) n = -n;  // two-sided
      const float diffuse = std::max(0.0f, glm::dot(n, light));
      st.diffuse[static_cast<std::size_t>(c)] = sh.ambient + sh.diffuse * diffuse;
      st.specular[static_cast<std::size_t>(c)] =
          diffuse > 0.0f ? sh.specular * std::pow(std::max(0.0f, glm::dot(n, h)), sh.shininess) : 0.0f;
    }
  }
  for (std::size_t oi = 0; oi < n_objects; ++oi) {
    ObjectState& o = st.objects[oi];
    const std::array<const Appearance*, 2> appearances{&o.spec.appearance, &o.spec.clipped};
    if (uses_contour(o.spec.appearance.lut) || uses_contour(o.spec.clipped.lut)) {
      std::vector<float>& c = st.contour[oi];
      c.assign(static_cast<std::size_t>(codes), 0.0f);
      for (int code = 1; code < codes; ++code)
        c[static_cast<std::size_t>(code)] = std::pow(
            std::max(0.0f, 1.0f - std::abs(glm::dot(st.codec.direction(static_cast<std::uint16_t>(code)), to_viewer))),
            o.spec.contour_exponent);
    }
    // The clipped block's tables only when something can be clipped.
    for (std::size_t b = 0; b < (st.clipping() ? 2u : 1u); ++b) {
      const Appearance& a = *appearances[b];
      BlockLut& L = st.luts[oi][b];
      L.mode = a.lut;
      L.diffuse = need_phong ? st.diffuse.data() : nullptr;
      L.specular = need_phong ? st.specular.data() : nullptr;
      L.contour = st.contour[oi].empty() ? nullptr : st.contour[oi].data();
      L.correction = need_correction_table ? &st.corrections[0] : nullptr;
      for (int m = 0; m < 16; ++m) L.weight[static_cast<std::size_t>(m)] = static_cast<float>(m) / 15.0f;
      L.color = o.spec.color;
      L.contour_color = o.spec.contour_color;
      L.opacity = a.opacity;
      L.outline_opacity = a.outline_opacity;
      L.code14 = st.codec.bits() == 14;
      const bool mip = o.spec.composite == Composite::kMip;
      const bool value_lut = mip || a.lut == LutMode::kValue || a.lut == LutMode::kShadedValue ||
                             a.lut == LutMode::kGradientOpacity;
      if (!value_lut) continue;  // the surface modes read no transfer function
      std::vector<glm::vec4>& straight = st.straight[oi][b];
      std::vector<glm::vec4>& raw = st.raw[oi][b];
      std::vector<glm::vec4>& assoc = st.associated[oi][b];
      raw.resize(kLut);
      straight.resize(kLut);
      assoc.resize(kLut);
      for (int q = 0; q < kLut; ++q) {
        glm::vec4 c = o.tf.evaluate(static_cast<float>(q) / (kLut - 1));
        c.a *= a.opacity;
        raw[static_cast<std::size_t>(q)] = c;
        // MIP: classified once, no segment, no correction (docs/optical-model.md).
        const float corrected = mip || !(c.a > 0.0f) ? c.a : c.a >= 1.0f ? 1.0f : -std::expm1(k * std::log1p(-c.a));
        straight[static_cast<std::size_t>(q)] = glm::vec4(glm::vec3(c), corrected);
        assoc[static_cast<std::size_t>(q)] = glm::vec4(glm::vec3(c) * corrected, corrected);
      }
      L.straight = straight.data();
      L.raw = raw.data();
      L.associated = assoc.data();
      L.mip_floor = kLut;
      for (int q = 0; q < kLut; ++q)
        if (straight[static_cast<std::size_t>(q)].a > 0.0f) {
          L.mip_floor = static_cast<unsigned>(q);
          break;
        }
    }
  }
  const auto t2 = Clock::now();
  counters_.tables_ms = ms_between(t1, t2);

  // The merged entries of every object for this copy, in front-to-back (or back-to-front) order.
  struct Item {
    int slice;
    std::uint16_t object;
    const RenderListEntry* entry;
  };
  std::vector<Item> items;
  for (std::size_t oi = 0; oi < n_objects; ++oi)
    for (const RenderListEntry& e : st.objects[oi].copies[static_cast<std::size_t>(w_axis)].entries)
      items.push_back({e.slice, static_cast<std::uint16_t>(oi), &e});
  const bool ascending = forward_w != options_.back_to_front;
  std::stable_sort(items.begin(), items.end(), [ascending](const Item& a, const Item& b) {
    return ascending ? a.slice < b.slice : a.slice > b.slice;
  });

  // Base-plane buffers with a one-pixel border of zeros (the warp reads past the edges without tests):
  // pixel (row, column) is at (row + 1) * stride + column + 1.
  const std::size_t stride = static_cast<std::size_t>(W) + 2;
  const std::size_t pixels = stride * static_cast<std::size_t>(H + 2);
  // Pixel indices are 32-bit (the union-find); the buffers: colour and the next-open index, plus
  // the object buffer's colour, id, value and flag with two-level compositing.
  if (pixels >= (std::size_t{1} << 32))
    throw InputError(scene.file + ": the base plane of " + std::to_string(W) + " x " + std::to_string(H) +
                     " pixels is beyond shearwarp's 2^32");
  check_memory(static_cast<std::uint64_t>(pixels) * (st.two_level ? 45u : 20u), "shearwarp: the base plane");
  // The base-plane rectangle any voxel can reach this frame: the warp maps only the pixels over it.
  int box_u0 = W, box_u1 = -1, box_v0 = H, box_v1 = -1;
  for (const Item& item : items) {
    const RenderListEntry& e = *item.entry;
    const int ou = static_cast<int>(std::floor(su * e.slice + tu + 0.5)) + e.offset_u;
    const int ov = static_cast<int>(std::floor(sv * e.slice + tv + 0.5)) + e.offset_v;
    box_u0 = std::min(box_u0, ou + e.u_min);
    box_u1 = std::max(box_u1, ou + e.u_max);
    box_v0 = std::min(box_v0, ov + e.v_min);
    box_v1 = std::max(box_v1, ov + e.v_max);
  }
  const bool single_mip = !st.two_level && st.objects.front().spec.composite == Composite::kMip;
  if (st.buffer_stride != stride || st.buffer_pixels != pixels) {
    st.global.assign(pixels, glm::vec4(0.0f));
    st.next_open.resize(pixels);
    for (std::size_t p = 0; p < pixels; ++p) st.next_open[p] = static_cast<std::uint32_t>(p);
    st.buffer_stride = stride;
    st.buffer_pixels = pixels;
  } else {
    // Only what the last frame wrote is not zero.
    const int c0 = st.dirty_c0, n = st.dirty_c1 - st.dirty_c0 + 1;
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int r = st.dirty_r0; r <= st.dirty_r1; ++r) {
      const std::size_t at = static_cast<std::size_t>(r) * stride + static_cast<std::size_t>(c0);
      std::fill_n(st.global.begin() + static_cast<std::ptrdiff_t>(at), n, glm::vec4(0.0f));
      for (int c = 0; c < n; ++c) st.next_open[at + static_cast<std::size_t>(c)] = static_cast<std::uint32_t>(at + static_cast<std::size_t>(c));
    }
  }
  // This frame writes inside the voxels' box (padded: +1).
  st.dirty_r0 = std::max(0, box_v0 + 1);
  st.dirty_r1 = std::min(H + 1, box_v1 + 1);
  st.dirty_c0 = std::max(0, box_u0 + 1);
  st.dirty_c1 = std::min(W + 1, box_u1 + 1);
  if (single_mip) st.qmax.assign(pixels, -1);
  if (st.two_level) {
    st.local.assign(pixels, glm::vec4(0.0f));
    st.id.assign(pixels, -1);
    st.qmax.assign(pixels, -1);
    st.hit.assign(pixels, 0);
  }
  const float et = static_cast<float>(options_.early_termination);
  const bool global_mip = options_.global == Global::kMip;

  const auto t_setup = Clock::now();
  // Bands of base-plane rows: every pixel is composited by one thread, in the same entry order
  // whatever the number of bands, so the image does not depend on the thread count.
  const int band_rows = std::max(8, (H + 4 * threads - 1) / (4 * threads));
  const int bands = (H + band_rows - 1) / band_rows;
  std::uint64_t visited = 0, composited = 0;

  // A representative of a local segment: DVR and surface hold associated RGBA, MIP the largest
  // 12-bit value, classified here.
  const auto representative = [&](std::size_t p) -> glm::vec4 {
    const int o = st.id[p];
    if (o < 0) return glm::vec4(0.0f);
    if (st.objects[static_cast<std::size_t>(o)].spec.composite == Composite::kMip) {
      if (st.qmax[p] < 0) return glm::vec4(0.0f);
      const glm::vec4& c = st.straight[static_cast<std::size_t>(o)][0][static_cast<std::size_t>(st.qmax[p])];
      return glm::vec4(glm::vec3(c) * c.a, c.a);
    }
    return st.local[p];
  };
  const auto flush = [&](std::size_t p) {
    const glm::vec4 r = representative(p);
    glm::vec4& G = st.global[p];
    if (global_mip) G = glm::max(G, r);
    else G += (1.0f - G.a) * r;
    st.local[p] = glm::vec4(0.0f);
    st.qmax[p] = -1;
    st.hit[p] = 0;
  };

#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) reduction(+ : visited, composited)
  for (int band = 0; band < bands; ++band) {
    const int r0 = band * band_rows, r1 = std::min(H, r0 + band_rows);
    for (const Item& item : items) {
      const RenderListEntry& e = *item.entry;
      const ObjectState& o = st.objects[item.object];
      const RenderList& list = o.copies[static_cast<std::size_t>(w_axis)];
      const int ou = static_cast<int>(std::floor(su * e.slice + tu + 0.5)) + e.offset_u;
      const int ov = static_cast<int>(std::floor(sv * e.slice + tv + 0.5)) + e.offset_v;
      const std::size_t origin = static_cast<std::size_t>(ov + 1) * stride + static_cast<std::size_t>(ou + 1);
      const auto at = [origin, stride](std::uint32_t w) { return origin + Packed::v(w) * stride + Packed::u(w); };
      const int vlo = std::clamp(r0 - ov, 0, kTile), vhi = std::clamp(r1 - ov, 0, kTile);
      if (vlo >= vhi) continue;
      for (int block = 0; block < 2; ++block) {
        // A MIP object's clipped voxels are removed (opacity 0) or drawn like the rest (its maximum
        // is classified once, with the object's settings).
        if (block == 1 && o.spec.composite == Composite::kMip && !(o.spec.clipped.opacity > 0.0f)) continue;
        const std::uint32_t* begin = list.words.data() + (block == 0 ? e.first : e.first_clipped);
        const std::uint32_t* end = list.words.data() + (block == 0 ? e.last : e.last_clipped);
        if (begin == end) continue;
        const std::uint32_t* lo = std::lower_bound(begin, end, static_cast<std::uint32_t>(vlo) << 8,
                                                   [](std::uint32_t w, std::uint32_t key) { return Packed::position(w) < key; });
        const std::uint32_t* hi = std::lower_bound(lo, end, static_cast<std::uint32_t>(vhi) << 8,
                                                   [](std::uint32_t w, std::uint32_t key) { return Packed::position(w) < key; });
        if (lo == hi) continue;
        visited += static_cast<std::uint64_t>(hi - lo);
        const BlockLut& L = st.luts[item.object][static_cast<std::size_t>(block)];
        const std::uint16_t* values = list.attributes.value.data() + (lo - list.words.data());
        const auto run = [&]<LutMode M>() {
          std::uint64_t n = 0;
          if (!st.two_level && !single_mip) {
            if (options_.back_to_front) {
              for (const std::uint32_t* w = lo; w != hi; ++w) {
                glm::vec4& G = st.global[at(*w)];
                const glm::vec4 c = voxel_color<M>(L, *w, values[w - lo]);
                G = c + (1.0f - c.a) * G;
                ++n;
              }
            } else {
              // Skip runs of voxels over saturated pixels: the block is sorted by (v, u), so the
              // first voxel at or after the row's next open pixel is one binary search away. The
              // padding column ends every row and is never saturated.
              std::uint32_t* next = st.next_open.data();
              const auto open = [next](std::uint32_t q) {
                while (next[q] != q) {
                  next[q] = next[next[q]];  // path halving
                  q = next[q];
                }
                return q;
              };
              const std::uint32_t* w = lo;
              while (w != hi) {
                const std::uint32_t p = static_cast<std::uint32_t>(at(*w));
                const std::uint32_t q = open(p);
                if (q != p) {
                  const unsigned v = Packed::v(*w);
                  const std::size_t row = origin + static_cast<std::size_t>(v) * stride;  // u = 0 of this row
                  const std::uint32_t key = (v << 8) + static_cast<std::uint32_t>(std::min<std::size_t>(q - row, kTile));
                  // Galloping search: most skips are short (a thin surface), some cross a whole row.
                  const auto before = [key](std::uint32_t x) { return Packed::position(x) < key; };
                  const std::uint32_t* from = w + 1;
                  std::ptrdiff_t step = 1;
                  while (step < hi - from && before(from[step])) from += step, step *= 2;
                  w = std::partition_point(from, from + std::min(step, static_cast<std::ptrdiff_t>(hi - from)), before);
                  continue;
                }
                glm::vec4& G = st.global[p];
                const glm::vec4 c = voxel_color<M>(L, *w, values[w - lo]);
                G += (1.0f - G.a) * c;
                if (G.a >= et) next[p] = p + 1;
                ++n;
                ++w;
              }
            }
          } else if (single_mip) {
            for (const std::uint32_t* w = lo; w != hi; ++w) {
              std::int32_t& q = st.qmax[at(*w)];
              q = std::max(q, static_cast<std::int32_t>(Packed::main12(*w)));
              ++n;
            }
          } else {
            // Segments are made of contributing voxels only: a transparent voxel (a MIP voxel below
            // the first visible value) neither opens a segment nor takes a surface's place, so the
            // optimiser, which removes exactly those, cannot change the image.
            const Composite comp = o.spec.composite;
            for (const std::uint32_t* w = lo; w != hi; ++w) {
              const std::size_t p = at(*w);
              if (!global_mip && st.global[p].a >= et) continue;
              const unsigned q = Packed::main12(*w);
              glm::vec4 c(0.0f);
              if (comp == Composite::kMip) {
                if (q < L.mip_floor) continue;
              } else {
                c = voxel_color<M>(L, *w, values[w - lo]);
                if (!(c.a > 0.0f)) continue;
              }
              if (st.id[p] != item.object) {
                if (st.id[p] >= 0) flush(p);
                st.id[p] = item.object;
              }
              ++n;
              if (comp == Composite::kMip) {
                st.qmax[p] = std::max(st.qmax[p], static_cast<std::int32_t>(q));
              } else if (comp == Composite::kSurface) {
                if (!st.hit[p]) st.local[p] = c, st.hit[p] = 1;
              } else {
                glm::vec4& l = st.local[p];
                l += (1.0f - l.a) * c;
              }
            }
          }
          composited += n;
        };
        switch (L.mode) {
          case LutMode::kValue: run.template operator()<LutMode::kValue>(); break;
          case LutMode::kShadedValue: run.template operator()<LutMode::kShadedValue>(); break;
          case LutMode::kGradientOpacity: run.template operator()<LutMode::kGradientOpacity>(); break;
          case LutMode::kPhong: run.template operator()<LutMode::kPhong>(); break;
          case LutMode::kOutline: run.template operator()<LutMode::kOutline>(); break;
          case LutMode::kContour: run.template operator()<LutMode::kContour>(); break;
        }
      }
    }
    // The front-most segments still in the object buffer (000 §3.4), and MIP's classification.
    for (int r = r0; r < r1; ++r)
      for (int x = 0; x < W; ++x) {
        const std::size_t p = static_cast<std::size_t>(r + 1) * stride + static_cast<std::size_t>(x + 1);
        if (st.two_level) {
          if (st.id[p] >= 0) flush(p);
        } else if (single_mip && st.qmax[p] >= 0) {
          const glm::vec4& c = st.straight[0][0][static_cast<std::size_t>(st.qmax[p])];
          st.global[p] = glm::vec4(glm::vec3(c) * c.a, c.a);
        }
      }
  }
  const auto t3 = Clock::now();

  warp_base_plane(view, g, sf, st.global.data(), {box_u0, box_u1, box_v0, box_v1}, background, image, threads);
  const auto t4 = Clock::now();
  stats.phases_ms.push_back({"image", ms_between(t_start, t0)});
  stats.phases_ms.push_back({"reorder", ms_between(t0, t1)});
  stats.phases_ms.push_back({"tables", ms_between(t1, t2)});
  stats.phases_ms.push_back({"setup", ms_between(t2, t_setup)});
  stats.phases_ms.push_back({"shear", ms_between(t_setup, t3)});
  stats.phases_ms.push_back({"warp", ms_between(t3, t4)});
  stats.voxels += visited;
  stats.samples += composited;
  return image;
}

void register_methods() {
  register_method(
      "shearwarp",
      "RenderList voxel enumeration with shear/warp projection (000 ch. 3-4, 001). Parallel projection.\n"
      "  objects          [{name, labels: [ids], range: [lo, hi], extract: all|iso|gradient, iso,\n"
      "                     gradient_threshold, composite: dvr|mip|surface, lut, opacity, outline_opacity,\n"
      "                     transfer_function, color, contour_color, contour_exponent,\n"
      "                     clipped: {lut, opacity, outline_opacity}}]; default: one object from the scene's mode\n"
      "  lut              value | shaded | gradient_opacity | phong | outline | contour\n"
      "  global           dvr (default) | mip: how objects combine (two-level rendering)\n"
      "  buffers          auto (default: one buffer where it suffices) | two_level\n"
      "  clip_planes      [{normal: [x, y, z], offset: d}]: dot(normal, p) > d is clipped\n"
      "  clip_meshes      [{file: closed .obj or .stl, keep: outside (default) | inside}]\n"
      "  gradient_bits    12 (default, octahedral) | 14 (polar, 7 + 7 bits)\n"
      "  early_termination  skip voxels at pixels this opaque (default 1: exact)\n"
      "  order            front_to_back (default) | back_to_front (the paper's; single-buffer DVR)\n"
      "  optimize         move non-contributing voxels behind `last` (default true); value-sorted path:\n"
      "                   skip the entries below the transfer function's floor\n"
      "  Modes mip, lmip, dmip (docs/mip.md):\n"
      "  mip              auto (default: value_sorted unless objects, clipping, series, buffers, global or\n"
      "                   order need the object path) | value_sorted | composite (the object path, mode mip)\n"
      "                   | contours (MIP of contours: voxels by gradient code, sorted by magnitude)\n"
      "  window           {center, width}: a grey ramp replacing the transfer function (normalised values)\n"
      "  elimination      none (default) | fast | full | view_sets (fast + the 12 view-set lists); mode mip\n"
      "  elimination_distance  full: ray-bundle reach in voxels (default 10)\n"
      "  elimination_tolerance  normalised (default 0: exact; t: error at most t)\n"
      "  preview_voxels   project only this many of the highest-valued voxels (default 0: all)\n"
      "  preview_ms       as many as the measured rate projects in this time (default 0: no limit)\n"
      "  lmip_rule        exact (default) | two_buffer (000 4.1.4's z[]/zb[] rules as printed)\n"
      "  contours         {exponent (4), threshold (0.1), magnitude: [lo, hi] relative (0, 0.5)}\n",
      [](const MethodOptions& o) { return std::make_unique<ShearWarpRenderer>(parse_shear_warp_options(o)); });
  void register_mipcells();  // voxellist/mip_cells.h (declared here to leave this file's includes alone)
  register_mipcells();
}

void ShearWarpRenderer::prepare_extracted(const Scene& scene,
                                          const std::function<Extraction(const std::vector<ObjectSpec>&)>& lists) {
  // prepare() on a one-voxel stand-in sets up the objects and returns before extracting; the
  // stand-in labels let label rules through (the lists' supplier answers for them).
  Scene settings = scene;
  settings.volume = std::make_shared<Volume>(glm::ivec3(1), ScalarType::kUint8);
  settings.labels = settings.volume;
  prepare(settings);
  if (value_sorted_)
    throw InputError(scene.file + ": mode " + std::string(to_string(scene.mode)) +
                     ": the value-sorted path builds lists of its own; supplied lists take the object path "
                     "(mode mip with method.mip: composite)");
  State& st = *state_;
  st.scene = &scene;
  st.volumes[0] = scene.volume;
  Extraction ex = lists(st.specs);
  HVR_CHECK_EQ(ex.objects.size(), st.specs.size());
  st.empty = glm::any(glm::lessThan(ex.grid.dims, glm::ivec3(2)));
  show(adopt(std::move(ex), nullptr));
}

}  // namespace hvr::voxellist
