#!/usr/bin/env python3
"""Peer benchmark for tetrahedral meshes: VTK's projected-tetrahedra mapper
(vtkOpenGLProjectedTetrahedraMapper, through vtkProjectedTetrahedraMapper's factory) and its
unstructured-grid ray caster (vtkUnstructuredGridVolumeRayCastMapper), on the mesh, transfer
function, camera and image size that `hvr_tet_peer_tool export` wrote.  World space is the mesh's.

    xvfb-run -a python3 bench/peers/vtk_tet_peer.py render --view DIR/view.json --out DIR [--frames N]
    python3 bench/peers/vtk_tet_peer.py table --hvr LABEL=render.json... --vtk DIR/vtk.json --compare compare.json

`render` writes DIR/vtk-pt.png, DIR/vtk-raycast.png (8-bit, straight alpha, as PNG holds it) and
DIR/vtk.json (timings, settings, what each mapper reported).  `table` prints the markdown table
bench/tet_peer.sh shows.  Usually run through bench/tet_peer.sh; docs/tet-peers.md has what is
matched, what cannot be, and the results.  Not part of the tests; installs nothing.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
# Importing checks for VTK + numpy and re-runs *this* script under /usr/bin/python3 if needed.
import vtk_raycast_peer  # noqa: E402,F401

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import vtk  # noqa: E402
from vtk.util import numpy_support  # noqa: E402

from vtk_raycast_peer import cpu_model, median  # noqa: E402

VIEW_FORMAT = "hvr-tet-peer-view 1"
# hvr's alpha a is the opacity of one reference length, so its extinction is -ln(1 - a) per
# reference length, infinite at a = 1; VTK needs a finite attenuation, so a is capped here
# (extinction 13.9 per reference length: a slab a tenth of a reference length thick is 75% opaque).
MAX_ALPHA = 1.0 - 2.0 ** -20


# ---------------------------------------------------------------------------------------------
# transfer function


def extinction(a):
    """Extinction per reference length of hvr's per-reference-length opacity a (optical-model.md)."""
    return -math.log1p(-min(max(a, 0.0), MAX_ALPHA))


def vtk_transfer_function(points, tolerance=1e-3):
    """hvr's points [v, r, g, b, a] (raw scalar v, straight colour, a = opacity of one reference
    length, linear in v between points) as VTK's [v, r, g, b, tau] rows, tau = extinction per
    reference length.

    VTK interprets a vtkPiecewiseFunction value as an attenuation coefficient per unit distance
    (both mappers: exp(-tau * length / unit)), linear between its points; hvr's extinction
    -ln(1 - a(v)) is not linear in v, so each segment is split until the linear interpolation of
    tau is within `tolerance` x max tau of the exact curve.  Two points at the same v (a step)
    cannot be given to a vtkPiecewiseFunction, which keeps one; the later one is moved by 1e-7 of
    the range (the returned `moved` counts them).  Returns (rows, moved)."""
    pts = [list(map(float, p)) for p in points]
    span = (pts[-1][0] - pts[0][0]) or 1.0
    moved = 0
    for i in range(1, len(pts)):
        if pts[i][0] <= pts[i - 1][0]:
            pts[i][0] = pts[i - 1][0] + 1e-7 * span
            moved += 1
    tau_max = max(extinction(p[4]) for p in pts) or 1.0
    rows = []
    for i in range(len(pts)):
        p = pts[i]
        rows.append([p[0], p[1], p[2], p[3], extinction(p[4])])
        if i + 1 == len(pts):
            break
        q = pts[i + 1]
        for m in range(1, 257):
            # m pieces; check the chord of tau against the curve at 16 points per piece.
            f = np.linspace(0.0, 1.0, 16 * m + 1)
            exact = -np.log1p(-np.clip(p[4] + f * (q[4] - p[4]), 0.0, MAX_ALPHA))
            knots = exact[::16]
            chord = np.interp(f, f[::16], knots)
            if np.max(np.abs(chord - exact)) <= tolerance * tau_max:
                break
        for k in range(1, m):
            t = k / m
            lerp = [p[c] + t * (q[c] - p[c]) for c in range(5)]
            rows.append(lerp[:4] + [extinction(lerp[4])])
    return rows, moved


# ---------------------------------------------------------------------------------------------
# VTK


def read_mesh(path):
    r = vtk.vtkUnstructuredGridReader()
    r.SetFileName(path)
    r.ReadAllScalarsOn()
    r.Update()
    grid = r.GetOutput()
    if grid is None or grid.GetNumberOfCells() == 0:
        raise SystemExit("%s: VTK read no cells" % path)
    types = numpy_support.vtk_to_numpy(grid.GetCellTypesArray()) if grid.GetCellTypesArray() else None
    if types is not None and np.any(types != vtk.VTK_TETRA):
        bad = int(np.argmax(types != vtk.VTK_TETRA))
        raise SystemExit("%s: cell %d has VTK type %d; both VTK mappers need tetrahedra (type 10)"
                         % (path, bad, int(types[bad])))
    scalars = grid.GetPointData().GetScalars()
    if scalars is None:
        raise SystemExit("%s: no point scalars" % path)
    return grid


class TetPeer:
    """One mapper in its own render window: mesh, volume property, camera, window of the view."""

    def __init__(self, grid, view, kind, tf_rows, scale, threads, integrator):
        self.kind = kind
        ctf = vtk.vtkColorTransferFunction()
        ctf.SetColorSpaceToRGB()
        ctf.ClampingOn()
        otf = vtk.vtkPiecewiseFunction()
        otf.ClampingOn()
        for v, r, g, b, tau in tf_rows:
            ctf.AddRGBPoint(v, r, g, b)
            otf.AddPoint(v, tau / scale)
        prop = vtk.vtkVolumeProperty()
        prop.SetColor(ctf)
        prop.SetScalarOpacity(otf)
        # tau / scale per (reference length / scale): the same extinction, with the largest
        # stored value 1 (the projected-tetrahedra mapper keeps it in 8 bits of [0, 1]).
        prop.SetScalarOpacityUnitDistance(view["reference_length"] / scale)
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOff()
        prop.IndependentComponentsOn()

        if kind == "pt":
            m = vtk.vtkProjectedTetrahedraMapper()  # the factory gives vtkOpenGLProjectedTetrahedraMapper
        else:
            m = vtk.vtkUnstructuredGridVolumeRayCastMapper()
            m.SetAutoAdjustSampleDistances(0)
            m.SetImageSampleDistance(1.0)
            m.SetMinimumImageSampleDistance(1.0)
            m.SetMaximumImageSampleDistance(1.0)
            m.IntermixIntersectingGeometryOff()
            if threads:
                m.SetNumberOfThreads(threads)
            if integrator != "default":
                m.SetRayIntegrator({"partial": vtk.vtkUnstructuredGridPartialPreIntegration,
                                    "preintegration": vtk.vtkUnstructuredGridPreIntegration,
                                    "linear": vtk.vtkUnstructuredGridLinearRayIntegrator}[integrator]())
        m.SetInputData(grid)
        m.SetBlendModeToComposite()
        self.mapper = m

        vol = vtk.vtkVolume()
        vol.SetMapper(m)
        vol.SetProperty(prop)
        self.volume = vol

        ren = vtk.vtkRenderer()
        # Transparent black: the window holds associated RGBA (see docs/tet-peers.md); the scene's
        # background is composited afterwards, as hvr composites it.
        ren.SetBackground(0.0, 0.0, 0.0)
        ren.SetBackgroundAlpha(0.0)
        ren.AddVolume(vol)
        cam = ren.GetActiveCamera()
        cam.SetPosition(*view["eye"])
        cam.SetFocalPoint(*view["target"])
        cam.SetViewUp(*view["up"])
        if view["projection"] == "orthographic":
            cam.ParallelProjectionOn()
            cam.SetParallelScale(view["parallel_scale"])
        else:
            cam.ParallelProjectionOff()
            cam.SetViewAngle(view["view_angle_deg"])  # vertical, as hvr's fov_y
        cam.SetClippingRange(view["near"], view["far"])
        self.renderer, self.camera = ren, cam

        win = vtk.vtkRenderWindow()
        win.SetOffScreenRendering(1)
        win.SetSize(view["width"], view["height"])
        win.SetMultiSamples(0)
        win.SetAlphaBitPlanes(1)
        win.AddRenderer(ren)
        self.window = win

    def render_timed(self, frames, warmups):
        """Per frame: Render() alone, and Render() + an RGBA8 read-back of the window (hvr's frame
        time includes its own read-back into a float image)."""
        w, h = self.window.GetSize()
        pix = vtk.vtkUnsignedCharArray()
        render_ms, readback_ms = [], []
        for i in range(warmups + frames):
            self.volume.Modified()  # nothing cached: each frame sorts / casts again
            self.camera.Modified()
            t0 = time.perf_counter()
            self.window.Render()
            t1 = time.perf_counter()
            self.window.GetRGBACharPixelData(0, 0, w - 1, h - 1, 0, pix)
            t2 = time.perf_counter()
            if i >= warmups:
                render_ms.append((t1 - t0) * 1e3)
                readback_ms.append((t2 - t0) * 1e3)
        return render_ms, readback_ms

    def grab(self):
        """Associated RGBA in [0, 1] from the window's 8-bit back buffer, row 0 at the top."""
        w, h = self.window.GetSize()
        arr = vtk.vtkFloatArray()
        self.window.GetRGBAPixelData(0, 0, w - 1, h - 1, 0, arr)
        a = numpy_support.vtk_to_numpy(arr).reshape(h, w, 4).astype(np.float64)
        return a[::-1]  # VTK's row 0 is the bottom

    def settings(self):
        m = self.mapper
        out = {"class": m.GetClassName(), "clipping_range": list(self.camera.GetClippingRange()),
               "unit_distance": self.volume.GetProperty().GetScalarOpacityUnitDistance()}
        if self.kind == "pt":
            out["visibility_sort"] = m.GetVisibilitySort().GetClassName()
            out["use_floating_point_framebuffer"] = bool(m.GetUseFloatingPointFrameBuffer())
        else:
            out["threads"] = m.GetNumberOfThreads()
            out["image_sample_distance"] = m.GetImageSampleDistance()
            out["ray_cast_function"] = m.GetRayCastFunction().GetClassName()
            integ = m.GetRayIntegrator()
            # With none set, the mapper picks one per render; for point scalars and independent
            # components that is vtkUnstructuredGridPreIntegration (vtkUnstructuredGridVolumeRayCastMapper::Render).
            out["ray_integrator"] = integ.GetClassName() if integ else "default (vtkUnstructuredGridPreIntegration)"
        return out


def gl_strings(window):
    info = {}
    for line in (window.ReportCapabilities() or "").splitlines():
        for key in ("vendor", "renderer", "version"):
            tag = "OpenGL %s string:" % key
            if line.strip().startswith(tag):
                info[key] = line.split(":", 1)[1].strip()
    return info


def over_background(img, background):
    """C + (1 - A) * background, on associated RGBA (docs/optical-model.md)."""
    bg = np.asarray(background, dtype=np.float64)
    if not np.any(bg):
        return img
    return img + (1.0 - img[:, :, 3:4]) * bg


def write_png(img, path):
    """Associated RGBA [rows top-down] -> 8-bit straight-alpha PNG (hvr reads PNG as straight).
    Returns the largest round-trip error in LSB of associated colour and the pixels whose
    colour an alpha of 0 cannot hold."""
    q = np.clip(np.rint(img * 255.0), 0, 255)
    a = q[:, :, 3:4]
    straight = np.where(a > 0, np.clip(np.rint(q[:, :, :3] * 255.0 / np.maximum(a, 1)), 0, 255), 0)
    back = np.concatenate([straight * a / 255.0, a], axis=2)  # what read_image returns, x 255
    roundtrip = float(np.max(np.abs(back - img * 255.0)))
    lost = int(np.count_nonzero((a[:, :, 0] == 0) & np.any(q[:, :, :3] > 0, axis=2)))
    rgba = np.concatenate([straight, a], axis=2).astype(np.uint8)
    h, w, _ = rgba.shape
    data = vtk.vtkImageData()
    data.SetDimensions(w, h, 1)
    # vtkImageData's row 0 is the bottom; vtkPNGWriter writes the top row first.
    flat = np.ascontiguousarray(rgba[::-1]).reshape(-1, 4)
    data.GetPointData().SetScalars(numpy_support.numpy_to_vtk(flat, deep=True, array_type=vtk.VTK_UNSIGNED_CHAR))
    wr = vtk.vtkPNGWriter()
    wr.SetFileName(path)
    wr.SetInputData(data)
    wr.Write()
    return roundtrip, lost


def render_command(args):
    with open(args.view) as f:
        view = json.load(f)
    if view.get("format") != VIEW_FORMAT:
        raise SystemExit("%s: format is %r, expected %r (written by hvr_tet_peer_tool export)"
                         % (args.view, view.get("format"), VIEW_FORMAT))
    mesh_path = args.mesh or os.path.join(os.path.dirname(os.path.abspath(args.view)), view["mesh"])
    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    grid = read_mesh(mesh_path)
    read_ms = (time.perf_counter() - t0) * 1e3
    if grid.GetNumberOfCells() != view["cells"] or grid.GetNumberOfPoints() != view["points"]:
        raise SystemExit("%s: %d cells, %d points; view.json says %d, %d"
                         % (mesh_path, grid.GetNumberOfCells(), grid.GetNumberOfPoints(), view["cells"], view["points"]))
    tf_rows, moved = vtk_transfer_function(view["transfer_function"]["points"])
    scale = max(r[4] for r in tf_rows) or 1.0

    result = {"machine": {"nproc": os.cpu_count(), "cpu": cpu_model(), "vtk": vtk.vtkVersion.GetVTKVersion(),
                          "lp_num_threads": os.environ.get("LP_NUM_THREADS"), "loadavg_before": os.getloadavg()},
              "mesh": {"file": mesh_path, "cells": grid.GetNumberOfCells(), "points": grid.GetNumberOfPoints(),
                       "read_ms": read_ms},
              "transfer_function": {"vtk_points": len(tf_rows), "hvr_points": len(view["transfer_function"]["points"]),
                                    "steps_moved": moved, "attenuation_scale": scale,
                                    "unit_distance": view["reference_length"] / scale},
              "frames": args.frames, "warmups": args.warmups, "mappers": {}}
    for kind in args.mappers.split(","):
        if kind not in ("pt", "raycast"):
            raise SystemExit("--mappers: unknown mapper %r (pt, raycast)" % kind)
        peer = TetPeer(grid, view, kind, tf_rows, scale, args.threads, args.integrator)
        t0 = time.perf_counter()
        peer.window.Render()  # first render: GL context, shaders, colour tables, Bunyk's faces
        first_ms = (time.perf_counter() - t0) * 1e3
        render_ms, readback_ms = peer.render_timed(args.frames, args.warmups)
        img = over_background(peer.grab(), view["background"])
        png = os.path.join(args.out, "vtk-%s.png" % kind)
        roundtrip, lost = write_png(img, png)
        result["mappers"][kind] = {
            "label": {"pt": "VTK projected tetrahedra", "raycast": "VTK unstructured-grid ray cast"}[kind],
            "image": png, "first_render_ms": first_ms,
            "render_ms": render_ms, "render_ms_median": median(render_ms),
            "frame_ms": readback_ms, "frame_ms_median": median(readback_ms),
            "png_roundtrip_max_lsb": roundtrip, "png_lost_colour_pixels": lost,
            "max_alpha": float(img[:, :, 3].max()), "settings": peer.settings(), "gl": gl_strings(peer.window)}
        peer.window.Finalize()
        del peer
    result["machine"]["loadavg_after"] = os.getloadavg()
    with open(os.path.join(args.out, "vtk.json"), "w") as f:
        json.dump(result, f, indent=2)
    for kind, r in result["mappers"].items():
        print("%s: first render %.1f ms, median frame %.1f ms (Render() %.1f ms) over %d frames -> %s"
              % (r["label"], r["first_render_ms"], r["frame_ms_median"], r["render_ms_median"], args.frames, r["image"]))


# ---------------------------------------------------------------------------------------------
# the table


def table_command(args):
    """Rows from `hvr_tet_peer_tool render` JSONs (--hvr LABEL=FILE, in table order) and this
    script's vtk.json (--vtk), errors from the tool's compare JSON (--compare).  A label given
    several times (rounds, bench/tet_peer.sh's ROUNDS) gets the median of all its frames and of
    its prepare times."""
    rows, index = [], {}

    def add(label, image, prepare_ms, frame_ms):
        if label not in index:
            index[label] = {"label": label, "image": image, "prepare": [], "frames": []}
            rows.append(index[label])
        index[label]["prepare"].append(prepare_ms)
        index[label]["frames"] += frame_ms

    for item in args.hvr:
        label, _, path = item.partition("=")
        with open(path) as f:
            r = json.load(f)
        add(label, r["image"], r["prepare_ms"], r["frame_ms"])
    for path in args.vtk:
        with open(path) as f:
            v = json.load(f)
        for m in v["mappers"].values():
            add(m["label"], m["image"], m["first_render_ms"], m["frame_ms"])
    for r in rows:
        r["prepare_ms"], r["frame_ms"], r["rounds"] = median(r["prepare"]), median(r["frames"]), len(r["prepare"])
    # Untimed images (e.g. the reference rounded to 8 bits) go right after the first row, the reference.
    for k, item in enumerate(args.image):
        label, _, path = item.partition("=")
        rows.insert(1 + k, {"label": label, "image": path, "prepare_ms": None, "frame_ms": None})
    with open(args.compare) as f:
        cmp = json.load(f)
    errs = {os.path.realpath(e["image"]): e for e in cmp["images"]}
    reference = os.path.realpath(cmp["reference"])
    print("| method | prepare ms | median frame ms | RMSE LSB | max LSB | PSNR dB | SSIM |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    by_label = {}
    for r in rows:
        e = errs.get(os.path.realpath(r["image"]))
        by_label[r["label"]] = (r, e)
        line = "| %s | %s | %s | " % (r["label"], "–" if r["prepare_ms"] is None else "%.1f" % r["prepare_ms"],
                                     "–" if r["frame_ms"] is None else "%.1f" % r["frame_ms"])
        if os.path.realpath(r["image"]) == reference:
            line += "reference | | | |"
        elif e is None:
            line += "– | – | – | – |"
        else:
            psnr = "inf" if e["psnr_db"] is None else "%.2f" % e["psnr_db"]
            line += "%.3f | %.2f | %s | %.4f |" % (e["rmse_lsb"], e["max_abs_lsb"], psnr, e["ssim"])
        print(line)
    print()
    print("Errors against %s on associated RGBA (r, g, b, a together), LSB = 1/255; prepare for VTK = "
          "its first Render(); frame = Render() + RGBA8 read-back for VTK, render() with its float "
          "read-back for hvr." % cmp["reference_label"])
    if args.subject in by_label:
        s, se = by_label[args.subject]
        for label in args.peers:
            if label not in by_label:
                continue
            p, pe = by_label[label]
            if p["frame_ms"] is None or s["frame_ms"] is None:
                continue
            line = "- %s against %s: %.2fx the frame rate" % (args.subject, label, p["frame_ms"] / s["frame_ms"])
            if se and pe and pe["rmse_lsb"] > 0:
                line += ", %.2fx the RMSE (%.3f against %.3f LSB)" % (se["rmse_lsb"] / pe["rmse_lsb"], se["rmse_lsb"],
                                                                    pe["rmse_lsb"])
            print(line)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render view.json's mesh with both VTK mappers")
    r.add_argument("--view", required=True, help="view.json from hvr_tet_peer_tool export")
    r.add_argument("--mesh", help="the mesh (default: view.json's mesh, beside it)")
    r.add_argument("--out", required=True, help="folder for vtk-pt.png, vtk-raycast.png, vtk.json")
    r.add_argument("--frames", type=int, default=5, help="timed frames per mapper (median reported)")
    r.add_argument("--warmups", type=int, default=2, help="untimed frames after the first render")
    r.add_argument("--mappers", default="pt,raycast", help="comma-separated: pt, raycast")
    r.add_argument("--threads", type=int, default=0, help="ray-cast mapper threads (0: VTK's default, all cores)")
    r.add_argument("--integrator", default="default", choices=("default", "partial", "preintegration", "linear"),
                   help="ray-cast mapper's ray integrator (default: VTK's choice)")
    t = sub.add_parser("table", help="print the markdown table")
    t.add_argument("--hvr", action="append", default=[], help="LABEL=FILE: a hvr_tet_peer_tool render JSON")
    t.add_argument("--image", action="append", default=[], help="LABEL=FILE: an image scored but not timed")
    t.add_argument("--vtk", action="append", default=[], help="vtk.json from render (one per round)")
    t.add_argument("--compare", required=True, help="hvr_tet_peer_tool compare's JSON")
    t.add_argument("--subject", default="hvr tet-slice")
    t.add_argument("--peers", nargs="*", default=["VTK projected tetrahedra", "VTK unstructured-grid ray cast"])
    args = ap.parse_args()
    if args.command == "render":
        render_command(args)
    else:
        table_command(args)


if __name__ == "__main__":
    main()
