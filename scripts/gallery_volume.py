"""Renders the README's volume row: grains as volumes (rock.geometry = "volume") in plane-
polarized light: (a) the granite of examples/granite-relief.toml as the prism mosaic and as
volumes (relief), (b) a Becke-line pair (examples/becke-line-olivine.toml, olivine in
balsam, the focus lowered and raised 5 µm), (c) calcite twinkling
(examples/calcite-twinkling.toml at stage 0° and 90°), into docs/gallery/volume.png (with
docs/gallery/volume.json: the settings and timings).

    python scripts/gallery_volume.py [--size 192]

Each panel is its example's scene with only the film size and the named keys changed; the
prism panel is the granite's file with rock.geometry = "prisms" and the volume keys
(roughness, focus, illumination aperture) taken out.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

from thinsection import Scene, render
from thinsection.figures import contact_sheet, draw_scale_bar
from thinsection.files import write_json, write_png

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"


def prisms_of(path: Path) -> Scene:
    """The example's rock as the prism mosaic: its volume-only keys removed."""
    text = path.read_text(encoding="utf-8")
    text = text.replace('geometry = "volume"', 'geometry = "prisms"')
    text = re.sub(r"(?m)^(roughness_um|roughness_length_um|focus_um|illumination_na) = .*\n", "", text)
    return Scene.from_toml(text)


def panels() -> list[tuple[str, str, Scene, dict, float]]:
    """(label, example, scene, changes, scale bar µm) per panel."""
    granite = Scene.load(EX / "granite-relief.toml")
    becke = Scene.load(EX / "becke-line-olivine.toml")
    calcite = Scene.load(EX / "calcite-twinkling.toml")
    return [
        ("granite, prisms", "granite-relief.toml (prisms)", prisms_of(EX / "granite-relief.toml"), {}, 100.0),
        ("granite, volumes", "granite-relief.toml", granite, {}, 100.0),
        ("olivine, focus −5 µm", "becke-line-olivine.toml", becke, {"microscope": {"focus_um": -5.0}}, 50.0),
        ("olivine, focus +5 µm", "becke-line-olivine.toml", becke, {"microscope": {"focus_um": 5.0}}, 50.0),
        ("calcite, stage 0°", "calcite-twinkling.toml", calcite, {"stage_deg": 0.0}, 50.0),
        ("calcite, stage 90°", "calcite-twinkling.toml", calcite, {"stage_deg": 90.0}, 50.0),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=192, help="film width and height, px (default 192)")
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "gallery" / "volume.png"))
    args = ap.parse_args()
    images, labels, report = [], [], []
    start = time.perf_counter()
    for label, example, scene, changes, bar in panels():
        s = scene.replace(width=args.size, height=args.size, **changes)
        image = render(s, progress=False)
        images.append(draw_scale_bar(image.srgb, bar, float(s["film"]["field_of_view_um"])))
        labels.append(label)
        m = image.metadata
        report.append(
            {
                "view": label,
                "example": f"examples/{example}",
                "changes": changes,
                "geometry": s["rock"].get("geometry", "prisms"),
                "method": m["method"],
                "rays_per_pixel": s["render"]["rays_per_pixel"],
                "wall_time_s": m["wall_time_s"],
                "threads": m["threads"],
            }
        )
        print(f"{label}: {m['wall_time_s']:.2f} s")
    total = time.perf_counter() - start
    sheet = contact_sheet(images, labels, title="volumes, plane light", max_thumb=args.size, max_columns=2)
    out = Path(args.output)
    write_png(
        out,
        sheet,
        {
            "title": "grains as volumes",
            "description": "relief, the Becke line, calcite twinkling (plane-polarized light)",
        },
    )
    write_json(out.with_suffix(".json"), {"size_px": args.size, "total_s": round(total, 2), "views": report})
    print(f"wrote {out} and {out.with_suffix('.json').name} in {total:.1f} s")


if __name__ == "__main__":
    main()
