#!/usr/bin/env python3
"""Peer benchmark: VTK's CPU ray caster (vtkFixedPointVolumeRayCastMapper) against hvr's
reference ray caster, on the same volume, transfer function, view and step, in one run.

Both are scored against one hvr reference image (step 0.02 reference lengths), on the RGB of the
associated colour over black, in LSB = 1/255.  Usually run through `./dev.sh peers [args]`, which
installs python3-vtk9, python3-numpy and xvfb and runs this script under `xvfb-run -a`.

Not part of the tests; installs nothing.  See bench/peers/README.md for measured results.
"""
import os
import sys

DEBIAN_PYTHON = "/usr/bin/python3"


def _ensure_vtk():
    """Import vtk + numpy; if they are missing under this interpreter, re-exec under the Debian
    python (which is where python3-vtk9 installs), else explain what to do and exit.

    Re-executes the script that was started (sys.argv[0]), so a peer script that imports this
    module (vtk_gpu_peer.py) is the one run again."""
    try:
        import numpy  # noqa: F401
        import vtk  # noqa: F401
        return
    except ImportError as e:
        err = e
    here = os.path.realpath(sys.executable or "")
    if (os.path.exists(DEBIAN_PYTHON) and os.path.realpath(DEBIAN_PYTHON) != here
            and not os.environ.get("HVR_PEER_REEXEC")):
        os.environ["HVR_PEER_REEXEC"] = "1"
        os.execv(DEBIAN_PYTHON, [DEBIAN_PYTHON, os.path.abspath(sys.argv[0] or __file__)] + sys.argv[1:])
    script = os.path.basename(sys.argv[0] or __file__)
    sys.stderr.write(
        "%s: cannot import VTK/numpy (%s) under %s.\n"
        "  This benchmark needs the Debian packages python3-vtk9, python3-numpy, xvfb and xauth.\n"
        "  Run it as `./dev.sh peers [args]` (installs them and runs under xvfb-run), or install\n"
        "  them yourself and run: xvfb-run -a /usr/bin/python3 bench/peers/%s\n"
        % (os.path.splitext(script)[0], err, sys.executable, script))
    sys.exit(2)


_ensure_vtk()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import vtk  # noqa: E402
from vtk.util import numpy_support  # noqa: E402

# The built-in scene's transfer function: (s, r, g, b, a), a = opacity per reference length.
TF_POINTS = [(0.0, 0.0, 0.0, 0.0, 0.0),
             (0.3, 0.2, 0.4, 1.0, 0.0),
             (0.5, 1.0, 0.9, 0.5, 0.1),
             (0.7, 1.0, 0.4, 0.1, 0.3),
             (1.0, 1.0, 0.2, 0.1, 0.5)]


def marschner_lobb(n):
    """The built-in phantom sampled like hvr does: n^3 on [-1, 1]^3, x fastest, float32."""
    spacing = 2.0 / (n - 1)
    c = -1.0 + np.arange(n, dtype=np.float64) * spacing
    z, y, x = np.meshgrid(c, c, c, indexing="ij")  # array[k, j, i]: C order = x fastest
    r = np.sqrt(x * x + y * y)
    f_m, alpha = 6.0, 0.25
    rho_r = np.cos(2.0 * math.pi * f_m * np.cos(math.pi * r / 2.0))
    v = (1.0 - np.sin(math.pi * z / 2.0) + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha))
    return v.astype(np.float32), spacing


# ---------------------------------------------------------------------------------------------
# images


def read_tiff_raw(path):
    """Minimal baseline-TIFF reader for hvr's own files (uncompressed or deflate, strips or tiles,
    chunky RGB/RGBA, 8/16 bit) -> associated RGB float array [rows, cols, 3] in [0, 1], row 0 at
    the top.  Returns None if the file uses something else.

    Why not vtkTIFFReader: VTK 9.1's reader returns garbage for hvr's 16-bit RGBA files (only two
    non-zero channels; checked against this reader, whose output VTK's own render then matches to
    about 1 LSB)."""
    import struct
    import zlib
    with open(path, "rb") as f:
        data = f.read()
    bo = {b"II": "<", b"MM": ">"}.get(data[:2])
    if bo is None or struct.unpack(bo + "H", data[2:4])[0] != 42:
        return None
    off = struct.unpack(bo + "I", data[4:8])[0]
    n = struct.unpack(bo + "H", data[off:off + 2])[0]
    tags = {}
    sizes = {1: 1, 2: 1, 3: 2, 4: 4, 16: 8}
    codes = {1: "B", 2: "c", 3: "H", 4: "I", 16: "Q"}
    for i in range(n):
        e = data[off + 2 + 12 * i: off + 14 + 12 * i]
        tag, typ, cnt = struct.unpack(bo + "HHI", e[:8])
        if typ not in sizes:
            continue
        sz = sizes[typ] * cnt
        raw = e[8:8 + sz] if sz <= 4 else data[struct.unpack(bo + "I", e[8:12])[0]:][:sz]
        tags[tag] = struct.unpack(bo + codes[typ] * cnt, raw) if typ != 2 else raw
    w, h = tags[256][0], tags[257][0]
    bits = tags.get(258, (8,))[0]
    comp = tags.get(259, (1,))[0]
    spp = tags.get(277, (1,))[0]
    pred = tags.get(317, (1,))[0]
    if tags.get(284, (1,))[0] != 1 or comp not in (1, 8, 32946) or bits not in (8, 16):
        return None
    if 273 in tags:
        offs, counts = tags[273], tags[279]
        rps = tags.get(278, (h,))[0]
        tiled = False
    elif 324 in tags:
        offs, counts = tags[324], tags[325]
        tw, tl = tags[322][0], tags[323][0]
        tiled = True
    else:
        return None
    dt = np.dtype(bo + ("u2" if bits == 16 else "u1"))

    def decode(k, shape):
        chunk = data[offs[k]:offs[k] + counts[k]]
        if comp != 1:
            chunk = zlib.decompress(chunk)
        a = np.frombuffer(chunk, dtype=dt)[: shape[0] * shape[1] * spp].reshape(shape[0], shape[1], spp)
        if pred == 2:
            a = np.cumsum(a.astype(np.uint64), axis=1).astype(dt)
        elif pred != 1:
            raise ValueError("predictor")
        return a

    out = np.zeros((h, w, spp), dtype=dt)
    try:
        if not tiled:
            for k in range(len(offs)):
                r0 = k * rps
                rows = min(rps, h - r0)
                out[r0:r0 + rows] = decode(k, (rows, w))
        else:
            across = (w + tw - 1) // tw
            for k in range(len(offs)):
                ty, tx = divmod(k, across)
                t = decode(k, (tl, tw))
                r0, c0 = ty * tl, tx * tw
                rr, cc = min(tl, h - r0), min(tw, w - c0)
                out[r0:r0 + rr, c0:c0 + cc] = t[:rr, :cc]
    except (ValueError, zlib.error):
        return None
    a = out.astype(np.float64) / (65535.0 if bits == 16 else 255.0)
    if spp == 4:
        return a[:, :, :3] * a[:, :, 3:4]
    if spp == 3:
        return a
    return None


def load_hvr_image(path):
    """hvr's 16-bit TIFF (straight alpha) as associated RGB (= the colour over black), row 0 at the top."""
    img = read_tiff_raw(path)
    if img is None:
        raise RuntimeError("%s: TIFF layout this script cannot read (expected hvr's own RGBA TIFF)" % path)
    return img


def errors(img, ref):
    """RGB errors in LSB (1/255) of associated colour."""
    d = (img - ref) * 255.0
    rmse = float(np.sqrt(np.mean(d * d)))
    mx = float(np.max(np.abs(d)))
    psnr = float("inf") if rmse == 0 else 20.0 * math.log10(255.0 / rmse)
    return {"rmse_lsb": rmse, "max_lsb": mx, "psnr_db": psnr}


# ---------------------------------------------------------------------------------------------
# hvr


def run_hvr(hvr, sets, out, frames, threads, global_args=()):
    """`hvr [global_args] render ... --stats` -> its stats JSON (plus process_wall_ms, command)."""
    cmd = [hvr] + list(global_args) + ["render"] + (["-o", out] if out else []) + ["--stats", "--threads", str(threads), "--frames", str(frames)]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = (time.perf_counter() - t0) * 1e3
    if p.returncode != 0:
        raise RuntimeError("hvr failed (%d): %s\n%s" % (p.returncode, " ".join(cmd), p.stderr))
    line = [l for l in p.stdout.splitlines() if l.strip().startswith("{")][-1]
    stats = json.loads(line)
    stats["process_wall_ms"] = wall
    stats["command"] = " ".join(cmd)
    return stats


# ---------------------------------------------------------------------------------------------
# VTK


class VtkPeer:
    def __init__(self, values, spacing, ref_length, step_world, view, image_px):
        n = values.shape[0]
        data = vtk.vtkImageData()
        data.SetDimensions(n, n, n)
        data.SetOrigin(-1.0, -1.0, -1.0)
        data.SetSpacing(spacing, spacing, spacing)
        arr = numpy_support.numpy_to_vtk(values.ravel(order="C"), deep=True, array_type=vtk.VTK_FLOAT)
        arr.SetName("rho")
        data.GetPointData().SetScalars(arr)
        self.data = data

        ctf = vtk.vtkColorTransferFunction()
        ctf.SetColorSpaceToRGB()
        otf = vtk.vtkPiecewiseFunction()
        for s, r, g, b, a in TF_POINTS:
            ctf.AddRGBPoint(s, r, g, b)
            otf.AddPoint(s, a)
        prop = vtk.vtkVolumeProperty()
        prop.SetColor(ctf)
        prop.SetScalarOpacity(otf)
        prop.SetScalarOpacityUnitDistance(ref_length)
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOff()
        prop.IndependentComponentsOn()

        m = self.make_mapper(step_world)
        m.SetInputData(data)
        m.SetBlendModeToComposite()
        self.mapper = m

        vol = vtk.vtkVolume()
        vol.SetMapper(m)
        vol.SetProperty(prop)
        self.volume = vol

        ren = vtk.vtkRenderer()
        ren.SetBackground(0.0, 0.0, 0.0)
        ren.AddVolume(vol)
        cam = ren.GetActiveCamera()
        eye = np.array(view["eye"], dtype=float)
        fwd = np.array(view["forward"], dtype=float)
        if view.get("projection", "orthographic") != "orthographic":
            raise RuntimeError("only orthographic views are wired up")
        cam.ParallelProjectionOn()
        cam.SetPosition(*eye)
        cam.SetFocalPoint(*(eye + fwd))
        cam.SetViewUp(*view["up"])
        cam.SetParallelScale(view["half_height"])
        ren.ResetCameraClippingRange()
        self.renderer, self.camera = ren, cam

        win = vtk.vtkRenderWindow()
        win.SetOffScreenRendering(1)
        win.SetSize(image_px[0], image_px[1])
        win.SetMultiSamples(0)
        win.AddRenderer(ren)
        self.window = win

    def make_mapper(self, step_world):
        """The volume mapper and its sampling settings (vtk_gpu_peer.py overrides this)."""
        m = vtk.vtkFixedPointVolumeRayCastMapper()
        m.SetAutoAdjustSampleDistances(0)
        if hasattr(m, "SetLockSampleDistanceToInputSpacing"):
            m.SetLockSampleDistanceToInputSpacing(0)
        m.SetSampleDistance(step_world)
        m.SetInteractiveSampleDistance(step_world)
        m.SetImageSampleDistance(1.0)
        m.SetMinimumImageSampleDistance(1.0)
        m.SetMaximumImageSampleDistance(1.0)
        m.IntermixIntersectingGeometryOff()
        return m

    def render_timed(self, frames, warmups=2):
        times = []
        for i in range(warmups + frames):
            self.volume.Modified()  # force a fresh ray cast (no cached image)
            self.camera.Modified()
            t0 = time.perf_counter()
            self.window.Render()
            dt = (time.perf_counter() - t0) * 1e3
            if i >= warmups:
                times.append(dt)
        return times

    def grab(self):
        """RGB in [0, 1] (8-bit framebuffer), row 0 at the top."""
        w2i = vtk.vtkWindowToImageFilter()
        w2i.SetInput(self.window)
        w2i.ReadFrontBufferOff()
        w2i.SetInputBufferTypeToRGB()
        w2i.Modified()
        w2i.Update()
        img = w2i.GetOutput()
        w, h, _ = img.GetDimensions()
        a = numpy_support.vtk_to_numpy(img.GetPointData().GetScalars()).reshape(h, w, -1)[:, :, :3]
        return a.astype(np.float64) / 255.0  # rows bottom-up (VTK convention); flipped by caller

    def threads(self):
        try:
            return int(self.mapper.GetNumberOfThreads())
        except AttributeError:
            return None


# ---------------------------------------------------------------------------------------------


def private_hvr_copy(hvr, workdir):
    """Copies the hvr binary into workdir and returns (copy, sha256 prefix, build time), so that a
    rebuild during the run cannot mix two versions."""
    import hashlib
    hvr_copy = os.path.join(workdir, "hvr-under-test")
    shutil.copy2(hvr, hvr_copy)
    with open(hvr_copy, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()[:16]
    built = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(os.path.getmtime(hvr)))
    return hvr_copy, sha, built


def median(v):
    s = sorted(v)
    n = len(s)
    return 0.0 if n == 0 else (s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2]))


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hvr", default="./build/app/hvr", help="hvr binary (default ./build/app/hvr)")
    ap.add_argument("--size", type=int, default=41, help="phantom grid size N (N^3, default 41)")
    ap.add_argument("--image", type=int, default=512, help="image width = height in pixels (default 512)")
    ap.add_argument("--frames", type=int, default=10, help="timed frames each, after 2 warm-ups (default 10)")
    ap.add_argument("--step", type=float, default=0.25, help="step in reference lengths (default 0.25)")
    ap.add_argument("--ref-step", type=float, default=0.02, help="reference image step (default 0.02)")
    ap.add_argument("--reference-length", type=float, default=None,
                    help="transfer-function reference length, world (default: voxel spacing, hvr's default)")
    ap.add_argument("--threads", type=int, default=0, help="hvr --threads (default 0: all cores)")
    ap.add_argument("--rounds", type=int, default=1,
                    help="repeat the timings R times, alternating VTK and hvr, and pool the frames "
                         "(fairer on a loaded machine; default 1)")
    ap.add_argument("--keep", metavar="DIR", help="keep the images in DIR")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    args = ap.parse_args()

    hvr = os.path.abspath(args.hvr)
    if not os.access(hvr, os.X_OK):
        sys.exit("vtk_raycast_peer: hvr binary %s not found (build it: ./dev.sh build)" % hvr)
    values, spacing = marschner_lobb(args.size)
    ref_length = args.reference_length if args.reference_length else spacing
    step_world = args.step * ref_length
    base_sets = ["volume.size=%d" % args.size, "image.width=%d" % args.image, "image.height=%d" % args.image,
                 "transfer_function.reference_length=%.17g" % ref_length,
                 "method.name=raycast"]

    load_before = os.getloadavg()
    workdir = args.keep or tempfile.mkdtemp(prefix="hvr-peer-")
    os.makedirs(workdir, exist_ok=True)
    try:
        hvr, hvr_sha, hvr_mtime = private_hvr_copy(hvr, workdir)
        # hvr reference (fine step, no shortcuts).
        ref_path = os.path.join(workdir, "hvr_ref_step%g.tif" % args.ref_step)
        ref_stats = run_hvr(hvr, base_sets + ["method.step=%g" % args.ref_step], ref_path, 1, args.threads)
        ref = load_hvr_image(ref_path)
        view = ref_stats["view"]

        rows = []
        # hvr at the benchmark step: reference settings, then with early termination + skipping.
        hvr_cases = [
            ("hvr raycast step %g (no ET, no skip)" % args.step, "hvr_ref_settings",
             ["method.step=%g" % args.step, "method.early_termination=1", "method.empty_space_skipping=false"]),
            ("hvr raycast step %g (ET 0.998 + skip)" % args.step, "hvr_fast",
             ["method.step=%g" % args.step, "method.early_termination=0.998", "method.empty_space_skipping=true"]),
        ]
        for label, key, sets in hvr_cases:
            path = os.path.join(workdir, "%s.tif" % key)
            st = run_hvr(hvr, base_sets + sets, path, args.frames, args.threads)
            img = load_hvr_image(path)
            row = {"key": key, "label": label, "median_ms": st["frame_ms_median"], "frame_ms": st["frame_ms"],
                   "prepare_ms": st.get("prepare_ms"), "samples": st.get("samples"), "image": path,
                   "bits": "16-bit TIFF"}
            row.update(errors(img, ref))
            # What the same image would score through an 8-bit framebuffer, as VTK's is.
            row["rmse_lsb_8bit"] = errors(np.rint(img * 255.0) / 255.0, ref)["rmse_lsb"]
            rows.append(row)

        # VTK at the same step.
        peer = VtkPeer(values, spacing, ref_length, step_world, view, (ref.shape[1], ref.shape[0]))
        t0 = time.perf_counter()
        peer.window.Render()  # first render: builds the mapper's tables, GL context
        first_ms = (time.perf_counter() - t0) * 1e3
        times = peer.render_timed(args.frames)
        # Check that a Render() with nothing modified is a full ray cast too (no cached image).
        t0 = time.perf_counter()
        peer.window.Render()
        unmodified_ms = (time.perf_counter() - t0) * 1e3
        raw = peer.grab()
        # Orientation: VTK's rows run bottom-up; check both and keep the one that matches.
        cand = {"flipped": raw[::-1], "as-is": raw}
        errs = {k: errors(v, ref) for k, v in cand.items()}
        orient = min(errs, key=lambda k: errs[k]["rmse_lsb"])
        vtk_img = cand[orient]
        if args.keep:
            save_png(vtk_img, os.path.join(workdir, "vtk.png"))
        vrow = {"key": "vtk", "label": "VTK FixedPointRayCast step %g" % args.step, "median_ms": median(times),
                "frame_ms": times, "prepare_ms": first_ms, "samples": None, "bits": "8-bit framebuffer",
                "orientation": orient, "unmodified_render_ms": unmodified_ms,
                "other_orientation_rmse_lsb": errs["as-is" if orient == "flipped" else "flipped"]["rmse_lsb"]}
        vrow.update(errs[orient])
        rows.insert(0, vrow)

        # More rounds: VTK, then each hvr case, again and again, so that both see the same load.
        for _ in range(1, max(1, args.rounds)):
            vrow["frame_ms"] += peer.render_timed(args.frames)
            for (label, key, sets), row in zip(hvr_cases, rows[1:]):
                row["frame_ms"] += run_hvr(hvr, base_sets + sets, None, args.frames, args.threads)["frame_ms"]
        for row in rows:
            row["median_ms"] = median(row["frame_ms"])
            row["min_ms"] = min(row["frame_ms"])

        fast = next(r for r in rows if r["key"] == "hvr_fast")
        result = {
            "machine": {"nproc": os.cpu_count(), "cpu": cpu_model(), "vtk": vtk.vtkVersion.GetVTKVersion(),
                        "vtk_threads": peer.threads(), "hvr_threads": args.threads or os.cpu_count(),
                        "loadavg_before": load_before, "loadavg_after": os.getloadavg(),
                        "hvr_binary": {"path": os.path.abspath(args.hvr), "sha256_16": hvr_sha, "mtime": hvr_mtime}},
            "scene": {"size": args.size, "spacing": spacing, "reference_length": ref_length, "step": args.step,
                      "step_world": step_world, "image": args.image, "view": view, "frames": args.frames,
                      "rounds": max(1, args.rounds)},
            "reference": {"step": args.ref_step, "frame_ms": ref_stats["frame_ms_median"], "image": ref_path},
            "rows": rows,
            "speed_ratio_hvr_fast_over_vtk": vrow["median_ms"] / fast["median_ms"] if fast["median_ms"] else None,
            "speed_ratio_hvr_fast_over_vtk_min": vrow["min_ms"] / fast["min_ms"] if fast["min_ms"] else None,
        }
        print_table(result)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(result, f, indent=2)
    finally:
        if not args.keep:
            shutil.rmtree(workdir, ignore_errors=True)


def save_png(rgb, path):
    img = vtk.vtkImageData()
    h, w, _ = rgb.shape
    img.SetDimensions(w, h, 1)
    a = np.clip(np.rint(rgb[::-1] * 255.0), 0, 255).astype(np.uint8).reshape(-1, 3)
    img.GetPointData().SetScalars(numpy_support.numpy_to_vtk(a, deep=True, array_type=vtk.VTK_UNSIGNED_CHAR))
    wr = vtk.vtkPNGWriter()
    wr.SetFileName(path)
    wr.SetInputData(img)
    wr.Write()


def print_table(r):
    m, s = r["machine"], r["scene"]
    print("machine: %d cores (%s); VTK %s (mapper threads %s); hvr --threads %d"
          % (m["nproc"], m["cpu"], m["vtk"], m["vtk_threads"], r["machine"]["hvr_threads"]))
    print("hvr binary: %s (sha256 %s..., built %s)" % (m["hvr_binary"]["path"], m["hvr_binary"]["sha256_16"],
                                                     m["hvr_binary"]["mtime"]))
    print("load average before/after: %s / %s" % (" ".join("%.2f" % x for x in m["loadavg_before"]),
                                                  " ".join("%.2f" % x for x in m["loadavg_after"])))
    print("scene: Marschner-Lobb %d^3, spacing %.6g, reference length %.6g, step %g ref = %.6g world, "
          "image %dx%d, %d timed frames (2 warm-ups) x %d round(s)"
          % (s["size"], s["spacing"], s["reference_length"], s["step"], s["step_world"], s["image"], s["image"],
             s["frames"], s["rounds"]))
    print("errors vs hvr reference (step %g, %.1f ms), RGB of associated colour over black, LSB = 1/255"
          % (r["reference"]["step"], r["reference"]["frame_ms"]))
    hdr = "%-40s %10s %8s %8s %9s %8s %8s  %s" % ("renderer", "median_ms", "fps", "min_ms", "rmse_lsb", "max_lsb",
                                                  "psnr_db", "image compared")
    print(hdr)
    print("-" * len(hdr))
    for row in r["rows"]:
        fps = 1e3 / row["median_ms"] if row["median_ms"] else float("inf")
        print("%-40s %10.2f %8.2f %8.2f %9.3f %8.2f %8.2f  %s" % (row["label"], row["median_ms"], fps, row["min_ms"],
                                                                 row["rmse_lsb"], row["max_lsb"], row["psnr_db"],
                                                                 row["bits"]))
    v = r["rows"][0]
    print("VTK: first render (tables + GL context) %.1f ms; a Render() with nothing modified %.1f ms (full re-cast);"
          % (v["prepare_ms"], v["unmodified_render_ms"]))
    print("     image orientation used: %s (the other orientation scores rmse %.2f LSB)"
          % (v["orientation"], v["other_orientation_rmse_lsb"]))
    for row in r["rows"][1:]:
        print("%s: prepare %.2f ms, %s samples; rmse if quantised to 8 bit like VTK's framebuffer: %.3f LSB"
              % (row["label"], row["prepare_ms"] or 0.0, row["samples"], row["rmse_lsb_8bit"]))
    ratio = r["speed_ratio_hvr_fast_over_vtk"]
    print("speed ratio (VTK ms / hvr-fast ms): %.2fx on medians %s, %.2fx on minima"
          % (ratio, "(hvr faster)" if ratio > 1 else "(VTK faster)", r["speed_ratio_hvr_fast_over_vtk_min"]))


if __name__ == "__main__":
    main()
