#!/usr/bin/env python3
"""Plots of an `hvr bench` (or `hvr demo`) results.json: speed against error.

usage: plot.py DIR [--out OUT] [--error rmse_lsb|max_abs_lsb]

Reads DIR/results.json and writes into OUT (default DIR), for each scene:
  error_vs_time_<scene>.png     the error against the median frame time, log-log: per series (method
                                plus its fixed options) every point and a curve through the series'
                                own Pareto front; the scene's Pareto front over all series (no other
                                point is both faster and more accurate) highlighted and labelled;
  time_vs_<param>_<scene>.png   the median frame time (bars: min-max) against each swept parameter,
                                one line per series and setting of the other swept parameters.
Only points with status "ok" are drawn; skipped and failed ones are listed in results.md.
Needs matplotlib (Debian: python3-matplotlib).
"""

import argparse
import json
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend is chosen first)
from matplotlib.ticker import FuncFormatter  # noqa: E402

# An RMSE of 0 (a point identical to the reference) cannot sit on a log axis: drawn at this floor.
ERROR_FLOOR = 1e-3


def number(value, default=float("nan")):
    """A results.json number: JSON numbers, "inf"/"-inf"/"nan" strings, or null."""
    if value is None:
        return default
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


def file_part(text):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text)).strip("_") or "x"


def pareto_front(points):
    """Indices of the points no other point dominates (time and error both no larger, one smaller)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def subtitle(run):
    machine = run.get("machine", {})
    gl = run.get("gl", {})
    parts = [machine.get("cpu", ""), "%s cores" % machine.get("cores", "?"), gl.get("renderer", ""),
             "%s threads" % run.get("threads", "?"), run.get("date", "")]
    return ", ".join(p for p in parts if p)


def scene_order(results):
    names = [s.get("name") for s in results.get("scenes", []) if s.get("name") is not None]
    for p in results.get("points", []):
        if p.get("scene") not in names:
            names.append(p.get("scene"))
    return names


def references(results):
    return {s.get("name"): s.get("reference", "") for s in results.get("scenes", [])}


def plain_log_axis(axis):
    """Tick labels as plain numbers (0.5, 8, 20) rather than powers of ten on a log axis."""
    def minor(v, _):
        if v <= 0:
            return ""
        lo, hi = sorted(axis.get_view_interval())
        narrow = lo > 0 and math.log10(hi / lo) < 1.2  # under about a decade: label every minor tick
        mantissa = round(v / 10 ** math.floor(math.log10(v)), 6)
        return "%g" % v if narrow or mantissa in (2, 5) else ""

    axis.set_major_formatter(FuncFormatter(lambda v, _: "%g" % v))
    axis.set_minor_formatter(FuncFormatter(minor))


def series_colours(series):
    cmap = plt.get_cmap("tab20" if len(series) > 10 else "tab10")
    return {name: cmap(i % cmap.N) for i, name in enumerate(series)}


def plot_error_vs_time(scene, points, error_key, run, reference, out):
    series = []
    for p in points:
        if p["series"] not in series:
            series.append(p["series"])
    colours = series_colours(series)
    fig, ax = plt.subplots(figsize=(10, 6.2))
    coords = [(p["time"], max(p["error"], ERROR_FLOOR)) for p in points]
    # Each series: every point as a marker, the line through its own Pareto front (its best
    # trade-offs), so a sweep over two parameters does not zigzag.
    for name in series:
        mine = [c for c, p in zip(coords, points) if p["series"] == name]
        ax.scatter([c[0] for c in mine], [c[1] for c in mine], s=16, color=colours[name], zorder=2)
        front = [mine[i] for i in pareto_front(mine)]
        ax.plot([c[0] for c in front], [c[1] for c in front], "-", color=colours[name], label=name, linewidth=1.3,
                zorder=2)
    # The scene's Pareto front over every series: no other point is both faster and more accurate.
    front = pareto_front(coords)
    fx = [coords[i][0] for i in front]
    fy = [coords[i][1] for i in front]
    ax.step(fx, fy, where="post", color="black", alpha=0.2, linewidth=7, solid_capstyle="round",
            label="Pareto front (all)", zorder=0)
    ax.scatter(fx, fy, s=70, facecolors="none", edgecolors="black", linewidths=1.2, zorder=3)
    last = None
    for k, i in enumerate(front):
        x, y = coords[i]
        if last and abs(math.log10(x / last[0])) < 0.08 and abs(math.log10(y / last[1])) < 0.08:
            continue  # too close to the previous label to be read
        text = points[i]["series"] + ("" if points[i]["setting"] == "default" else " " + points[i]["setting"])
        ax.annotate(text, (x, y), textcoords="offset points", xytext=(6, 5 if k % 2 == 0 else -11), fontsize=6,
                    color="0.15")
        last = (x, y)
    ax.set_xscale("log")
    ax.set_yscale("log")
    plain_log_axis(ax.xaxis)
    plain_log_axis(ax.yaxis)
    ax.set_xlabel("median frame time (ms, log)")
    label = {"rmse_lsb": "RMSE", "max_abs_lsb": "max |error|"}.get(error_key, error_key)
    ax.set_ylabel("%s (LSB of associated RGBA, log)" % label)
    title = "%s: %s against frame time" % (scene, label)
    if reference:
        title += " (reference: %s)" % reference
    ax.set_title(title + "\n" + subtitle(run), fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    if any(p["error"] < ERROR_FLOOR for p in points):
        ax.text(0.01, 0.01, "errors below %g LSB drawn at %g" % (ERROR_FLOOR, ERROR_FLOOR), fontsize=7,
                transform=ax.transAxes)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    path = os.path.join(out, "error_vs_time_%s.png" % file_part(scene))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_time_vs_param(scene, points, param, run, out):
    having = [p for p in points if param in p["params"]]
    values = []
    for p in having:
        if p["params"][param] not in values:
            values.append(p["params"][param])
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric:
        values.sort()
    position = {json.dumps(v): (float(v) if numeric else i) for i, v in enumerate(values)}
    lines = {}
    for p in having:
        others = " ".join("%s=%s" % (k, p["params"][k]) for k in sorted(p["params"]) if k != param)
        lines.setdefault((p["series"] + (" " + others if others else "")), []).append(p)
    colours = series_colours(list(lines))
    fig, ax = plt.subplots(figsize=(9.5, 5.5))
    for name, mine in lines.items():
        mine.sort(key=lambda p: position[json.dumps(p["params"][param])])
        xs = [position[json.dumps(p["params"][param])] for p in mine]
        ys = [p["time"] for p in mine]
        lo = [max(0.0, p["time"] - p["time_min"]) for p in mine]
        hi = [max(0.0, p["time_max"] - p["time"]) for p in mine]
        ax.errorbar(xs, ys, yerr=[lo, hi], fmt="-o", color=colours[name], label=name, markersize=4,
                    linewidth=1.2, capsize=2)
    if numeric:
        positive = [float(v) for v in values if float(v) > 0]
        if len(positive) == len(values) and len(values) > 1 and max(positive) / min(positive) >= 4:
            ax.set_xscale("log")
        ax.set_xticks([float(v) for v in values])
        ax.set_xticklabels([str(v) for v in values])
        ax.minorticks_off()
    else:
        ax.set_xticks(list(range(len(values))))
        ax.set_xticklabels([str(v) for v in values])
    ax.set_yscale("log")
    plain_log_axis(ax.yaxis)
    ax.set_xlabel(param)
    ax.set_ylabel("median frame time (ms, log; bars: min-max)")
    ax.set_title("%s: frame time against %s\n%s" % (scene, param, subtitle(run)), fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    path = os.path.join(out, "time_vs_%s_%s.png" % (file_part(param), file_part(scene)))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", help="folder holding results.json")
    parser.add_argument("--out", help="folder for the PNGs (default: DIR)")
    parser.add_argument("--error", default="rmse_lsb", choices=["rmse_lsb", "max_abs_lsb"],
                        help="the error axis (default rmse_lsb)")
    args = parser.parse_args()
    source = os.path.join(args.dir, "results.json")
    try:
        with open(source) as f:
            results = json.load(f)
    except (OSError, ValueError) as e:
        print("plot.py: %s: %s" % (source, e), file=sys.stderr)
        return 2
    if results.get("format") != "hvr-bench-results":
        print("plot.py: %s: not an hvr results file (no \"format\": \"hvr-bench-results\")" % source,
              file=sys.stderr)
        return 2
    out = args.out or args.dir
    os.makedirs(out, exist_ok=True)
    run = results.get("run", {})
    refs = references(results)
    written = []
    for scene in scene_order(results):
        points = []
        for p in results.get("points", []):
            if p.get("scene") != scene or p.get("status", "ok") != "ok":
                continue
            frame = p.get("frame_ms", {})
            time = number(frame.get("median"))
            error = number(p.get("error", {}).get(args.error))
            if not (time > 0 and math.isfinite(time) and math.isfinite(error)):
                continue
            points.append({"series": p.get("series") or p.get("method", "?"), "setting": p.get("setting", ""),
                           "params": p.get("params") or {}, "time": time, "error": error,
                           "time_min": number(frame.get("min"), time), "time_max": number(frame.get("max"), time)})
        if not points:
            continue
        written.append(plot_error_vs_time(scene, points, args.error, run, refs.get(scene, ""), out))
        params = []
        for p in points:
            for k in p["params"]:
                if k not in params:
                    params.append(k)
        for param in params:
            written.append(plot_time_vs_param(scene, points, param, run, out))
    print("plot.py: wrote %d plots in %s" % (len(written), out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
