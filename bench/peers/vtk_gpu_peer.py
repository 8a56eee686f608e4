#!/usr/bin/env python3
"""Peer benchmark: VTK's GPU ray caster (vtkOpenGLGPUVolumeRayCastMapper) against hvr's slice3d,
on the same volume, transfer function, view, image size and sample distance, in one run.

Both are scored against one hvr reference image (`raycast` at step 0.02 reference lengths, 16-bit
TIFF), on the RGB of the associated colour over black, in LSB = 1/255.  Run it under `xvfb-run -a`
with the Debian python: VTK draws through Xvfb's GLX, hvr through EGL; on a machine without a GPU
both are Mesa's llvmpipe.  The script prints which renderer each got.

Issue 3: "slice3d should beat VTK's GPU ray-cast mapper ... in frame time at equal or lower error
against the reference."  Shares the scene, TIFF reader, error measure and VTK set-up with
vtk_raycast_peer.py.  Not part of the tests; installs nothing.  Results: bench/peers/README.md.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# Importing checks for VTK + numpy, and re-runs *this* script under /usr/bin/python3 if needed.
import vtk_raycast_peer  # noqa: E402,F401

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import vtk  # noqa: E402

from vtk_raycast_peer import (VtkPeer, cpu_model, errors, load_hvr_image, marschner_lobb, median,  # noqa: E402
                              private_hvr_copy, run_hvr, save_png)

BAND_PX = 4.0  # the silhouette band: pixels within this distance of the projected box's outline


class VtkGpuPeer(VtkPeer):
    """VtkPeer (same data, volume property, camera, window) with the OpenGL GPU ray caster."""

    def make_mapper(self, step_world):
        cls = getattr(vtk, "vtkOpenGLGPUVolumeRayCastMapper", None) or vtk.vtkGPUVolumeRayCastMapper
        m = cls()
        m.SetAutoAdjustSampleDistances(0)
        if hasattr(m, "SetLockSampleDistanceToInputSpacing"):
            m.SetLockSampleDistanceToInputSpacing(0)
        if hasattr(m, "UseJitteringOff"):
            m.UseJitteringOff()
        m.SetSampleDistance(step_world)
        m.SetImageSampleDistance(1.0)
        m.SetMinimumImageSampleDistance(1.0)
        m.SetMaximumImageSampleDistance(1.0)
        return m

    def settings(self):
        m = self.mapper
        out = {"class": m.GetClassName(), "sample_distance": m.GetSampleDistance(),
               "image_sample_distance": m.GetImageSampleDistance(),
               "auto_adjust": m.GetAutoAdjustSampleDistances()}
        for name in ("GetLockSampleDistanceToInputSpacing", "GetUseJittering"):
            if hasattr(m, name):
                out[name[3:]] = getattr(m, name)()
        return out

    def render_timed(self, frames, warmups=2):
        """Per frame: Render() alone; Render() + glFinish (WaitForCompletion); and that + an RGBA8
        read-back of the whole window (hvr's frame time includes glFinish and its read-back)."""
        w, h = self.window.GetSize()
        out = {"render": [], "finish": [], "readback": []}
        pix = vtk.vtkUnsignedCharArray()
        for i in range(warmups + frames):
            self.volume.Modified()  # as the CPU peer does; the GPU mapper draws every Render() anyway
            self.camera.Modified()
            t0 = time.perf_counter()
            self.window.Render()
            t1 = time.perf_counter()
            self.window.WaitForCompletion()
            t2 = time.perf_counter()
            self.window.GetRGBACharPixelData(0, 0, w - 1, h - 1, 0, pix)
            t3 = time.perf_counter()
            if i >= warmups:
                out["render"].append((t1 - t0) * 1e3)
                out["finish"].append((t2 - t0) * 1e3)
                out["readback"].append((t3 - t0) * 1e3)
        return out


def gl_strings(window):
    """OpenGL vendor / renderer / version VTK's window got (from ReportCapabilities)."""
    info = {}
    for line in (window.ReportCapabilities() or "").splitlines():
        for key in ("vendor", "renderer", "version"):
            tag = "OpenGL %s string:" % key
            if line.strip().startswith(tag):
                info[key] = line.split(":", 1)[1].strip()
    return info


def silhouette_masks(view, lo, hi, width, height):
    """Signed distance (pixels, > 0 inside) of every pixel centre to the outline of the projected
    box [lo, hi]^3 (orthographic view), row 0 at the top."""
    eye, fwd, up = (np.array(view[k], dtype=float) for k in ("eye", "forward", "up"))
    right = np.cross(fwd, up)
    hh = float(view["half_height"])
    hw = hh * width / height
    pts = []
    for c in range(8):
        p = np.array([hi if c & 1 else lo, hi if c & 2 else lo, hi if c & 4 else lo], dtype=float)
        u, v = np.dot(p - eye, right), np.dot(p - eye, up)
        pts.append(((u + hw) / (2 * hw) * width - 0.5, (hh - v) / (2 * hh) * height - 0.5))
    pts = sorted(set(pts))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []  # Andrew's monotone chain
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]  # counter-clockwise in (x, y) coordinates
    ys, xs = np.mgrid[0:height, 0:width].astype(float)
    d = np.full((height, width), np.inf)
    for i in range(len(hull)):
        (x0, y0), (x1, y1) = hull[i], hull[(i + 1) % len(hull)]
        ex, ey = x1 - x0, y1 - y0
        n = np.hypot(ex, ey)
        d = np.minimum(d, ((xs - x0) * ey * -1 + (ys - y0) * ex) / n)  # left of edge = inside
    return d


def split_errors(img, ref, dist):
    """Interior (>= BAND_PX inside the outline) RMSE / max / mean signed RGB, and the silhouette
    band's share of the squared error."""
    dd = (img - ref) * 255.0
    sq = np.sum(dd * dd, axis=2)
    interior = dist >= BAND_PX
    band = np.abs(dist) < BAND_PX
    total = float(np.sum(sq))
    inn = dd[interior]
    return {"interior_rmse_lsb": float(np.sqrt(np.mean(inn * inn))),
            "interior_max_lsb": float(np.max(np.abs(inn))),
            "interior_mean_rgb_lsb": [float(x) for x in np.mean(inn, axis=0)],
            "band_share_sq": float(np.sum(sq[band]) / total) if total else 0.0,
            "band_rmse_lsb": float(np.sqrt(np.mean(dd[band] ** 2))),
            "band_mean_rgb_lsb": [float(x) for x in np.mean(dd[band], axis=0)]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hvr", default="./build/app/hvr", help="hvr binary (default ./build/app/hvr)")
    ap.add_argument("--size", type=int, default=41, help="phantom grid size N (N^3, default 41)")
    ap.add_argument("--image", type=int, default=512, help="image width = height in pixels (default 512)")
    ap.add_argument("--frames", type=int, default=10, help="timed frames each, after 2 warm-ups (default 10)")
    ap.add_argument("--ref-step", type=float, default=0.02, help="reference image step (default 0.02)")
    ap.add_argument("--reference-length", type=float, default=None,
                    help="transfer-function reference length, world (default: voxel spacing, hvr's default)")
    ap.add_argument("--gl", default="egl", help="hvr's GL context: egl (default), osmesa or auto")
    ap.add_argument("--rounds", type=int, default=1,
                    help="repeat the timings R times, alternating VTK and hvr, and pool the frames "
                         "(fairer on a loaded machine; default 1)")
    ap.add_argument("--sweep", metavar="STEPS",
                    help="also score VTK's GPU mapper (briefly timed) at these comma-separated steps, and at the "
                         "same steps with jittering on; e.g. 1,0.5,0.25,0.1,0.05")
    ap.add_argument("--sweep-frames", type=int, default=3,
                    help="timed frames per sweep step, after 1 warm-up (default 3; timed once, not pooled)")
    ap.add_argument("--keep", metavar="DIR", help="keep the images in DIR")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    args = ap.parse_args()

    hvr = os.path.abspath(args.hvr)
    if not os.access(hvr, os.X_OK):
        sys.exit("vtk_gpu_peer: hvr binary %s not found (build it: ./dev.sh build)" % hvr)
    values, spacing = marschner_lobb(args.size)
    ref_length = args.reference_length if args.reference_length else spacing
    base_sets = ["volume.size=%d" % args.size, "image.width=%d" % args.image, "image.height=%d" % args.image,
                 "transfer_function.reference_length=%.17g" % ref_length]
    gl_args = ["--gl", args.gl]

    load_before = os.getloadavg()
    workdir = args.keep or tempfile.mkdtemp(prefix="hvr-gpu-peer-")
    os.makedirs(workdir, exist_ok=True)
    try:
        hvr, hvr_sha, hvr_mtime = private_hvr_copy(hvr, workdir)
        p = subprocess.run([hvr, "info", "--gl"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        hvr_gl_info = p.stdout.strip()

        # hvr reference (CPU ray caster, fine step, no shortcuts).
        ref_path = os.path.join(workdir, "hvr_ref_step%g.tif" % args.ref_step)
        ref_stats = run_hvr(hvr, base_sets + ["method.name=raycast", "method.step=%g" % args.ref_step],
                            ref_path, 1, 0)
        ref = load_hvr_image(ref_path)
        view = ref_stats["view"]
        dist = silhouette_masks(view, -1.0, 1.0, ref.shape[1], ref.shape[0])
        # Check of the outline: reference pixels with colour > 0.5 LSB that lie over 1 px outside it.
        outline_misses = int(np.sum((np.max(ref, axis=2) * 255.0 > 0.5) & (dist < -1.0)))

        # hvr slice3d rows.
        hvr_cases = [
            ("hvr slice3d step 0.5 rgba16f", "s3d_0.5_rgba16f", 0.5, "rgba16f"),
            ("hvr slice3d step 0.25 rgba16f", "s3d_0.25_rgba16f", 0.25, "rgba16f"),
            ("hvr slice3d step 0.25 rgba32f", "s3d_0.25_rgba32f", 0.25, "rgba32f"),
        ]

        def hvr_sets(step, prec):
            return base_sets + ["method.name=slice3d", "method.step=%g" % step, "method.precision=%s" % prec]

        rows = []
        for label, key, step, prec in hvr_cases:
            path = os.path.join(workdir, "%s.tif" % key)
            st = run_hvr(hvr, hvr_sets(step, prec), path, args.frames, 0, gl_args)
            if st["view"] != view:
                raise RuntimeError("slice3d's view differs from the reference's: %s vs %s" % (st["view"], view))
            img = load_hvr_image(path)
            row = {"key": key, "label": label, "kind": "hvr", "step": step, "frame_ms": list(st["frame_ms"]),
                   "prepare_ms": st.get("prepare_ms"), "phases_ms_last": st.get("phases_ms"), "image": path,
                   "bits": "16-bit TIFF", "command": st["command"]}
            row.update(errors(img, ref))
            row.update(split_errors(img, ref, dist))
            row["rmse_lsb_8bit"] = errors(np.rint(img * 255.0) / 255.0, ref)["rmse_lsb"]
            rows.append(row)

        # VTK GPU rows: one window per step, kept for all rounds.
        peers = {}
        vrows = []
        vtk_gl = None
        for step in (0.25, 0.5):
            peer = VtkGpuPeer(values, spacing, ref_length, step * ref_length, view, (ref.shape[1], ref.shape[0]))
            t0 = time.perf_counter()
            peer.window.Render()  # first render: GL context, shaders, 3D texture upload, TF tables
            first_ms = (time.perf_counter() - t0) * 1e3
            if vtk_gl is None:
                vtk_gl = gl_strings(peer.window)
            first_img = peer.grab()
            times = peer.render_timed(args.frames)
            t0 = time.perf_counter()
            peer.window.Render()  # nothing modified: does it still draw?
            peer.window.WaitForCompletion()
            unmodified_ms = (time.perf_counter() - t0) * 1e3
            raw = peer.grab()
            cand = {"flipped": raw[::-1], "as-is": raw}
            errs = {k: errors(v, ref) for k, v in cand.items()}
            orient = min(errs, key=lambda k: errs[k]["rmse_lsb"])
            vtk_img = cand[orient]
            if args.keep:
                save_png(vtk_img, os.path.join(workdir, "vtk_gpu_step%g.png" % step))
            vrow = {"key": "vtk_%g" % step, "label": "VTK OpenGLGPURayCast step %g" % step, "kind": "vtk",
                    "step": step, "frame_ms": times["render"], "finish_ms": times["finish"],
                    "readback_ms": times["readback"], "prepare_ms": first_ms, "bits": "8-bit framebuffer",
                    "orientation": orient, "unmodified_render_ms": unmodified_ms,
                    "same_as_first_render_lsb": float(np.max(np.abs(raw - first_img)) * 255.0),
                    "other_orientation_rmse_lsb": errs["as-is" if orient == "flipped" else "flipped"]["rmse_lsb"],
                    "mapper": peer.settings()}
            vrow.update(errs[orient])
            vrow.update(split_errors(vtk_img, ref, dist))
            peers[step] = peer
            vrows.append(vrow)
        rows = vrows + rows

        # More rounds: each VTK step, then each hvr case, again and again (same load for both).
        for _ in range(1, max(1, args.rounds)):
            for vrow in vrows:
                t = peers[vrow["step"]].render_timed(args.frames)
                vrow["frame_ms"] += t["render"]
                vrow["finish_ms"] += t["finish"]
                vrow["readback_ms"] += t["readback"]
            for (label, key, step, prec), row in zip(hvr_cases, rows[len(vrows):]):
                row["frame_ms"] += run_hvr(hvr, hvr_sets(step, prec), None, args.frames, 0, gl_args)["frame_ms"]
        for row in rows:
            row["median_ms"] = median(row["frame_ms"])
            row["min_ms"] = min(row["frame_ms"])
            if row["kind"] == "vtk":
                for k in ("finish", "readback"):
                    row[k + "_median_ms"] = median(row[k + "_ms"])
                    row[k + "_min_ms"] = min(row[k + "_ms"])

        # Optional: VTK's error as its own step varies (one window, re-configured), and with jittering.
        sweep = []
        if args.sweep:
            steps = [float(x) for x in args.sweep.split(",") if x.strip()]
            sp = VtkGpuPeer(values, spacing, ref_length, steps[0] * ref_length, view, (ref.shape[1], ref.shape[0]))
            for step, jitter in [(x, False) for x in steps] + [(x, True) for x in steps]:
                sp.mapper.SetSampleDistance(step * ref_length)
                sp.mapper.SetUseJittering(1 if jitter else 0)
                t = sp.render_timed(args.sweep_frames, warmups=1)["render"]
                img = sp.grab()[::-1]
                e = errors(img, ref)
                e.update({"median_ms": median(t), "min_ms": min(t)})
                e.update(split_errors(img, ref, dist))
                e.update({"step": step, "jittering": jitter})
                sweep.append(e)

        ratios = []
        for row in rows:
            if row["kind"] != "hvr":
                continue
            v = next(r for r in vrows if r["step"] == row["step"])
            ratios.append({"hvr": row["label"], "vtk": v["label"],
                           "render_median": v["median_ms"] / row["median_ms"],
                           "render_min": v["min_ms"] / row["min_ms"],
                           "readback_median": v["readback_median_ms"] / row["median_ms"],
                           "readback_min": v["readback_min_ms"] / row["min_ms"],
                           "error_ratio": row["rmse_lsb"] / v["rmse_lsb"] if v["rmse_lsb"] else None})

        result = {
            "machine": {"nproc": os.cpu_count(), "cpu": cpu_model(), "vtk": vtk.vtkVersion.GetVTKVersion(),
                        "vtk_gl": vtk_gl, "hvr_gl_info": hvr_gl_info, "hvr_gl": args.gl,
                        "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
                        "loadavg_before": load_before, "loadavg_after": os.getloadavg(),
                        "hvr_binary": {"path": os.path.abspath(args.hvr), "sha256_16": hvr_sha, "mtime": hvr_mtime}},
            "scene": {"size": args.size, "spacing": spacing, "reference_length": ref_length, "image": args.image,
                      "view": view, "frames": args.frames, "rounds": max(1, args.rounds),
                      "outline_misses": outline_misses},
            "reference": {"step": args.ref_step, "frame_ms": ref_stats["frame_ms_median"], "image": ref_path},
            "rows": rows,
            "ratios": ratios,
            "sweep": sweep,
        }
        print_table(result)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(result, f, indent=2)
    finally:
        if not args.keep:
            shutil.rmtree(workdir, ignore_errors=True)


def print_table(r):
    m, s = r["machine"], r["scene"]
    print("machine: %d cores (%s); VTK %s; LP_NUM_THREADS=%s" % (m["nproc"], m["cpu"], m["vtk"],
                                                                 m["lp_num_threads"] or "unset (llvmpipe: all cores)"))
    g = m["vtk_gl"] or {}
    print("VTK GL (Xvfb GLX): %s | %s | %s" % (g.get("vendor"), g.get("renderer"), g.get("version")))
    print("hvr GL (--gl %s); `hvr info --gl`:" % m["hvr_gl"])
    for line in m["hvr_gl_info"].splitlines():
        print("    " + line)
    print("hvr binary: %s (sha256 %s..., built %s)" % (m["hvr_binary"]["path"], m["hvr_binary"]["sha256_16"],
                                                     m["hvr_binary"]["mtime"]))
    print("load average before/after: %s / %s" % (" ".join("%.2f" % x for x in m["loadavg_before"]),
                                                  " ".join("%.2f" % x for x in m["loadavg_after"])))
    print("scene: Marschner-Lobb %d^3, spacing %.6g, reference length %.6g, image %dx%d, "
          "%d timed frames (2 warm-ups) x %d round(s)"
          % (s["size"], s["spacing"], s["reference_length"], s["image"], s["image"], s["frames"], s["rounds"]))
    print("errors vs hvr reference (raycast step %g, %.1f ms), RGB of associated colour over black, LSB = 1/255;"
          % (r["reference"]["step"], r["reference"]["frame_ms"]))
    print("  'interior' = pixels >= %g px inside the projected box's outline; 'band%%' = share of the squared "
          "error within %g px of it (outline check: %d covered reference pixels outside it)"
          % (BAND_PX, BAND_PX, s["outline_misses"]))
    hdr = "%-32s %9s %8s %8s %8s %7s %8s %8s  %s" % (
        "renderer", "median_ms", "min_ms", "rmse_lsb", "max_lsb", "psnr_db", "int_rmse", "band%", "image compared")
    print(hdr)
    print("-" * len(hdr))
    for row in r["rows"]:
        print("%-32s %9.2f %8.2f %8.3f %8.2f %7.2f %8.3f %7.1f%%  %s" % (
            row["label"], row["median_ms"], row["min_ms"], row["rmse_lsb"], row["max_lsb"], row["psnr_db"],
            row["interior_rmse_lsb"], 100.0 * row["band_share_sq"], row["bits"]))
    print("VTK frame = Render() alone; hvr frame = draw + glFinish + read-back into floats (measured inside hvr).")
    for row in r["rows"]:
        if row["kind"] == "vtk":
            print("%s: Render()+glFinish median %.2f (min %.2f) ms; + RGBA8 read-back median %.2f (min %.2f) ms;"
                  % (row["label"], row["finish_median_ms"], row["finish_min_ms"], row["readback_median_ms"],
                     row["readback_min_ms"]))
            print("    first render %.1f ms; a Render() with nothing modified %.1f ms; image after the timed frames "
                  "differs from the first render's by %.2f LSB max; orientation %s (other: rmse %.2f LSB)"
                  % (row["prepare_ms"], row["unmodified_render_ms"], row["same_as_first_render_lsb"],
                     row["orientation"], row["other_orientation_rmse_lsb"]))
            print("    mapper: %s" % row["mapper"])
    for row in r["rows"]:
        print("%s: interior rmse %.3f max %.2f, mean signed RGB %s LSB; band rmse %.3f, mean signed RGB %s LSB%s"
              % (row["label"], row["interior_rmse_lsb"], row["interior_max_lsb"],
                 "/".join("%+.2f" % x for x in row["interior_mean_rgb_lsb"]), row["band_rmse_lsb"],
                 "/".join("%+.2f" % x for x in row["band_mean_rgb_lsb"]),
                 "; rmse if quantised to 8 bit: %.3f; last frame phases %s"
                 % (row["rmse_lsb_8bit"], row["phases_ms_last"]) if row["kind"] == "hvr" else ""))
    print("speed ratio VTK ms / hvr ms at the matching step (> 1: hvr faster); rmse ratio hvr / VTK (< 1: hvr lower):")
    for q in r["ratios"]:
        print("  %-30s vs %-28s Render(): %.2fx median, %.2fx min; Render()+read-back: %.2fx median, %.2fx min; "
              "rmse ratio %.2f" % (q["hvr"], q["vtk"], q["render_median"], q["render_min"], q["readback_median"],
                                   q["readback_min"], q["error_ratio"]))
    if r["sweep"]:
        print("VTK GPU as its step varies (one window re-configured; Render() ms of a few frames, one pass):")
        print("  %-8s %-7s %9s %8s %8s %8s %9s %9s %7s  %s" % ("step", "jitter", "median_ms", "min_ms", "rmse", "max",
                                                              "int_rmse", "int_max", "band%", "interior mean signed RGB"))
        for e in r["sweep"]:
            print("  %-8g %-7s %9.2f %8.2f %8.3f %8.2f %9.3f %9.2f %6.1f%%  %s" % (
                e["step"], "on" if e["jittering"] else "off", e["median_ms"], e["min_ms"], e["rmse_lsb"],
                e["max_lsb"], e["interior_rmse_lsb"],
                e["interior_max_lsb"], 100.0 * e["band_share_sq"],
                "/".join("%+.2f" % x for x in e["interior_mean_rgb_lsb"])))


if __name__ == "__main__":
    main()
