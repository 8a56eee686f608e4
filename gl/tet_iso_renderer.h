// tet-iso: shaded iso-surfaces of tetrahedral meshes from rendered cell faces (paper 004 §4.1):
// values as vertex colours pick, per pixel, the two faces bracketing the surface and the weight of
// the crossing between them; the lit faces blended with those weights give the surface.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include "core/renderer.h"
#include "gl/context.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "gl/tet_interval_index.h"

namespace hvr::gl {

// How the cells an iso-value needs are found (004 §4.3): the interval bit-streams, every cell's
// range tested (the same cells, slower), or no selection at all (every cell drawn every pass).
enum class TetCellSelection { kInterval, kNaive, kAll };
// The weight of the crossing between the bracketing faces: from the values (the paper's per-pixel
// interpolation weights) or one half each (the paper's cheap variant, Figure 9 left).
enum class TetIsoWeights { kInterpolated, kEqual };

struct TetIsoOptions {
  TetCellSelection index = TetCellSelection::kInterval;
  int intervals = 64;                    // K of the interval index
  TetIsoWeights weights = TetIsoWeights::kInterpolated;
  bool from_inside = true;               // also the surface seen from inside (rays that enter inside)
  int threads = 0;                       // weights and the naive scan; 0: all hardware threads
  ContextKind context = ContextKind::kAuto;
};

// Strict: an unknown key or a value out of range is an InputError naming it.
TetIsoOptions parse_tet_iso_options(const MethodOptions& options);

class TetIsoRenderer final : public Renderer {
 public:
  explicit TetIsoRenderer(const TetIsoOptions& options);
  ~TetIsoRenderer() override;
  std::string_view name() const override { return "tet-iso"; }
  // InputError for a volume scene or a mode other than iso; uploads the vertices (position,
  // normalised value, normalised vertex gradient) and builds the interval index.
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  std::vector<std::pair<std::string, double>> prepare_stats() const override;
  // The vertex buffer, the scalars and cells, the interval index, and the last frame's face lists.
  std::uint64_t memory_bytes() const override;

 private:
  struct Targets;                            // the frame's textures and framebuffers
  std::shared_ptr<Context> context_;         // first member: created first, destroyed last
  TetIsoOptions options_;
  const Scene* scene_ = nullptr;
  std::vector<float> values_;                // normalised scalar per point, unclamped
  std::vector<std::array<std::uint32_t, 4>> cells_;  // positively oriented (face table in the .cpp)
  std::optional<TetIntervalIndex> index_;
  float boundary_lo_ = 0.0f, boundary_hi_ = 1.0f;  // clamped values of the boundary faces' vertices
  // Per frame, kept to avoid reallocating: the cells drawn, their back and front faces (3 indices each).
  std::vector<std::uint32_t> selected_, back_faces_, front_faces_;
  std::vector<float> weights_;               // per frame: RGBA weights per pixel
  ShaderVariants programs_{"tet_iso.vert", "tet_iso.frag"};
  VertexArray vertex_array_;
  Buffer vertex_buffer_, element_buffer_;
  std::unique_ptr<Targets> targets_;
  std::size_t vertex_bytes_ = 0;
};

// Registers "tet-iso"; called by gl::register_methods().
void register_tet_iso_method();

}  // namespace hvr::gl
