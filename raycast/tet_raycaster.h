// tet-raycast: the exact reference ray caster for tetrahedral meshes (issue 9; paper 004 section 4).
// World space throughout; each ray/cell intersection is clipped in double precision with face
// planes that neighbouring cells compute identically, so the cell intervals tile the ray.
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

#include "core/renderer.h"
#include "core/tet_mesh.h"
#include "raycast/ray_march.h"

namespace hvr::raycast {

// Which gradient shades a point: the barycentric interpolation of the per-vertex gradients (what
// tet-iso uses) or the cell's constant gradient (the exact gradient of the piecewise-linear field).
enum class TetNormals { kVertex, kCell };

struct TetRaycastOptions {
  TetNormals normals = TetNormals::kVertex;
  double early_termination = 1.0;  // opacity at which a DVR ray stops; 1 = off (the reference)
  int threads = 0;                 // 0: all hardware threads
};

// Reads the "method" options of tet-raycast; unknown keys are an InputError.
TetRaycastOptions parse_tet_raycast_options(const MethodOptions& options);

// One ray's stretch through one cell: t in world units along the ray, t_in < t_out.
struct CellInterval {
  double t_in = 0.0, t_out = 0.0;
  std::uint32_t cell = 0;
};

// The four face planes of every cell, outward, each computed from its face's vertices taken in
// index order, relative to the mesh's box centre: the two cells sharing a face hold exactly
// opposite planes, so they agree bit for bit on where a ray crosses it and on which side a ray
// lying in it is (docs/tet-raycast.md). 128 bytes a cell.
class CellFacePlanes {
 public:
  CellFacePlanes() = default;
  explicit CellFacePlanes(const TetMesh& mesh, int threads = 0);

  // The stretch [t_in, t_out] (t >= 0) of the ray origin + t * direction (world) in `cell`;
  // false when it has no length. A ray in a face's plane is treated as moved off it by an
  // infinitesimal step along a fixed generic direction.
  bool clip(std::uint32_t cell, const glm::dvec3& origin, const glm::dvec3& direction, double& t_in,
            double& t_out) const {
    return clip_local(cell, origin - centre_, direction, t_in, t_out);
  }
  const glm::dvec3& centre() const { return centre_; }
  bool clip_local(std::uint32_t cell, const glm::dvec3& origin_from_centre, const glm::dvec3& direction, double& t_in,
                  double& t_out) const;
  std::size_t memory_bytes() const { return planes_.size() * sizeof(Planes); }

 private:
  struct Planes {
    double nx[4], ny[4], nz[4], offset[4];  // inside: n . (x - centre) <= offset
  };
  glm::dvec3 centre_{0.0};
  std::vector<Planes> planes_;
};

// The intervals of the ray origin + t * direction (t >= 0, direction unit) in every cell it
// crosses, sorted by (t_in, t_out, cell), in `out` (cleared first). Rays through edges, vertices
// or along faces give no zero-length interval and count each stretch once (a face the ray lies
// in belongs to the cell on one side of it). `candidates` counts the cells the BVH offered.
void collect_cell_intervals(const CellFacePlanes& planes, const TetBvh& bvh, const glm::dvec3& origin,
                            const glm::dvec3& direction, std::vector<CellInterval>& out,
                            std::uint64_t* candidates = nullptr);

// Optical depth of a piece `length_over_reference` reference lengths long on which the
// per-reference opacity a goes linearly from a0 to a1 (both in [0, 1]): the closed form of
// (d / ref) * mean of -ln(1 - a) (docs/tet-raycast.md). +inf when a is 1 over the whole piece.
double linear_opacity_depth(double a0, double a1, double length_over_reference);

// The emission-absorption integral over such a piece when the straight colour is linear too, from
// rgba0 (straight rgb, a) at its start to rgba1 at its end: associated colour and opacity.
// Closed form for constant colour or constant opacity; otherwise one integral of the transmittance
// by Gauss-Legendre quadrature on sub-pieces of optical depth <= 1 (docs/tet-raycast.md).
struct PieceIntegral {
  glm::dvec3 color{0.0};
  double alpha = 0.0;
};
PieceIntegral integrate_linear_piece(const glm::dvec4& rgba0, const glm::dvec4& rgba1, double length_over_reference);

class TetRaycaster final : public Renderer {
 public:
  explicit TetRaycaster(const TetRaycastOptions& options);
  std::string_view name() const override { return "tet-raycast"; }
  // The BVH and the cells' affine functions; vertex gradients only when shading uses them.
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  std::vector<std::pair<std::string, double>> prepare_stats() const override;
  // The BVH, the face planes, the cells' affine functions and the vertex gradients.
  std::uint64_t memory_bytes() const override;

  // World t of the first iso-surface crossing along `world` (the scene's iso_value, whatever its
  // mode), or nothing; after prepare. For tests and for the GL methods' depth checks.
  std::optional<double> iso_hit(const Ray& world) const;

 private:
  struct RayWork;
  glm::vec4 trace(const Ray& world, RayWork& work) const;
  // Clips `world` to the mesh's box and collects its intervals along the ray rebased at the box
  // entry (`ray`, `t_entry`); false when it meets no cell.
  bool intervals_along(const Ray& world, RayWork& work, Ray& ray, double& t_entry) const;
  // The first change of inside-ness along the rebased ray's intervals: its t and cell.
  bool first_crossing(const Ray& ray, RayWork& work, double& t, std::uint32_t& cell) const;
  double normalised(std::uint32_t cell, const glm::dvec3& x) const;
  glm::dvec3 gradient_at(std::uint32_t cell, const glm::dvec3& x) const;  // normalised units per world length
  glm::dvec4 tf_at(double s) const;
  void dvr(const Ray& ray, RayWork& work, glm::dvec3& color, double& transmittance) const;

  TetRaycastOptions options_;
  const Scene* scene_ = nullptr;  // outlives the renderer's use of it (prepare .. render)
  const TetMesh* mesh_ = nullptr;
  TetBvh bvh_;
  CellFacePlanes planes_;
  std::vector<CellLinear> cells_;
  std::vector<glm::dvec3> vertex_gradients_;  // only with shading and normals "vertex"
  glm::dvec3 lo_{0.0}, hi_{0.0};             // mesh bounds
  double gap_tolerance_ = 0.0;                // world length below which two intervals touch
  std::vector<double> tf_s_;                  // transfer function in double
  std::vector<glm::dvec4> tf_rgba_;
  std::vector<double> breaks_;                // 0, the control points in (0, 1), 1: sorted, unique
  MarchSettings settings_;                    // shading constants (the structured caster's Phong)
  double bvh_build_ms_ = 0.0;
};

// Registers "tet-raycast"; called by raycast::register_methods().
void register_tet_raycast_method();

}  // namespace hvr::raycast
