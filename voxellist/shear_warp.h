// shearwarp: the RenderList voxel-enumeration renderer (000 ch. 3-4, 001). Extracted voxels are
// projected slice by slice onto the base plane of the principal axis with nearest-neighbour
// splats, through the object's look-up tables, composited per object and between objects
// (two-level rendering), then the base plane is warped to the image with bilinear filtering.
// docs/shearwarp.md has the factorisation, the LUT modes and the measured figures.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/renderer.h"
#include "core/transfer_function.h"
#include "core/triangle_mesh.h"
#include "voxellist/extract.h"
#include "voxellist/gradient_codes.h"
#include "voxellist/value_sorted_mip.h"

namespace hvr::voxellist {

// How an object's voxels are composited with each other (000 §3.4): opacity blending, maximum
// intensity, or the front-most voxel only (an opaque or semi-transparent surface layer).
enum class Composite { kDvr, kMip, kSurface };
enum class Global { kDvr, kMip };  // how the objects' representatives combine

// The LUT combination patterns of 001 Fig. 5, as render modes:
enum class LutMode {
  kValue,            // 12-bit value -> LUT2 opacity, LUT3 colour (unshaded DVR)
  kShadedValue,      // the same, shaded by the Phong table on the gradient code
  kGradientOpacity,  // 12-bit value -> LUT3 colour, 4-bit gradient magnitude -> LUT1 opacity weight
  kPhong,            // gradient code -> Phong table -> intensity -> colour ramp (shaded surfaces)
  kOutline,          // gradient code -> contour table -> intensity -> colour (bright outlines)
  kContour,          // Phong and contour tables combined: contour colour at silhouettes
};

struct Appearance {
  LutMode lut = LutMode::kValue;
  float opacity = 1.0f;          // the object-level opacity (0 removes the voxels)
  bool outline_opacity = false;  // kOutline: the contour intensity is also the opacity
};

struct ObjectSpec {
  std::string name;
  ObjectRule rule;
  Composite composite = Composite::kDvr;
  Appearance appearance;
  Appearance clipped{LutMode::kValue, 0.0f, false};  // default: clipped voxels are removed
  bool clipped_lut_given = false;                    // else the clipped voxels use the object's LUT mode
  bool has_transfer_function = false;
  TransferFunction transfer_function;                 // default: the scene's
  bool has_color = false;
  glm::vec3 color{0.9f};                              // surface colour (default: the scene's iso colour)
  glm::vec3 contour_color{0.0f};
  float contour_exponent = 4.0f;                      // 000 §4.4: at most 8 with quantised gradients
  bool range_from_transfer_function = false;          // the scene-derived object: the TF's opacity support
};

// Voxels with dot(normal, p) > offset (p in world units) are clipped.
struct ClipPlane {
  glm::dvec3 normal{0.0, 0.0, 1.0};
  double offset = 0.0;
};

// A closed triangle mesh (OBJ or STL, world coordinates): the voxels on the side not kept are clipped.
struct ClipMesh {
  std::string file;   // relative to the scene file
  bool keep_inside = false;
};

struct ShearWarpOptions {
  std::vector<ObjectSpec> objects;  // empty: one object derived from the scene's mode
  Global global = Global::kDvr;
  bool force_two_level = false;     // use the object and global buffers even where one suffices
  std::vector<ClipPlane> clip_planes;
  std::vector<ClipMesh> clip_meshes;
  int gradient_bits = 12;
  double early_termination = 1.0;   // skip voxels whose base-plane pixel is this opaque (1: exact)
  bool back_to_front = false;       // the paper's order (single-buffer DVR only); default front to back
  bool optimize = true;             // move non-contributing voxels behind `last` (001 §3.5)
  int threads = 0;
  KeepVoxel keep;                   // programmatic only: drop voxels at extraction (tests)
  // A time series sharing the scene (001 §3.2's SwitchNode): volume 0 is the scene's, volume k
  // the file series[k - 1] (relative to the scene file), each extracted when first selected.
  std::vector<std::string> series;
  int series_index = 0;
  // Modes mip, lmip, dmip: the value-sorted path (value_sorted_mip.h) and its options, or the
  // object path above (mip: composite).
  ValueSortedOptions value_sorted;
};

ShearWarpOptions parse_shear_warp_options(const MethodOptions& options);

struct ShearWarpCounters {
  int extractions = 0;   // prepare() scans
  int reorders = 0;      // entry reorder passes (clipping, optimiser)
  std::uint64_t voxels_extracted = 0, voxels_scanned = 0;
  double extraction_s = 0.0;
  double tables_ms = 0.0;  // the last frame's LUT and shading-table build
};

struct ObjectState;  // shear_warp.cpp

class ShearWarpRenderer final : public Renderer {
 public:
  explicit ShearWarpRenderer(const ShearWarpOptions& options);
  ~ShearWarpRenderer() override;
  std::string_view name() const override { return "shearwarp"; }
  // Extraction: every object's voxels by its criterion, three axis copies each.
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  // Extraction seconds, scanned grid voxels and extracted voxels (per object and in all).
  std::vector<std::pair<std::string, double>> prepare_stats() const override;
  // The objects' RenderLists (three axis copies each: entries, voxel words, attributes); 0 on the
  // value-sorted path, which does not count its lists yet.
  std::uint64_t memory_bytes() const override;

  // Interaction without re-extraction (applied lazily before the next frame):
  void set_clip_planes(std::vector<ClipPlane> planes);               // a reorder of each entry
  void set_clip_meshes(const std::vector<ClipMesh>& meshes);        // loads and checks them; a reorder
  void set_appearance(std::size_t object, const Appearance& normal, const Appearance& clipped);
  void set_transfer_function(std::size_t object, const TransferFunction& tf);
  // The SwitchNode: render volume `index` of the series (0: the scene's) from now on. Its lists
  // are extracted on first selection and kept; the objects' settings carry over.
  void select_volume(std::size_t index);
  std::size_t volume_count() const;
  const ShearWarpCounters& counters() const { return counters_; }
  std::size_t object_count() const;
  // The blocks of one object's copy, for tests.
  const RenderList& render_list(std::size_t object, int axis) const;
  // The value-sorted path, when prepare() chose it (modes mip, lmip, dmip); else null. Its own
  // interaction (window, LMIP threshold, DMIP weights, contours, preview) goes through it.
  ValueSortedMip* value_sorted() { return value_sorted_.get(); }
  const ValueSortedMip* value_sorted() const { return value_sorted_.get(); }
  // prepare() with the lists supplied instead of extracted from scene.volume (hvr pack and .hvrl
  // files, voxellist/codec.h): `lists` gets the objects as prepare() sets them up and returns one
  // ExtractedObject each. scene.volume is not scanned; a later widening transfer function re-extracts it.
  // InputError where prepare() takes the value-sorted path.
  void prepare_extracted(const Scene& scene, const std::function<Extraction(const std::vector<ObjectSpec>&)>& lists);

 private:
  struct State;
  struct Extracted;
  Extracted extract_volume(const Volume& volume, const std::vector<ObjectState>* settings, const std::string& what) const;
  // The objects of `ex`, one per spec, with the settings of `settings` (or the scene's when null).
  Extracted adopt(Extraction ex, const std::vector<ObjectState>* settings) const;
  void show(Extracted fresh);
  std::unique_ptr<State> state_;
  std::unique_ptr<ValueSortedMip> value_sorted_;
  ShearWarpOptions options_;
  ShearWarpCounters counters_;
};

void register_methods();

}  // namespace hvr::voxellist
