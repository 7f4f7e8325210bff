"""DIR/report.html: what an engineer sizing a controller's robustness margin reads first.

* outcome counts per controller (settled / up but not settled / off the rail / fell / error);
* stability maps over two varied parameters (``[report] map``, default the first two), one per
  controller side by side, coloured by outcome, with the failure boundary (solid) and the
  settling boundary (dashed) drawn between grid cells, and the paper's four cases marked;
* the cost maps: settling time, peak |F| and chatter over the same axes (shared colour scale);
* the margins through the paper's nominal point along each parameter (grid sweeps) and the
  failure boundary as a table (the largest value of the map's second axis that still stays up,
  for each value of the first);
* outcome fractions along each parameter (the Monte Carlo view), and metric distributions.

Plain SVG written by hand, no plotting library; the page has no external resources.
"""

from __future__ import annotations

import html
import json
import math
import os
from collections import defaultdict

from .store import open_store

OUTCOMES = ["settled", "up", "off_rail", "fell", "error"]
OUTCOME_COLOR = {"settled": "#2e7d32", "up": "#f2b705", "off_rail": "#7b1fa2", "fell": "#c62828", "error": "#8a8a8a"}
OUTCOME_TEXT = {"settled": "settled", "up": "stayed up, not settled", "off_rail": "left the rail (|x| > x_limit)",
                "fell": "fell (|θ| reached 90°)", "error": "simulation error"}
CONTROLLER_COLORS = ["#1565c0", "#ef6c00", "#2e7d32", "#6a1b9a", "#00838f"]
COST_METRICS = [("settling_time", "settling time [s]"), ("peak_force", "peak |F| [N]"), ("chatter", "chatter TV(F) [N]")]
# Angles are shown in degrees on every page of the project (the results keep the FMUs' radians).
DEG = 180.0 / math.pi
DIST_METRICS = [("settling_time", "settling time [s]", 1.0), ("iae_x", "IAE x [m·s]", 1.0),
                ("iae_theta", "IAE θ [deg·s]", DEG), ("peak_force", "peak |F| [N]", 1.0),
                ("effort", "effort ∫F² dt [N²·s]", 1.0), ("chatter", "chatter TV(F) [N]", 1.0),
                ("max_abs_x", "max |x| [m]", 1.0), ("late_theta", "late |θ| (last 2 s) [deg]", DEG)]
# A sequential colour scale (dark blue -> teal -> yellow), interpolated between these stops.
SCALE_STOPS = [(0.0, (0x2c, 0x1e, 0x6b)), (0.25, (0x2f, 0x5d, 0x9a)), (0.5, (0x21, 0x90, 0x8c)),
               (0.75, (0x6c, 0xc0, 0x5a)), (1.0, (0xf4, 0xe6, 0x3a))]

E = html.escape


def fmt(x, digits=3) -> str:
    """A number for people, by the rules of ipc_report::format::sig (the Rust reports): `digits`
    significant digits, whole numbers as they are (104000, not 1.04e+05), an exponent only below
    1e-3 and written as the Rust side writes it (2.28e-4)."""
    if x is None:
        return "–"
    if isinstance(x, str):
        return x
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x == 0:
        return "0"
    if not math.isfinite(x):
        return "–"
    a = abs(x)
    if a < 1e-3:
        mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    mag = int(math.floor(math.log10(a)))
    if mag >= digits - 1:
        return f"{round(x, digits - 1 - mag):.0f}"
    dec = max(0, digits - 1 - mag)
    return f"{x:.{dec}f}"


def tick(x) -> str:
    """A tick label: fmt() without trailing zeros."""
    t = fmt(x)
    if "." in t and "e" not in t:
        t = t.rstrip("0").rstrip(".")
    return t


def quantile(xs, q):
    xs = sorted(xs)
    if not xs:
        return None
    k = (len(xs) - 1) * q
    lo, hi = int(math.floor(k)), int(math.ceil(k))
    return xs[lo] + (xs[hi] - xs[lo]) * (k - lo)


def scale_color(f: float) -> str:
    f = min(1.0, max(0.0, f))
    for (a, ca), (b, cb) in zip(SCALE_STOPS, SCALE_STOPS[1:]):
        if f <= b:
            t = (f - a) / (b - a)
            c = [round(ca[i] + t * (cb[i] - ca[i])) for i in range(3)]
            return "#%02x%02x%02x" % tuple(c)
    return "#%02x%02x%02x" % SCALE_STOPS[-1][1]


class Axis:
    """A varied parameter as a plot axis: grid values at equal spacing, or a continuous range."""

    def __init__(self, meta: dict, values: list):
        self.field = meta["field"]
        # a parameter in radians is shown in degrees (its values stay radians)
        self.factor = DEG if meta.get("unit") == "rad" else 1.0
        self.unit = "deg" if meta.get("unit") == "rad" else meta.get("unit")
        self.kind = meta["kind"]
        self.grid = meta.get("grid")
        self.nominal = meta.get("nominal")
        present = [v for v in values if v is not None]
        if self.grid is None:
            # random sampling: continuous (items: the distinct values seen)
            if self.kind == "item":
                self.grid = sorted(set(present), key=str)
        if self.grid is not None:
            self.categorical = True
            self.lo, self.hi = -0.5, len(self.grid) - 0.5
        else:
            self.categorical = False
            lo, hi = (min(present), max(present)) if present else (0.0, 1.0)
            if meta.get("range"):  # the sampled range, not just the samples' extremes
                lo, hi = min(lo, meta["range"][0]), max(hi, meta["range"][1])
            if hi == lo:
                hi = lo + 1.0
            self.log = meta.get("scale") == "log" and lo > 0
            pad = 0.0 if self.log else 0.02 * (hi - lo)
            self.lo, self.hi = lo - pad, hi + pad

    @property
    def label(self) -> str:
        return f"{self.field} [{self.unit}]" if self.unit else self.field

    def show(self, v) -> str:
        """A value of this parameter as the report prints it (in degrees for an angle)."""
        return fmt(v * self.factor) if _num(v) else fmt(v)

    def index(self, v):
        """Position of value v in axis units (grid index, or the value)."""
        if v is None:
            return None
        if self.categorical:
            if v in self.grid:
                return float(self.grid.index(v))
            if isinstance(v, str):
                return None
            nums = self.grid
            if not nums or isinstance(nums[0], str):
                return None
            # interpolate between grid values (for marking the paper's cases)
            for i in range(len(nums) - 1):
                a, b = nums[i], nums[i + 1]
                if min(a, b) <= v <= max(a, b):
                    return i + (v - a) / (b - a) if b != a else float(i)
            return None
        if self.log:
            return math.log(v) if v > 0 else None
        return float(v)

    def frac(self, v):
        p = self.index(v)
        if p is None:
            return None
        lo, hi = (math.log(self.lo), math.log(self.hi)) if (not self.categorical and self.log) else (self.lo, self.hi)
        return (p - lo) / (hi - lo)

    def ticks(self, n=6):
        if self.categorical:
            k = len(self.grid)
            step = max(1, math.ceil(k / 9))
            return [(self.frac(v), tick(v * self.factor) if not isinstance(v, str) else v) for v in self.grid[::step]]
        lo, hi = self.lo, self.hi
        if self.log:
            out = []
            e0, e1 = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
            for e in range(e0, e1 + 1):
                for mult in (1, 2, 5):
                    v = mult * 10 ** e
                    if lo <= v <= hi:
                        out.append((self.frac(v), tick(v)))
            return out
        # round ticks in the unit shown (degrees for an angle)
        k = self.factor
        span = (hi - lo) * k
        raw = span / n
        mag = 10 ** math.floor(math.log10(raw))
        step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=raw)
        v = math.ceil(lo * k / step) * step
        out = []
        while v <= hi * k + 1e-12:
            out.append((self.frac(v / k), tick(round(v, 12))))
            v += step
        return out


class Svg:
    def __init__(self, w, h):
        self.w, self.h = w, h
        self.parts = []

    def add(self, s):
        self.parts.append(s)

    def rect(self, x, y, w, h, fill, stroke="none", extra=""):
        self.add(f'<rect x="{x:.2f}" y="{y:.2f}" width="{w:.2f}" height="{h:.2f}" fill="{fill}" stroke="{stroke}" {extra}/>')

    def line(self, x1, y1, x2, y2, stroke="#000", width=1.0, dash=None):
        d = f' stroke-dasharray="{dash}"' if dash else ""
        self.add(f'<line x1="{x1:.2f}" y1="{y1:.2f}" x2="{x2:.2f}" y2="{y2:.2f}" stroke="{stroke}" '
                 f'stroke-width="{width}"{d} stroke-linecap="square"/>')

    def text(self, x, y, s, size=11, anchor="start", extra=""):
        self.add(f'<text x="{x:.2f}" y="{y:.2f}" font-size="{size}" text-anchor="{anchor}" {extra}>{E(str(s))}</text>')

    def render(self):
        return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{self.w}" height="{self.h}" '
                f'viewBox="0 0 {self.w} {self.h}" font-family="sans-serif">' + "".join(self.parts) + "</svg>")


PLOT_W, PLOT_H = 330, 300
ML, MR, MT, MB = 62, 14, 30, 46


def frame(svg, xa: Axis, ya: Axis | None, title, ox=0):
    x0, y0 = ox + ML, MT
    svg.text(ox + ML + PLOT_W / 2, 18, title, size=13, anchor="middle", extra='font-weight="bold"')
    svg.rect(x0, y0, PLOT_W, PLOT_H, "none", "#444")
    for f, lab in xa.ticks():
        x = x0 + f * PLOT_W
        svg.line(x, y0 + PLOT_H, x, y0 + PLOT_H + 4, "#444")
        svg.text(x, y0 + PLOT_H + 16, lab, size=10, anchor="middle")
    svg.text(x0 + PLOT_W / 2, y0 + PLOT_H + 36, xa.label, size=11, anchor="middle")
    if ya is not None:
        for f, lab in ya.ticks():
            y = y0 + PLOT_H - f * PLOT_H
            svg.line(x0 - 4, y, x0, y, "#444")
            svg.text(x0 - 6, y + 3.5, lab, size=10, anchor="end")
        svg.text(ox + 14, y0 + PLOT_H / 2, ya.label, size=11, anchor="middle",
                 extra=f'transform="rotate(-90 {ox + 14} {y0 + PLOT_H / 2})"')
    return x0, y0


def cell_box(xa, ya, i, j, x0, y0):
    """Pixel box of grid cell (i, j)."""
    n, m = len(xa.grid), len(ya.grid)
    w, h = PLOT_W / n, PLOT_H / m
    return x0 + i * w, y0 + PLOT_H - (j + 1) * h, w, h


def fails(outcomes) -> bool:
    bad = sum(o in ("fell", "error", "off_rail") for o in outcomes)
    return bad * 2 > len(outcomes)


def settles(outcomes) -> bool:
    return sum(o == "settled" for o in outcomes) * 2 > len(outcomes)


def draw_boundaries(svg, xa, ya, cells, x0, y0):
    """Solid: failure boundary; dashed: settling boundary (majority of the runs in a cell)."""
    n, m = len(xa.grid), len(ya.grid)
    for i in range(n):
        for j in range(m):
            a = cells.get((i, j))
            if not a:
                continue
            for di, dj in ((1, 0), (0, 1)):
                b = cells.get((i + di, j + dj))
                if not b:
                    continue
                bx, by, w, h = cell_box(xa, ya, i, j, x0, y0)
                if di:
                    seg = (bx + w, by, bx + w, by + h)
                else:
                    seg = (bx, by, bx + w, by)
                if fails(a) != fails(b):
                    svg.line(*seg, stroke="#000", width=2.6)
                elif settles(a) != settles(b):
                    svg.line(*seg, stroke="#000", width=1.4, dash="4,3")


def mark_cases(svg, xa, ya, cases, x0, y0):
    placed = defaultdict(list)
    for c in cases:
        fx = xa.frac(c["coords"].get(xa.field))
        fy = ya.frac(c["coords"].get(ya.field)) if ya is not None else 0.5
        if fx is None or fy is None or not (-0.01 <= fx <= 1.01 and -0.01 <= fy <= 1.01):
            continue
        placed[(round(fx, 4), round(fy, 4))].append(c["id"])
    points = [(x0 + fx * PLOT_W, y0 + PLOT_H - fy * PLOT_H, ids) for (fx, fy), ids in sorted(placed.items())]
    # Every marker is an obstacle for every label (a label over another case's circle hides it),
    # and so is each label placed before.
    boxes = [(x - 7, y - 7, x + 7, y + 7) for x, y, _ in points]
    for x, y, _ in points:
        svg.add(f'<circle cx="{x:.2f}" cy="{y:.2f}" r="5.5" fill="#fff" stroke="#000" stroke-width="1.8"/>')
        svg.add(f'<circle cx="{x:.2f}" cy="{y:.2f}" r="1.6" fill="#000"/>')
    for x, y, ids in points:
        label = ", ".join(ids)
        w = 6.8 * len(label)
        candidates = [(8, -7, "start"), (-8, -7, "end"), (8, 16, "start"), (-8, 16, "end"),
                      (0, -10, "middle"), (0, 20, "middle"), (10, 4, "start"), (-10, 4, "end"),
                      (8, -20, "start"), (-8, -20, "end"), (8, 29, "start"), (-8, 29, "end")]
        choice = None
        fallback = None
        for dx, dy, anchor in candidates:
            bx0 = {"start": x + dx, "end": x + dx - w, "middle": x + dx - w / 2}[anchor]
            box = (bx0, y + dy - 11, bx0 + w, y + dy + 2)
            inside = box[0] >= x0 - 20 and box[2] <= x0 + PLOT_W + 20 and box[1] >= y0 - 14 and box[3] <= y0 + PLOT_H + 14
            clear = all(box[2] < b[0] or box[0] > b[2] or box[3] < b[1] or box[1] > b[3] for b in boxes)
            if inside and clear:
                choice = (dx, dy, anchor, box)
                break
            if inside and fallback is None:
                fallback = (dx, dy, anchor, box)
        dx, dy, anchor, box = choice or fallback or (8, -7, "start", (x + 8, y - 18, x + 8 + w, y - 5))
        boxes.append(box)
        svg.add(f'<text x="{x + dx:.2f}" y="{y + dy:.2f}" font-size="11" text-anchor="{anchor}" '
                f'stroke="#fff" stroke-width="3" paint-order="stroke" font-weight="bold">{E(label)}</text>')


def outcome_map(rows, xa: Axis, ya: Axis | None, controller, cases):
    """One controller's stability map."""
    svg = Svg(ML + PLOT_W + MR, MT + PLOT_H + MB)
    x0, y0 = frame(svg, xa, ya, controller)
    mine = [r for r in rows if r["controller"] == controller]
    if xa.categorical and (ya is None or ya.categorical):
        cells = defaultdict(list)
        for r in mine:
            i = xa.index(r[xa.field])
            j = ya.index(r[ya.field]) if ya is not None else 0.0
            if i is None or j is None:
                continue
            cells[(int(i), int(j))].append(r["outcome"])
        yg = ya if ya is not None else _OneCell()
        for (i, j), outs in cells.items():
            bx, by, w, h = cell_box(xa, yg, i, j, x0, y0)
            total = len(outs)
            yy = by
            for o in OUTCOMES:
                k = outs.count(o)
                if k:
                    hh = h * k / total
                    svg.rect(bx, yy, w + 0.3, hh + 0.3, OUTCOME_COLOR[o])
                    yy += hh
        draw_boundaries(svg, xa, yg, cells, x0, y0)
    else:
        # Random samples: dots, and the boundaries of the majority outcome in bins of the map.
        nb = max(4, min(16, round(math.sqrt(max(1, len(mine)) / 4))))
        bins = defaultdict(list)
        for r in mine:
            fx = xa.frac(r[xa.field])
            fy = ya.frac(r[ya.field]) if ya is not None else 0.5
            if fx is None or fy is None:
                continue
            svg.add(f'<circle cx="{x0 + fx * PLOT_W:.2f}" cy="{y0 + PLOT_H - fy * PLOT_H:.2f}" r="3" '
                    f'fill="{OUTCOME_COLOR.get(r["outcome"], "#000")}" fill-opacity="0.85"/>')
            bins[(min(nb - 1, max(0, int(fx * nb))), min(nb - 1, max(0, int(fy * nb))))].append(r["outcome"])
        if ya is not None:
            draw_boundaries(svg, _Bins(nb), _Bins(nb), bins, x0, y0)
    mark_cases(svg, xa, ya, cases, x0, y0)
    return svg.render()


class _OneCell:
    grid = [None]


class _Bins:
    """nb equal bins of a map axis, for the boundaries of randomly sampled maps."""

    def __init__(self, nb):
        self.grid = list(range(nb))


# The two kinds of cell a cost map cannot colour, each with its own pattern and key text: a cell
# where every run failed, and one whose runs stayed up but have no value of the metric (SMC's
# runs that stay up without settling have no settling time; they did not fail).
NO_VALUE = {
    "failed": ("hatch-failed", "#f3d6d6", "#c62828", "every run failed (fell, left the rail or an error)"),
    "no_value": ("hatch-novalue", "#eeeeee", "#9a9a9a", "stayed up, but no {metric} (e.g. never settled)"),
}


def hatch_defs() -> str:
    out = []
    for pid, bg, fg, _ in NO_VALUE.values():
        angle = 45 if pid == "hatch-failed" else -45
        out.append(f'<pattern id="{pid}" width="6" height="6" patternUnits="userSpaceOnUse" '
                   f'patternTransform="rotate({angle})"><rect width="6" height="6" fill="{bg}"/>'
                   f'<line x1="0" y1="0" x2="0" y2="6" stroke="{fg}" stroke-width="2"/></pattern>')
    return "<defs>" + "".join(out) + "</defs>"


def no_value_kind(runs, metric, log):
    """None if the runs give the metric a value to colour, else which kind of empty cell."""
    if all(not ok(r) for r in runs):
        return "failed"
    vals = [r.get(metric) for r in runs if ok(r) and _num(r.get(metric))]
    if not vals or (log and quantile(vals, 0.5) <= 0):
        return "no_value"
    return None


def cost_map(rows, xa, ya, controller, metric, lo, hi, log, used=None):
    """One controller's map of a metric; `used` (a set) collects the kinds of empty cell drawn."""
    used = set() if used is None else used
    svg = Svg(ML + PLOT_W + MR, MT + PLOT_H + MB)
    x0, y0 = frame(svg, xa, ya, controller)
    mine = [r for r in rows if r["controller"] == controller]

    def colour(v):
        if v is None:
            return None
        if log:
            f = (math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if hi > lo else 0.5
        else:
            f = (v - lo) / (hi - lo) if hi > lo else 0.5
        return scale_color(f)

    svg.add(hatch_defs())
    if xa.categorical and ya.categorical:
        cells = defaultdict(list)
        for r in mine:
            i, j = xa.index(r[xa.field]), ya.index(r[ya.field])
            if i is None or j is None:
                continue
            cells[(int(i), int(j))].append(r)
        for (i, j), rs in cells.items():
            bx, by, w, h = cell_box(xa, ya, i, j, x0, y0)
            kind = no_value_kind(rs, metric, log)
            if kind:
                used.add(kind)
                svg.rect(bx, by, w + 0.3, h + 0.3, f"url(#{NO_VALUE[kind][0]})")
            else:
                vals = [r.get(metric) for r in rs if ok(r) and _num(r.get(metric))]
                svg.rect(bx, by, w + 0.3, h + 0.3, colour(quantile(vals, 0.5)))
        draw_boundaries(svg, xa, ya, {k: [r["outcome"] for r in v] for k, v in cells.items()}, x0, y0)
    else:
        for r in mine:
            fx, fy = xa.frac(r[xa.field]), ya.frac(r[ya.field])
            if fx is None or fy is None:
                continue
            kind = no_value_kind([r], metric, log)
            if kind:
                used.add(kind)
                _, bg, fg, _ = NO_VALUE[kind]
                fill, stroke = bg, fg
            else:
                fill, stroke = colour(r[metric]), "none"
            svg.add(f'<circle cx="{x0 + fx * PLOT_W:.2f}" cy="{y0 + PLOT_H - fy * PLOT_H:.2f}" r="3" '
                    f'fill="{fill}" stroke="{stroke}"/>')
    return svg.render()


def colour_bar(lo, hi, log, label, metric_name, used=()):
    """The colour scale of a metric's maps, its caption on a line of its own (so that nothing is
    cut off at the right), and a key of the patterns the maps use for cells without a colour."""
    w = 330
    caption = f"{label}: median of the runs that did not fail" + (", log scale" if log else "")
    keys = [NO_VALUE[k] for k in ("failed", "no_value") if k in used]
    # DejaVu Sans at 11 px averages about 6 px per character: 7 leaves room, nothing is clipped
    width = max(30 + w + 40, 30 + 7 * len(caption), *(56 + 7 * len(k[3].format(metric=metric_name)) for k in keys))
    height = 62 + 20 * len(keys)
    svg = Svg(math.ceil(width), height)
    svg.add(hatch_defs())
    svg.text(30, 14, caption, size=11)
    n = 60
    for k in range(n):
        svg.rect(30 + k * w / n, 22, w / n + 0.5, 14, scale_color(k / (n - 1)))
    svg.rect(30, 22, w, 14, "none", "#444")
    if log and lo > 0 and hi > lo:
        mid = math.sqrt(lo * hi)
    else:
        mid = (lo + hi) / 2
    for x, v in ((30, lo), (30 + w / 2, mid), (30 + w, hi)):
        svg.text(x, 50, fmt(v), size=10, anchor="middle")
    for i, (pid, _, fg, text) in enumerate(keys):
        y = 60 + 20 * i
        svg.rect(30, y, 18, 14, f"url(#{pid})", fg)
        svg.text(56, y + 11, text.format(metric=metric_name), size=11)
    return svg.render()


def legend(outcomes_only=False):
    """The outcome colours, and (for the maps) the boundaries and the case markers."""
    items = [(OUTCOME_COLOR[o], OUTCOME_TEXT[o]) for o in OUTCOMES]
    svg = Svg(860, 24 if outcomes_only else 42)
    x = 4
    for col, text in items:
        svg.rect(x, 6, 14, 14, col)
        svg.text(x + 19, 17, text, size=11)
        x += 24 + 6.4 * len(text)
    if outcomes_only:
        return svg.render()
    svg.line(4, 32, 34, 32, "#000", 2.6)
    svg.text(40, 36, "failure boundary", size=11)
    svg.line(160, 32, 190, 32, "#000", 1.4, "4,3")
    svg.text(196, 36, "settling boundary", size=11)
    svg.add('<circle cx="330" cy="31" r="5.5" fill="#fff" stroke="#000" stroke-width="1.8"/>')
    svg.text(342, 36, "the paper's cases", size=11)
    return svg.render()


def fraction_bars(rows, axis: Axis, controllers):
    """Outcome fractions along one parameter, per controller (aggregated over the others)."""
    width = 330
    svg = Svg(ML + width + MR, 40 + 70 * len(controllers) + 40)
    svg.text(ML + width / 2, 16, axis.label, size=12, anchor="middle", extra='font-weight="bold"')
    if axis.categorical:
        bins = [(v, v) for v in axis.grid]
        labels = [tick(v * axis.factor) if not isinstance(v, str) else v for v in axis.grid]
        key = lambda r: axis.grid.index(r[axis.field]) if r[axis.field] in axis.grid else None  # noqa: E731
    else:
        nb = 12
        lo, hi = axis.lo, axis.hi
        edges = [lo + (hi - lo) * k / nb for k in range(nb + 1)]
        bins = list(zip(edges[:-1], edges[1:]))
        labels = [tick((a + b) / 2 * axis.factor) for a, b in bins]

        def key(r):
            v = r[axis.field]
            if v is None:
                return None
            return min(nb - 1, max(0, int((v - lo) / (hi - lo) * nb)))
    nb = len(bins)
    bw = width / nb
    for ci, c in enumerate(controllers):
        y0 = 30 + 70 * ci
        svg.text(ML - 6, y0 + 30, c, size=11, anchor="end")
        counts = [defaultdict(int) for _ in range(nb)]
        for r in rows:
            if r["controller"] != c:
                continue
            k = key(r)
            if k is not None:
                counts[k][r["outcome"]] += 1
        mine = [r for r in rows if r["controller"] == c]
        if mine and all(r[axis.field] is None for r in mine):
            svg.text(ML + width / 2, y0 + 32, f"not used by {c}", size=11, anchor="middle", extra='fill="#777"')
        for k in range(nb):
            total = sum(counts[k].values())
            if not total:
                continue
            yy = y0
            for o in OUTCOMES:
                n = counts[k][o]
                if n:
                    h = 56 * n / total
                    svg.rect(ML + k * bw, yy, bw - 1, h + 0.3, OUTCOME_COLOR[o])
                    yy += h
        svg.rect(ML, y0, width, 56, "none", "#444")
    step = max(1, math.ceil(nb / 8))
    for k in range(0, nb, step):
        svg.text(ML + (k + 0.5) * bw, 30 + 70 * len(controllers) + 4, labels[k], size=10, anchor="middle")
    return svg.render()


def histogram(rows, metric, label, controllers, factor=1.0):
    """Distribution of one metric per controller (values times `factor`: radians to degrees);
    x: the metric with its unit, y: the share of the controller's runs that did not fail."""
    vals = {c: [r[metric] * factor for r in rows if r["controller"] == c and ok(r) and r.get(metric) is not None]
            for c in controllers}
    allv = [v for vs in vals.values() for v in vs]
    if len(allv) < 2:
        return None
    lo, hi = min(allv), max(allv)
    log = lo > 0 and hi / lo > 100
    if hi == lo:
        hi = lo + (abs(lo) or 1.0)
    nb = 24
    tr = (lambda v: math.log(v)) if log else (lambda v: v)  # noqa: E731
    tlo, thi = tr(lo), tr(hi)
    x0, y0, h = ML, 28, 160
    svg = Svg(ML + PLOT_W + MR, y0 + h + 70)
    svg.text(ML + PLOT_W / 2, 16, label, size=12, anchor="middle", extra='font-weight="bold"')
    hists = {}
    for c, vs in vals.items():
        counts = [0] * nb
        for v in vs:
            k = min(nb - 1, int((tr(v) - tlo) / (thi - tlo) * nb)) if thi > tlo else 0
            counts[k] += 1
        hists[c] = [n / len(vs) if vs else 0 for n in counts]
    top = max((max(hh) for hh in hists.values() if hh), default=1) or 1
    svg.rect(x0, y0, PLOT_W, h, "none", "#444")
    # y: share of the runs, ticks at round percentages up to the tallest bin
    top_pct = 100 * top
    step = next(s for s in (1, 2, 5, 10, 20, 25, 50) if top_pct / s <= 5)
    v = 0
    while v <= top_pct + 1e-9:
        y = y0 + h - v / top_pct * h
        svg.line(x0 - 4, y, x0, y, "#444")
        svg.text(x0 - 6, y + 3.5, f"{v:g}", size=10, anchor="end")
        v += step
    svg.text(14, y0 + h / 2, "share of runs [%]", size=11, anchor="middle", extra=f'transform="rotate(-90 14 {y0 + h / 2})"')
    for ci, c in enumerate(controllers):
        col = CONTROLLER_COLORS[ci % len(CONTROLLER_COLORS)]
        pts = []
        for k, f in enumerate(hists[c]):
            xa, xb = x0 + k * PLOT_W / nb, x0 + (k + 1) * PLOT_W / nb
            y = y0 + h - f / top * h
            pts += [(xa, y), (xb, y)]
        path = f"M {x0:.2f} {y0 + h:.2f} " + " ".join(f"L {x:.2f} {y:.2f}" for x, y in pts) + f" L {x0 + PLOT_W:.2f} {y0 + h:.2f}"
        svg.add(f'<path d="{path}" fill="{col}" fill-opacity="0.12" stroke="{col}" stroke-width="1.6"/>')
        med = quantile(vals[c], 0.5)
        if med is not None:
            x = x0 + (tr(med) - tlo) / (thi - tlo) * PLOT_W if thi > tlo else x0
            svg.line(x, y0, x, y0 + h, col, 1.2, "3,2")
        svg.rect(x0 + 8 + ci * 110, y0 + h + 46, 12, 10, col)
        svg.text(x0 + 24 + ci * 110, y0 + h + 55, f"{c} (n={len(vals[c])})", size=10)
    for k in range(5):
        f = k / 4
        v = math.exp(tlo + f * (thi - tlo)) if log else tlo + f * (thi - tlo)
        x = x0 + f * PLOT_W
        svg.line(x, y0 + h, x, y0 + h + 4, "#444")
        svg.text(x, y0 + h + 15, fmt(v), size=10, anchor=("start", "middle", "middle", "middle", "end")[k])
    svg.text(x0 + PLOT_W / 2, y0 + h + 32, label + (", log scale" if log else ""), size=11, anchor="middle")
    return svg.render()


def margins(rows, axes: list[Axis], nominal: dict, controllers):
    """Along each numeric grid axis through the nominal point: the interval where the controller
    stays up / settles, and the first failure on either side."""
    out = []
    snapped = {}
    for a in axes:
        if not a.categorical:
            return []
        nv = nominal.get(a.field)
        if a.kind == "item" or isinstance(a.grid[0], str):
            snapped[a.field] = nv if nv in a.grid else a.grid[0]
        else:
            snapped[a.field] = min(a.grid, key=lambda g: abs(g - nv)) if nv is not None else a.grid[0]
    for a in axes:
        if a.kind == "item" or isinstance(a.grid[0], str):
            continue
        for c in controllers:
            line = {}
            for r in rows:
                if r["controller"] != c:
                    continue
                # None: a parameter of another law, which this controller's runs do not set
                if r[a.field] is None:
                    continue
                if all(r[b.field] is None or r[b.field] == snapped[b.field] for b in axes if b is not a):
                    line.setdefault(r[a.field], []).append(r["outcome"])
            vals = sorted(line)
            if not vals:
                continue
            k0 = vals.index(snapped[a.field]) if snapped[a.field] in vals else 0

            def interval(ok):
                if not ok(line[vals[k0]]):
                    return None, None, None
                lo = k0
                while lo - 1 >= 0 and ok(line[vals[lo - 1]]):
                    lo -= 1
                hi = k0
                while hi + 1 < len(vals) and ok(line[vals[hi + 1]]):
                    hi += 1
                below = vals[lo - 1] if lo > 0 else None
                above = vals[hi + 1] if hi + 1 < len(vals) else None
                return (vals[lo], vals[hi]), below, above

            up = interval(lambda o: not fails(o))
            st = interval(settles)
            out.append({"axis": a, "controller": c, "nominal": snapped[a.field], "tested": (vals[0], vals[-1]),
                        "up": up, "settled": st})
    others = {b.field: snapped[b.field] for b in axes}
    return out, others


def boundary_table(rows, xa: Axis, ya: Axis, controllers):
    """For each value of the map's first axis: the largest value of the second axis up to which
    the controller stays up (scanning from the lowest), per controller."""
    if not (xa.categorical and ya.categorical) or isinstance(ya.grid[0], str):
        return None
    table = []
    for xv in xa.grid:
        row = [xv]
        for c in controllers:
            cells = defaultdict(list)
            for r in rows:
                if r["controller"] == c and r[xa.field] == xv:
                    cells[r[ya.field]].append(r["outcome"])
            last_up = None
            first_fail = None
            for yv in ya.grid:
                if yv not in cells:
                    continue
                if fails(cells[yv]):
                    first_fail = yv
                    break
                last_up = yv
            row.append((last_up, first_fail))
        table.append(row)
    return table


def ok(r) -> bool:
    """The run did not fail: settled, or stayed up (and on the rail) without settling."""
    return r.get("outcome") in ("settled", "up")


def _num(x):
    return x is not None and not isinstance(x, (str, bool))


def build(m: dict, rows: list[dict]) -> str:
    controllers = m["controllers"]
    axes_meta = m["axes"]
    axes = [Axis(a, [r.get(a["field"]) for r in rows]) for a in axes_meta]
    by_field = {a.field: a for a in axes}
    cases = m.get("paper_cases", [])
    nominal = next((c["coords"] for c in cases if c["id"] == "nominal"), {})
    if m.get("map"):
        map_axes = [by_field[m["map"][0]], by_field[m["map"][1]]]
    else:
        map_axes = axes[:2]
    total = m["runs"]
    complete = len(rows) == total
    th = m["thresholds"]

    h = []
    h.append("<!DOCTYPE html><html><head><meta charset='utf-8'>")
    h.append(f"<title>Sweep {E(m['name'])}</title><style>"
             "body{font-family:sans-serif;max-width:1400px;margin:24px auto;padding:0 16px;color:#222}"
             "table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:3px 8px;"
             "text-align:right;font-size:13px}td{white-space:nowrap}th{background:#f2f2f2}td.l,th.l{text-align:left}"
             ".row{display:flex;flex-wrap:wrap;gap:10px;align-items:flex-start}.note{color:#555;font-size:13px}"
             "h2{margin-top:34px;border-bottom:1px solid #ddd}code{background:#f4f4f4;padding:0 3px}</style></head><body>")
    h.append(f"<h1>Robustness sweep: {E(m['name'])}</h1>")
    h.append(f"<p>{E(m['summary'])}.</p>")
    if not complete:
        h.append(f"<p><b>Partial results: {len(rows)} of {total} runs.</b> Continue with "
                 f"<code>ipc sweep SPEC --out DIR --resume</code>.</p>")
    fixed = ", ".join(f"{f['field']} = {tick(f['value']) if _num(f['value']) else f['value']}"
                      + (f" {f['unit']}" if f.get("unit") else "") for f in m["fixed"])
    h.append(f"<p class='note'>Held for every run: {E(fixed) or 'nothing'}. Every run is a closed-loop "
             f"co-simulation of IPC_Plant.fmu and IPC_Controller.fmu ({tick(m['stop_time'])} s in steps of {tick(m['step'])} s). "
             f"<b>Settled</b>: |θ| &lt; {fmt(th['settled_theta'] * DEG)}° and |x| &lt; {th['settled_x']} m from some time on "
             f"to the end, for at least the last {tick(th['late_window'])} s. <b>Fell</b>: |θ| reached 90° at some point. "
             + (f"<b>Off the rail</b>: |x| exceeded {th['x_limit']} m. " if th.get("x_limit") else "")
             + "Parameters the sweep does not set keep the FMUs' start values; the controller keeps its design "
               "model (2.1 kg, 0.65 kg, 0.3729 m) unless the SPEC says otherwise.</p>")

    # Outcome table
    h.append("<h2>Outcomes</h2><table><tr><th class='l'>controller</th><th>runs</th>")
    for o in OUTCOMES:
        h.append(f"<th>{E(OUTCOME_TEXT[o])}</th>")
    h.append("<th>settling time median / p90 [s]</th><th>peak |F| median / p90 [N]</th>"
             "<th>chatter median / p90 [N]</th></tr><tr><td class='l' colspan='8'></td><td colspan='3' class='l'>"
             "over the runs that did not fail</td></tr>")
    for c in controllers:
        rs = [r for r in rows if r["controller"] == c]
        n = len(rs)
        h.append(f"<tr><td class='l'>{E(c)}</td><td>{n}</td>")
        for o in OUTCOMES:
            k = sum(r["outcome"] == o for r in rs)
            h.append(f"<td>{k} ({100 * k / n:.1f}%)</td>" if n else "<td>–</td>")
        for metric in ("settling_time", "peak_force", "chatter"):
            vals = [r[metric] for r in rs if ok(r) and _num(r.get(metric))]
            h.append(f"<td>{fmt(quantile(vals, 0.5))} / {fmt(quantile(vals, 0.9))}</td>")
        h.append("</tr>")
    h.append("</table>")

    # Stability maps
    if map_axes:
        xa = map_axes[0]
        ya = map_axes[1] if len(map_axes) > 1 else None
        h.append("<h2>Stability maps</h2>")
        others = [a.field for a in axes if a not in map_axes]
        note = ""
        if others:
            note = (f" The other varied parameters ({', '.join(others)}) are aggregated: a cell shows the share "
                    "of its runs in each outcome, and the boundaries follow the majority.")
        sampled = "" if xa.categorical else (" Random samples: the boundaries separate bins of the map "
                                             "by the outcome of the majority of their runs.")
        h.append(f"<p class='note'>Each cell (or dot) is a run; colour: its outcome.{E(note)}{E(sampled)} "
                 "Circles: the paper's four simulation cases.</p>")
        h.append(f"<div>{legend()}</div><div class='row'>")
        for c in controllers:
            h.append(f"<div>{outcome_map(rows, xa, ya, c, cases)}</div>")
        h.append("</div>")
        notes = []
        for c in cases:
            extra = "; ".join(c.get("differs", []))
            coords = ", ".join(f"{k} = {by_field[k].show(v) if k in by_field else fmt(v)}" for k, v in c["coords"].items())
            notes.append(f"<li><b>{E(c['id'])}</b> ({E(c['title'])}): {E(coords)}"
                         + (f". Differs from the sweep off the map: {E(extra)}" if extra else "") + "</li>")
        h.append("<p class='note'>The paper's cases on these axes:</p><ul class='note'>" + "".join(notes) + "</ul>")

        if ya is not None:
            bt = boundary_table(rows, xa, ya, controllers)
            if bt:
                h.append("<h3>Failure boundary</h3><p class='note'>For each value of "
                         f"{E(xa.label)}: the largest {E(ya.label)} up to which the controller keeps the pendulum "
                         "up (scanning from the lowest value), and the first value at which it fails.</p>")
                h.append(f"<table><tr><th>{E(xa.label)}</th>")
                for c in controllers:
                    h.append(f"<th>{E(c)}: stays up to</th><th>{E(c)}: fails at</th>")
                h.append("</tr>")
                for row in bt:
                    h.append(f"<tr><td>{E(xa.show(row[0]))}</td>")
                    for last_up, first_fail in row[1:]:
                        h.append(f"<td>{ya.show(last_up) if last_up is not None else 'none: fails at the lowest'}</td>"
                                 f"<td>{ya.show(first_fail) if first_fail is not None else 'none tested'}</td>")
                    h.append("</tr>")
                h.append("</table>")

            # Cost maps
            h.append("<h2>Cost maps</h2><p class='note'>Median over the runs of a cell that did not fail (settled, or "
                     "stayed up on the rail). Red hatching: every run of the cell failed; grey hatching: its runs stayed "
                     "up but have no value of the metric (a run that never settles has no settling time). One colour "
                     "scale for all controllers of a metric.</p>")
            for metric, label in COST_METRICS:
                if metric not in m["metrics"]:
                    continue
                vals = [r[metric] for r in rows if ok(r) and _num(r.get(metric))]
                if not vals:
                    continue
                lo, hi = min(vals), max(vals)
                log = lo > 0 and hi / lo > 50
                h.append(f"<h3>{E(label)}</h3><div class='row'>")
                used = set()
                for c in controllers:
                    h.append(f"<div>{cost_map(rows, xa, ya, c, metric, lo, hi, log, used)}</div>")
                metric_name = label.split(" [")[0]
                h.append(f"</div><div>{colour_bar(lo, hi, log, label, metric_name, used)}</div>")

    # Margins
    if axes:
        mg = margins(rows, axes, nominal, controllers)
        if mg and mg[0]:
            entries, through = mg
            h.append("<h2>Margins through the nominal point</h2>")
            h.append("<p class='note'>One parameter at a time, the others at the grid values nearest the paper's "
                     f"nominal case ({E(', '.join(f'{k} = {by_field[k].show(v)}' for k, v in through.items()))}). "
                     "The ranges are the contiguous ones around the nominal value; "
                     "the first failing values on either side follow (failing: fell, left the rail or an error).</p>")
            h.append("<table><tr><th class='l'>parameter</th><th class='l'>controller</th><th>tested</th>"
                     "<th>stays up on the rail for</th><th>fails below / above</th><th>settles for</th>"
                     "<th>stops settling below / above</th></tr>")
            for e in entries:
                a = e["axis"]

                def rng_text(iv):
                    r, below, above = iv
                    if r is None:
                        return "not at the nominal value", "–"
                    return (f"{a.show(r[0])} … {a.show(r[1])}",
                            f"{a.show(below) if below is not None else '–'} / {a.show(above) if above is not None else '–'}")
                up_r, up_b = rng_text(e["up"])
                st_r, st_b = rng_text(e["settled"])
                h.append(f"<tr><td class='l'>{E(e['axis'].label)}</td><td class='l'>{E(e['controller'])}</td>"
                         f"<td>{a.show(e['tested'][0])} … {a.show(e['tested'][1])}</td><td>{up_r}</td><td>{up_b}</td>"
                         f"<td>{st_r}</td><td>{st_b}</td></tr>")
            h.append("</table>")

        h.append("<h2>Outcomes along each parameter</h2><p class='note'>Share of the runs in each outcome, "
                 "over all values of the other parameters.</p>"
                 f"<div>{legend(outcomes_only=True)}</div><div class='row'>")
        for a in axes:
            h.append(f"<div>{fraction_bars(rows, a, controllers)}</div>")
        h.append("</div>")

    # Distributions
    h.append("<h2>Metric distributions</h2><p class='note'>Share of the runs that did not fail (settled, or "
             "stayed up on the rail), per controller; dashed: the median.</p>"
             "<div class='row'>")
    for metric, label, factor in DIST_METRICS:
        if metric in m["metrics"]:
            svg = histogram(rows, metric, label, controllers, factor)
            if svg:
                h.append(f"<div>{svg}</div>")
    h.append("</div>")

    errors = [r for r in rows if r["outcome"] == "error"]
    if errors:
        h.append(f"<h2>Runs with errors ({len(errors)})</h2><table><tr><th>run</th><th class='l'>controller</th>"
                 "<th class='l'>message</th></tr>")
        for r in errors[:30]:
            h.append(f"<tr><td>{r['run_id']}</td><td class='l'>{E(r['controller'])}</td>"
                     f"<td class='l'>{E(str(r.get('error')))}</td></tr>")
        h.append("</table>")
    h.append(f"<p class='note'>Results: {E(m['format'])} file in this directory; runs: runs.jsonl; "
             f"SPEC: spec.toml; {len(rows)} of {total} runs.</p></body></html>")
    return "".join(h)


def write_report(directory: str) -> str:
    directory = os.path.abspath(directory)
    with open(os.path.join(directory, "sweep.json")) as f:
        m = json.load(f)
    store = open_store(directory, m["format"], m["columns"], m.get("item_columns", []))
    rows = store.read_all()
    rows.sort(key=lambda r: r["run_id"])
    text = build(m, rows)
    path = os.path.join(directory, "report.html")
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)
    return path
