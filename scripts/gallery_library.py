"""Renders the library of rocks: every preset of the registry (``thinsection.rocks.PRESETS``)
between crossed polars and in plane-polarized light, side by side with a scale bar, into
docs/gallery/rocks/NAME.png, and the page docs/gallery.md with each image beside the
preset's description and source (from the registry, not written here), and
docs/gallery/rocks/report.json (sizes, timings).

    python scripts/gallery_library.py [--size 256] [--only NAME ...]

Each rock is its preset's (its map pixel keeps the tessellation at any film size), over its
field of view; only the film size and the analyzer change. The analytic estimator (one
ray per pixel, 31 wavelengths) keeps the whole gallery to tens of seconds.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from thinsection import Scene, render
from thinsection.figures import contact_sheet, draw_scale_bar
from thinsection.files import write_json, write_png
from thinsection.rocks import PRESETS

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "gallery" / "rocks"
PAGE = ROOT / "docs" / "gallery.md"

STAGE_DEG = 30.0
"""The stage angle of both views: off the polars, so that foliated and textured rocks (micas
and c axes along E-W, which extinguish at 0°) show their colours."""
VIEWS = [
    ("crossed polars", {"stage_deg": STAGE_DEG}),
    ("plane-polarized light", {"stage_deg": STAGE_DEG, "analyzer_deg": False}),
]


def scene_of(name: str, size: int) -> Scene:
    """The preset's scene at ``size``² over its field of view (analytic, 31 wavelengths)."""
    doc = PRESETS[name].scene_document()
    doc["film"].update(width=size, height=size)
    doc["render"] = {"method": "analytic", "supersample": 1}
    doc["wavelengths"] = {"samples": 31}
    return Scene(doc)


def scale_bar_um(fov: float) -> float:
    """A round bar of about a fifth of the field."""
    for bar in (2000.0, 1000.0, 500.0, 200.0, 100.0):
        if bar <= 0.3 * fov:
            return bar
    return 50.0


def render_preset(name: str, size: int) -> dict:
    base = scene_of(name, size)
    fov = PRESETS[name].field_of_view_um
    bar = scale_bar_um(fov)
    images, labels, views = [], [], []
    t0 = time.perf_counter()
    for label, changes in VIEWS:
        image = render(base.replace(**changes), progress=False)
        images.append(draw_scale_bar(image.srgb, bar, fov))
        labels.append(label)
        views.append(
            {"view": label, "wall_time_s": image.metadata["wall_time_s"], "threads": image.metadata["threads"]}
        )
    wall = time.perf_counter() - t0
    sheet = contact_sheet(images, labels, title=name, max_thumb=size)
    out = OUT / f"{name}.png"
    write_png(
        out, sheet, {"title": PRESETS[name].title, "description": PRESETS[name].description, "scene": base.to_toml()}
    )
    print(f"{name}: {wall:.2f} s")
    return {"name": name, "size_px": size, "scale_bar_um": bar, "wall_time_s": round(wall, 3), "views": views}


def page(names: list[str], bars: dict[str, float], total_s: float | None) -> str:
    lines = [
        "# Gallery: the library of rocks",
        "",
        'Every rock preset of the registry (`thinsection rocks`, `rock.preset = "NAME"`;',
        "[rocks.md](rocks.md#the-library-of-rocks)), rendered by `scripts/gallery_library.py`:",
        f"crossed polars (left) and plane-polarized light (right), stage at {STAGE_DEG:g}°, 256² pixels over the",
        "preset's field of view, the analytic estimator at 31 wavelengths. Each description and",
        "source is the registry's own: what a petrographer sees in the rock and what this model",
        "leaves out. The presets use none of the grain-internal features (undulose extinction,",
        "subgrains, zoning, perthite, sericite: [rocks.md](rocks.md), which a scene adds to any",
        "preset), so every grain here is a clean, unstrained, homogeneous crystal with straight",
        "boundaries; cleavage traces and inclusions are not modelled.",
        "",
    ]
    if total_s is not None:
        lines += [
            f"Rendering the whole gallery (generation included) took {total_s:.0f} s on the 2 shared cores of the",
            "development machine (per preset: `gallery/rocks/report.json`).",
            "",
        ]
    for n in names:
        p = PRESETS[n]
        lines += [
            f"## {n}",
            "",
            f"![{n}: crossed polars and plane light](gallery/rocks/{n}.png)",
            "",
            f"**{p.title}** (field {p.field_of_view_um:g} µm, scale bar {bars[n]:g} µm)",
            "",
            p.description,
            "",
            f"*Source:* {p.source}",
            "",
        ]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=256, help="film width and height, px (default 256)")
    ap.add_argument("--only", nargs="*", help="render only these presets (the page still lists all)")
    args = ap.parse_args()
    names = list(PRESETS)
    todo = args.only or names
    unknown = [n for n in todo if n not in PRESETS]
    if unknown:
        raise SystemExit(f"--only: unknown presets {', '.join(unknown)} (known: {', '.join(names)})")
    OUT.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    report = [render_preset(n, args.size) for n in todo]
    total = time.perf_counter() - t0
    bars = {n: scale_bar_um(PRESETS[n].field_of_view_um) for n in names}
    PAGE.write_text(page(names, bars, None if args.only else total), encoding="utf-8")
    if not args.only:
        write_json(OUT / "report.json", {"size_px": args.size, "total_wall_time_s": round(total, 2), "presets": report})
    print(f"wrote {len(report)} images to {OUT.relative_to(ROOT)} and {PAGE.relative_to(ROOT)} in {total:.1f} s")


if __name__ == "__main__":
    main()
