// GL robustness: renderers release every GL object and all host memory on every path, including
// exceptions, and an impossible request is a clear error, not a crash.
#include <malloc.h>
#include <stdlib.h>

#include <algorithm>
#include <ostream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "gl/context.h"
#include "gl/errors.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"
#include "sweep/sweep_renderer.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAsan = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAsan = true;
#else
constexpr bool kAsan = false;
#endif
#else
constexpr bool kAsan = false;
#endif

std::size_t heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

// Live GL objects of each kind, by asking glIs* of every name up to one past the largest handed
// out so far (Mesa does not reuse names, so a new name bounds all earlier ones).
struct LiveObjects {
  int textures = 0, buffers = 0, framebuffers = 0, renderbuffers = 0, vertex_arrays = 0, programs = 0, queries = 0;
  bool operator==(const LiveObjects&) const = default;
};
LiveObjects live_objects() {
  GLuint top = 0;
  {
    gl::Texture t;
    gl::Buffer b;
    gl::Framebuffer f;
    gl::VertexArray v;
    top = std::max({t.id(), b.id(), f.id(), v.id()}) + 64;  // programs share the shader namespace
  }
  LiveObjects n;
  for (GLuint name = 1; name <= top; ++name) {
    n.textures += glIsTexture(name) ? 1 : 0;
    n.buffers += glIsBuffer(name) ? 1 : 0;
    n.framebuffers += glIsFramebuffer(name) ? 1 : 0;
    n.renderbuffers += glIsRenderbuffer(name) ? 1 : 0;
    n.vertex_arrays += glIsVertexArray(name) ? 1 : 0;
    n.programs += glIsProgram(name) ? 1 : 0;
    n.queries += glIsQuery(name) ? 1 : 0;
  }
  return n;
}
std::ostream& operator<<(std::ostream& o, const LiveObjects& n) {
  return o << n.textures << " textures, " << n.buffers << " buffers, " << n.framebuffers << " framebuffers, "
           << n.renderbuffers << " renderbuffers, " << n.vertex_arrays << " vertex arrays, " << n.programs
           << " programs, " << n.queries << " queries";
}

TEST(GlResources, RenderersReleaseEverythingOnEveryPath) {
  // llvmpipe's rasterizer threads hold one scene buffer more or less depending on timing, so with
  // them the heap after a cycle takes two levels about 400 KiB apart (measured 18.2-18.9 MB beside
  // another GL test), and two fresh-clone CI runs failed the gate below on that alone. Rasterizing
  // on the calling thread makes it steady: 16.84-16.86 MB over 20 cycles in the same setting.
  // It takes effect only before this process's first context; ctest runs each test alone.
  setenv("LP_NUM_THREADS", "0", 0);
  if (auto why = test::context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  gl::register_methods();
  sweep::register_methods();
  // 32^3 floats: a leaked texture is 128 KiB a cycle, far above the gate below.
  const Scene scene = test::phantom_scene("marschner-lobb", 32, 48, {{"shading", {{"model", "phong"}}}});
  Scene mip = scene;
  mip.mode = Mode::kMip;
  // The mesh methods on a 6-per-cube split of a 9^3 grid: iso for tet-iso, DVR for tet-slice.
  Scene mesh_iso = parse_scene(nlohmann::json::parse(R"({"mesh": {"phantom": "structured", "size": 9},
      "mode": "iso", "shading": {"model": "phong"}, "image": {"width": 48, "height": 48}})"), "<test>", ".");
  Scene mesh_dvr = mesh_iso;
  mesh_dvr.mode = Mode::kDvr;
  mesh_dvr.shading.enabled = false;  // tet-slice renders unshaded DVR
  auto cycle = [&] {
    for (const char* method : {"slice3d", "slice2d", "hybrid", "sweep"}) {
      auto r = make_renderer(method, MethodOptions{});
      r->prepare(scene);
      FrameStats stats;
      r->render(scene.view(), stats);
    }
    for (const auto& [method, s] : {std::pair{"tet-iso", &mesh_iso}, std::pair{"tet-slice", &mesh_dvr}}) {
      auto r = make_renderer(method, MethodOptions{});
      r->prepare(*s);
      FrameStats stats;
      r->render(s->view(), stats);
    }
    // The exception paths: refused in prepare (hybrid, sweep: MIP; tet-iso: DVR; tet-slice: iso)
    // after GL objects exist.
    for (const char* method : {"hybrid", "sweep"}) {
      auto r = make_renderer(method, MethodOptions{});
      EXPECT_THROW(r->prepare(mip), InputError);
    }
    for (const auto& [method, s] : {std::pair{"tet-iso", &mesh_dvr}, std::pair{"tet-slice", &mesh_iso}}) {
      auto r = make_renderer(method, MethodOptions{});
      EXPECT_THROW(r->prepare(*s), InputError);
    }
  };
  gl::shared_context(gl::ContextKind::kAuto)->make_current();
  // Warm-up: shader caches, driver pools. Three cycles were not always enough: a loaded CI run
  // (ctest -j2 beside other builds) climbed from 17.2 to a plateau of 18.3-18.8 MB only by cycle 10
  // after them, where idle runs sit at 18.4 MB from the start; eight put the early window past that.
  for (int i = 0; i < 8; ++i) cycle();
  gl::shared_context(gl::ContextKind::kAuto)->make_current();
  const LiveObjects objects_before = live_objects();
  std::vector<std::size_t> heap;  // in use after each cycle
  for (int i = 0; i < 20; ++i) {
    cycle();
    heap.push_back(heap_in_use());
  }
  gl::shared_context(gl::ContextKind::kAuto)->make_current();
  const LiveObjects objects_after = live_objects();
  EXPECT_EQ(objects_after, objects_before) << "before: " << objects_before << "; after: " << objects_after;
  if (!kAsan) {
    // Host memory late against early in 20 cycles of 10 renderers: a leak grows every cycle, and a
    // single leaked 32^3 texture per cycle would be 1.25 MiB over ten. Measured: under 64 KiB on an
    // idle machine. With the mesh methods in the cycle, a loaded CI run once grew 1.5 MiB over the
    // first cycles after warm-up (Mesa's pools settling under other load) and passed on rerun;
    // settling stops, a leak does not, so the gate looks at the second half: 512 KiB. (Under ASan the
    // allocator is ASan's and LeakSanitizer does this check at exit instead.)
    // Single cycles swing by a few hundred KiB (measured up to 400 KiB), so the gate compares the
    // smallest of cycles 15-19 with the smallest of cycles 5-9: ten cycles apart, 1.25 MiB for the
    // leaked texture above (a 128 KiB-per-cycle leak measured 0.8 MiB this way), noise far less.
    std::string series;
    for (const std::size_t h : heap) series += std::to_string(h) + " ";
    const std::size_t early = *std::min_element(heap.begin() + 5, heap.begin() + 10);
    const std::size_t late = *std::min_element(heap.begin() + 15, heap.end());
    EXPECT_LT(late, early + (std::size_t{1} << 19)) << "heap in use after each cycle: " << series;
  }
}

TEST(GlResources, ImpossibleFramebufferIsAClearError) {
  if (auto why = test::context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  gl::shared_context(gl::ContextKind::kAuto)->make_current();
  try {
    gl::OffscreenTarget target(1 << 20, 4, gl::Precision::kRgba8);
    FAIL() << "no error";
  } catch (const gl::GlError& e) {
    EXPECT_NE(std::string(e.what()).find("1048576x4"), std::string::npos) << e.what();
  }
  // The context still works afterwards.
  gl::OffscreenTarget ok(8, 8, gl::Precision::kRgba8);
  EXPECT_EQ(ok.read().width(), 8);
}

}  // namespace
}  // namespace hvr
