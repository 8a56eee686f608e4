// hvr pack: a scene's shearwarp voxel lists as a .hvrl file (000 ch. 5, docs/hvrl.md); and
// hvr render FILE.hvrl: those lists, decoded, through shearwarp.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>

#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/json_reader.h"
#include "voxellist/codec.h"
#include "voxellist/shear_warp.h"

namespace hvr::app {

namespace {

using voxellist::channel::kGradient;
using voxellist::channel::kHidden;
using voxellist::channel::kMagnitude;
using voxellist::channel::kValue;

// The channels shear_warp.cpp reads for an object: the value with a value LUT and for MIP, the
// gradient code with a shaded mode, the magnitude with gradient-weighted opacity.
unsigned needed_channels(const voxellist::ObjectSpec& spec) {
  using voxellist::LutMode;
  unsigned c = 0;
  for (const LutMode m : {spec.appearance.lut, spec.clipped.lut}) {
    if (spec.composite == voxellist::Composite::kMip || m == LutMode::kValue || m == LutMode::kShadedValue ||
        m == LutMode::kGradientOpacity)
      c |= kValue;
    if (m == LutMode::kShadedValue || m == LutMode::kPhong || m == LutMode::kOutline || m == LutMode::kContour) c |= kGradient;
    if (m == LutMode::kGradientOpacity) c |= kMagnitude;
  }
  return c;
}

// The shearwarp options of a scene (its own when it names shearwarp, else the defaults), with
// what a .hvrl cannot carry refused.
voxellist::ShearWarpOptions packable_options(const Scene& scene, const nlohmann::json& options, int threads) {
  MethodOptions mo;
  mo.json = options;
  mo.file = scene.file;
  mo.threads = threads;
  voxellist::ShearWarpOptions o = voxellist::parse_shear_warp_options(mo);
  if (!o.series.empty()) throw InputError(scene.file + ": method.series: a .hvrl holds the lists of one volume");
  if (!o.clip_meshes.empty())
    throw InputError(scene.file + ": method.clip_meshes: a .hvrl holds no meshes (method.clip_planes are kept)");
  return o;
}

std::string criterion_name(voxellist::Criterion c) {
  return c == voxellist::Criterion::kIso ? "iso" : c == voxellist::Criterion::kGradient ? "gradient" : "all";
}

std::uint64_t deflated_size(const std::string& raw) { return voxellist::codec::deflate(raw).size(); }

// Sizes to compare the file with (zlib level 9, the deflate stream gzip -9 writes): the volume as
// stored and as 16-bit normalised samples (the list's value precision), and the plain list of
// 16-bit x, y, z, value and gradient code per voxel.
nlohmann::json baselines(const Scene& scene, const voxellist::Hvrl& file) {
  const Volume& v = *scene.volume;
  const auto* p = static_cast<const char*>(v.data());
  const std::string stored(p, v.size_bytes());
  std::string samples16;
  samples16.reserve(2 * v.voxel_count());
  for (const float s : normalised_samples(v, scene.window)) {
    const auto q = static_cast<std::uint16_t>(std::lround(std::clamp(s, 0.0f, 1.0f) * 65535.0f));
    samples16.push_back(static_cast<char>(q & 0xFFu));
    samples16.push_back(static_cast<char>(q >> 8));
  }
  std::string list;
  for (const voxellist::HvrlObject& o : file.objects)
    for (const voxellist::CodedVoxel& c : o.voxels)
      for (const std::uint16_t w : {c.x, c.y, c.z, c.value, c.gradient}) {
        list.push_back(static_cast<char>(w & 0xFFu));
        list.push_back(static_cast<char>(w >> 8));
      }
  return {{"volume_as_stored", deflated_size(stored)},
          {"volume_uint16", deflated_size(samples16)},
          {"list_raw", list.size()},
          {"list_raw_deflated", deflated_size(list)}};
}

}  // namespace

void add_pack_command(CLI::App& app) {
  struct Args {
    std::string scene, output, channels;
    std::vector<std::string> sets;
    int threads = 0, block_voxels = 16384;
    bool stats = false;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("pack", "Store a scene's shearwarp voxel lists, compressed, as a .hvrl file");
  cmd->add_option("scene", args->scene, "Scene JSON file (omit for the built-in Marschner–Lobb scene)");
  cmd->add_option("-o,--output", args->output, "Output .hvrl file")->required();
  cmd->add_option("--set", args->sets, "Override a scene key: key.path=value (JSON value); repeatable")
      ->allow_extra_args(false);
  cmd->add_option("--channels", args->channels,
                  "Channels besides positions: value,gradient,magnitude,hidden | all | none "
                  "(default: those the scene's rendering reads)");
  cmd->add_option("--block-voxels", args->block_voxels, "Voxels per block, at least (whole slices)")
      ->check(CLI::Range(1, 1 << 30));
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_flag("--stats", args->stats, "Print the sizes (bytes, bits per voxel, zlib baselines) as JSON on stdout");
  cmd->callback([args] {
    if (std::filesystem::path(args->output).extension() != ".hvrl")
      throw InputError("pack: -o " + args->output + ": the output must end in .hvrl");
    const std::optional<unsigned> forced =
        args->channels.empty() ? std::nullopt : std::optional<unsigned>(voxellist::parse_channels(args->channels, "pack: --channels"));
    nlohmann::json doc = args->scene.empty() ? default_scene_json() : read_scene_json(args->scene);
    for (const auto& o : args->sets) apply_override(doc, o);
    const std::string file = args->scene.empty() ? "<built-in scene>" : args->scene;
    const std::filesystem::path base =
        args->scene.empty() ? std::filesystem::current_path() : std::filesystem::path(args->scene).parent_path();
    const Scene scene = parse_scene(doc, file, base);
    if (!scene.volume) throw InputError(file + ": mesh: hvr pack stores the voxel lists of a volume (give \"volume\")");
    if (scene.clip) throw InputError(file + ": clip: a .hvrl does not hold the scene's clip geometry (method.clip_planes are kept)");
    if (scene.spherical) throw InputError(file + ": volume: a .hvrl holds Cartesian grids only (this volume is spherical)");
    nlohmann::json method = scene.method_name == "shearwarp" ? scene.method_options : nlohmann::json::object();
    // MIP takes the value-sorted path by default, whose lists are not RenderLists; the file holds
    // the object path's (the same maximum per ray).
    if (scene.mode == Mode::kMip && !method.contains("mip")) method["mip"] = "composite";
    const voxellist::ShearWarpOptions options = packable_options(scene, method, args->threads);

    const auto t0 = std::chrono::steady_clock::now();
    voxellist::Hvrl packed;
    voxellist::ShearWarpRenderer renderer(options);
    renderer.prepare_extracted(scene, [&](const std::vector<voxellist::ObjectSpec>& specs) {
      std::vector<voxellist::ObjectRule> rules;
      for (const voxellist::ObjectSpec& s : specs) {
        if (!s.rule.labels.empty() && !scene.labels)
          throw InputError(scene.file + ": method.objects: " + s.name + " selects labels, but the scene has no volume.labels");
        rules.push_back(s.rule);
      }
      voxellist::Extraction ex = voxellist::extract(*scene.volume, scene.labels.get(), scene.window, rules,
                                                    voxellist::GradientCodec(options.gradient_bits), args->threads);
      packed.grid = ex.grid;
      for (std::size_t i = 0; i < specs.size(); ++i) {
        voxellist::HvrlObject o;
        o.name = specs[i].name;
        o.criterion = criterion_name(specs[i].rule.criterion);
        // The occlusion bits only on request: about 9 bits a voxel (docs/hvrl.md) to save render
        // time, never to change the image.
        o.channels = forced ? *forced : needed_channels(specs[i]);
        o.max_magnitude = ex.objects[i].max_magnitude;
        o.cluster_culling = ex.objects[i].cluster_culling && (o.channels & kHidden);
        o.voxels = voxellist::object_voxels(ex.objects[i]);
        packed.objects.push_back(std::move(o));
      }
      return ex;
    });
    // What a renderer reads besides the lists: the scene less its volume, with the reference
    // length made explicit (the stand-in volume a reader parses it with has another spacing).
    nlohmann::json settings = doc;
    settings.erase("volume");
    if (!settings.contains("transfer_function") || !settings["transfer_function"].is_object())
      settings["transfer_function"] = nlohmann::json::object();
    settings["transfer_function"]["reference_length"] = scene.reference_length;
    nlohmann::json m = method;
    m["name"] = "shearwarp";
    settings["method"] = m;
    packed.scene = settings;
    scene.domain(packed.domain_lo, packed.domain_hi);
    packed.gradient_bits = options.gradient_bits;
    voxellist::HvrlWriteOptions write;
    write.block_voxels = static_cast<std::size_t>(args->block_voxels);
    write.threads = args->threads;
    voxellist::HvrlSizes sizes;
    const std::string bytes = voxellist::encode_hvrl(packed, write, &sizes);
    const double encode_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    voxellist::write_hvrl(args->output, bytes);
    if (args->stats) {
      const double n = std::max<double>(1.0, static_cast<double>(sizes.voxels));
      const auto bpv = [n](std::uint64_t bytes_) { return 8.0 * static_cast<double>(bytes_) / n; };
      nlohmann::json objects = nlohmann::json::array();
      for (const voxellist::HvrlObject& o : packed.objects)
        objects.push_back({{"name", o.name}, {"criterion", o.criterion}, {"voxels", o.voxels.size()},
                           {"channels", voxellist::channel_names(o.channels)}});
      const nlohmann::json j = {
          {"file", args->output},
          {"volume_voxels", scene.volume->voxel_count()},
          {"voxels", sizes.voxels},
          {"objects", objects},
          {"blocks", sizes.blocks},
          {"seconds", encode_s},
          {"bytes", {{"total", sizes.total}, {"header", sizes.header}, {"block_headers", sizes.block_headers},
                     {"positions", sizes.positions}, {"value", sizes.value}, {"gradient", sizes.gradient},
                     {"magnitude", sizes.magnitude}, {"hidden", sizes.hidden}}},
          {"position_streams_bytes", {{"position", sizes.position_stream}, {"length", sizes.length_stream},
                                      {"step", sizes.step_stream}, {"control", sizes.control_stream}}},
          {"bits_per_voxel", {{"total", bpv(sizes.total)}, {"positions", bpv(sizes.positions)}, {"value", bpv(sizes.value)},
                              {"gradient", bpv(sizes.gradient)}, {"magnitude", bpv(sizes.magnitude)},
                              {"hidden", bpv(sizes.hidden)}}},
          {"zlib9_bytes", baselines(scene, packed)}};
      std::cout << j.dump() << "\n";
    }
  });
}

void render_packed(const std::string& path, const std::string& output, const std::vector<std::string>& sets,
                   const std::string& method, int threads, int frames, bool stats, bool preview) {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  voxellist::HvrlReadOptions read;
  read.preview = preview;
  read.threads = threads;
  const voxellist::Hvrl file = voxellist::read_hvrl(path, read);
  // The stored settings, validated as a scene around a stand-in volume: the lists are the file's.
  nlohmann::json doc = file.scene;
  for (const auto& o : sets) apply_override(doc, o);
  if (doc.contains("volume") || doc.contains("mesh"))
    throw InputError(path + ": " + (doc.contains("volume") ? "volume" : "mesh") + ": a .hvrl brings its own voxel lists");
  doc["volume"] = {{"phantom", "blob"}, {"size", 2}};
  Scene scene = parse_scene(doc, path, std::filesystem::path(path).parent_path());
  if (!method.empty() && method != "shearwarp")
    throw InputError(path + ": a .hvrl holds shearwarp's voxel lists; it renders with shearwarp, not " + method);
  if (scene.method_name != "shearwarp") throw InputError(path + ": method.name: a .hvrl renders with shearwarp");
  if (scene.clip) throw InputError(path + ": clip: a .hvrl does not take the scene's clip geometry (use method.clip_planes)");
  const voxellist::ShearWarpOptions options = packable_options(scene, scene.method_options, threads);
  if (options.gradient_bits != file.gradient_bits)
    throw InputError(path + ": method.gradient_bits: the file's gradient codes have " + std::to_string(file.gradient_bits) + " bits");
  voxellist::Extraction lists = voxellist::hvrl_extraction(file, threads);
  voxellist::ShearWarpRenderer renderer(options);
  renderer.prepare_extracted(scene, [&](const std::vector<voxellist::ObjectSpec>& specs) {
    if (specs.size() != file.objects.size())
      throw InputError(path + ": method.objects: the settings describe " + std::to_string(specs.size()) +
                       " objects, the file holds " + std::to_string(file.objects.size()));
    for (std::size_t i = 0; i < specs.size(); ++i) {
      const unsigned have = file.objects[i].channels | (file.gradients_estimated ? kGradient : 0u);
      const unsigned missing = needed_channels(specs[i]) & ~have;
      if (missing)
        throw InputError(path + ": object \"" + file.objects[i].name + "\" was packed without its " +
                         voxellist::channel_names(missing) + " channel, which its lut needs" +
                         (missing & kGradient ? " (--preview estimates gradients from the positions)" : ""));
    }
    return std::move(lists);
  });
  const double prepare_ms = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
  // The packed scene's view: the same camera around the same domain box.
  const View view = make_view(scene.camera, file.domain_lo, file.domain_hi, scene.width, scene.height);
  const int warmups = frames > 1 ? 2 : 0;
  Image image;
  FrameStats last;
  std::vector<double> frame_ms;
  for (int i = 0; i < warmups + frames; ++i) {
    FrameStats s;
    const auto f0 = clock::now();
    image = renderer.render(view, s);
    if (i >= warmups) frame_ms.push_back(std::chrono::duration<double, std::milli>(clock::now() - f0).count());
    last = std::move(s);
  }
  if (image.non_finite_count() != 0)
    throw RuntimeError("shearwarp: produced " + std::to_string(image.non_finite_count()) + " non-finite pixels (a bug; nothing written)");
  if (!output.empty()) io::write_image(image, output);
  if (stats) {
    nlohmann::json phases = nlohmann::json::object();
    for (const auto& [name, ms] : last.phases_ms) phases[name] = ms;
    std::uint64_t voxels = 0;
    for (const voxellist::HvrlObject& o : file.objects) voxels += o.voxels.size();
    const nlohmann::json j = {{"method", "shearwarp"},
                              {"source", path},
                              {"preview", preview},
                              {"file_voxels", voxels},
                              {"prepare_ms", prepare_ms},
                              {"frame_ms_median", median(frame_ms)},
                              {"frame_ms", frame_ms},
                              {"phases_ms", phases},
                              {"samples", last.samples},
                              {"voxels", last.voxels},
                              {"width", view.width},
                              {"height", view.height}};
    std::cout << j.dump() << "\n";
  }
}

}  // namespace hvr::app
