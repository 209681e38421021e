"""The library of rocks rendered: the sandstone's porosity from the blue pixels of a
plane-polarized render against the porosity asked (and the pores' ground truth), and the
isotropic and opaque grains of the presets dark between crossed polars at every stage
angle (the ground truth picks their pixels)."""

from __future__ import annotations

import numpy as np
import pytest

from thinsection import Scene, render
from thinsection.rocks import PRESETS, grains


def preset_scene(name: str, size: int = 256, fov: float | None = None, **changes) -> Scene:
    p = PRESETS[name]
    doc = p.scene_document()
    doc["film"].update(width=size, height=size)
    if fov is not None:
        doc["film"]["field_of_view_um"] = fov
    doc["render"] = {"method": "analytic", "supersample": 1}
    doc["wavelengths"] = {"samples": 31}
    return Scene(doc).replace(**changes) if changes else Scene(doc)


def test_sandstone_porosity_from_blue_pixels_is_the_asked_porosity():
    """Plane light: a pixel is a pore when its sRGB is blue (b − r > 0.2: the dye absorbs
    red; quartz is colourless). The fraction of blue pixels equals the pores' share of the
    film's grain ids exactly (one ray per pixel), and the asked porosity ± 1 % over a field
    of 4 × the preset's (about 1700 pores)."""
    asked = PRESETS["sandstone"].rock["minerals"]["blue_epoxy"]
    scene = preset_scene("sandstone", size=384, fov=7000.0, analyzer_deg=False)
    rgb = render(scene, progress=False).srgb.astype(float) / 255.0
    blue = (rgb[..., 2] - rgb[..., 0]) > 0.2
    g = grains(scene)
    pore_ids = [row["id"] for row in g.table if row["mineral"] == "blue_epoxy"]
    truth = np.isin(g.ids, pore_ids)
    assert (blue == truth).mean() == 1.0, f"{(blue != truth).sum()} pixels misread"
    porosity = blue.mean()
    print(f"sandstone: porosity from blue pixels {porosity:.4f}, asked {asked}")
    assert abs(porosity - asked) <= 0.01, (porosity, asked)


@pytest.mark.parametrize(
    "name, minerals",
    [
        ("peridotite", ["spinel"]),
        ("andesite", ["glass_andesitic", "magnetite"]),
        ("rhyolite", ["glass_rhyolitic"]),
        ("schist", ["almandine", "ilmenite"]),
        ("gabbro", ["ilmenite"]),
        ("serpentinite", ["magnetite"]),
        ("sandstone", ["blue_epoxy"]),
    ],
)
def test_isotropic_and_opaque_grains_are_dark_between_crossed_polars_at_every_stage_angle(name, minerals):
    """Between crossed polars, at stage 0°, 30°, 60° and 90°, every pixel of an isotropic
    (garnet, spinel, glass, epoxy) or opaque (magnetite, ilmenite) grain has luminance
    Y < 1e-6 of the illuminant's (they neither split nor pass light; a birefringent grain
    of the same rock is bright somewhere)."""
    base = preset_scene(name, size=128)
    for stage in (0.0, 30.0, 60.0, 90.0):
        scene = base.replace(stage_deg=stage)
        y = render(scene, progress=False).xyz[..., 1]
        g = grains(scene)
        for m in minerals:
            ids = [row["id"] for row in g.table if row["mineral"] == m]
            mask = np.isin(g.ids, ids)
            assert mask.sum() > 0, f"{name}: no {m} in the field"
            assert y[mask].max() < 1e-6, f"{name}, stage {stage}: {m} max Y {y[mask].max():.2e}"
        assert y.max() > 0.01, f"{name}: nothing bright at stage {stage}"
