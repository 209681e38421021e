"""Renders the README's camera row: examples/granite.toml between crossed polars through
the ideal film and through two cameras of :mod:`thinsection.sensors` (the D5100's Bayer
colour CMOS with JPEG and vignetting, the CIS115's scientific monochrome CMOS), side by
side with scale bars, into docs/gallery/camera.png (with docs/gallery/camera.json: the
settings, what each camera recorded and the timings).

    python scripts/gallery_camera.py [--size 384]

The rock is rendered once (its spectral image) and recorded by each camera
(:func:`thinsection.camera.develop`): the three panels see the same light.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from thinsection import Scene, render
from thinsection.camera import develop, with_camera
from thinsection.figures import contact_sheet, draw_scale_bar
from thinsection.files import write_json, write_png

ROOT = Path(__file__).resolve().parents[1]

CAMERAS = [
    ("ideal film (CIE 1931 observer)", {"sensor": "cie", "white_balance": "blank"}),
    (
        "Nikon D5100 (Bayer), JPEG 85",
        {"sensor": "d5100", "white_balance": "blank", "photons_per_ms": 300, "jpeg_quality": 85, "vignetting": 0.7},
    ),
    ("Teledyne e2v CIS115 (monochrome)", {"sensor": "cis115", "white_balance": "blank", "photons_per_ms": 300}),
]
SCALE_BAR_UM = 500.0
CAMERA_KEYS = ("exposure_ms", "saturated_fraction", "white_balance_gains", "um_per_pixel")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=384, help="film width and height, px (default 384)")
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "gallery" / "camera.png"))
    args = ap.parse_args()
    base = Scene.load(ROOT / "examples" / "granite.toml").replace(width=args.size, height=args.size)
    fov = float(base["film"]["field_of_view_um"])
    image = render(base, progress=False)
    print(f"render: {image.metadata['wall_time_s']:.2f} s")
    images, labels, report = [], [], []
    for label, keys in CAMERAS:
        scene = with_camera(base, **keys)
        t0 = time.perf_counter()
        frame = develop(image, scene)
        seconds = time.perf_counter() - t0
        images.append(draw_scale_bar(frame.rgb, SCALE_BAR_UM, fov))
        labels.append(label)
        cam = frame.metadata["camera"]
        report.append(
            {
                "view": label,
                "camera": keys,
                **{k: cam[k] for k in CAMERA_KEYS if k in cam},
                "develop_s": round(seconds, 4),
            }
        )
        print(f"{label}: develop {seconds:.2f} s")
    sheet = contact_sheet(images, labels, title=f"{base.title}: crossed polars", max_thumb=args.size)
    out = Path(args.output)
    write_png(
        out,
        sheet,
        {
            "title": base.title,
            "description": "granite between crossed polars: the ideal film, a Nikon D5100 and a CIS115",
            "scene": base.to_toml(),
        },
    )
    write_json(
        out.with_suffix(".json"),
        {
            "example": "examples/granite.toml",
            "size_px": args.size,
            "scale_bar_um": SCALE_BAR_UM,
            "render": {
                "method": image.metadata["method"],
                "wall_time_s": image.metadata["wall_time_s"],
                "threads": image.metadata["threads"],
            },
            "views": report,
        },
    )
    print(f"wrote {out} and {out.with_suffix('.json').name}")


if __name__ == "__main__":
    main()
