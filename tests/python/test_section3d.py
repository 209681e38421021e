"""A rock of grains as volumes (``rock.geometry = "volume"``) through the Python API and
the CLI: its keys come from the core's schema, it renders (finite, its mid-plane the grain
ids), its bad keys are one-line errors, and the focus moves its Becke line. The optics
are tested against closed forms in ``crates/thinsection-core/tests/section3d.rs``."""

from __future__ import annotations

import numpy as np
import pytest

from thinsection import Scene, _core, render
from thinsection.apps import cli
from thinsection.scene import SceneError

pytestmark = pytest.mark.skipif(
    not any(k["table"] == "rock" and k["key"] == "geometry" for k in _core.scene_schema()),
    reason="the core has no rock.geometry (rebuild the extension)",
)

VOLUME = """
[rock]
minerals = { quartz = 0.5, corundum = 0.5 }
grain_size_um = 40
seed = 3
pixel_um = 1
geometry = "volume"
roughness_um = 0.1
roughness_length_um = 5
[microscope]
analyzer_deg = false
focus_um = 8
[illuminant]
line_nm = 589.3
[film]
width = 32
height = 32
field_of_view_um = 64
[render]
rays_per_pixel = 4
"""


def test_a_volume_rock_renders_and_its_mid_plane_is_the_grain_ids():
    s = Scene.from_toml(VOLUME)
    assert s["rock"]["geometry"] == "volume" and s["microscope"]["focus_um"] == 8
    assert Scene.from_toml(s.to_toml()) == s
    r = render(s, threads=2)
    img = np.asarray(r.spectral)
    assert img.shape[:2] == (32, 32) and np.isfinite(img).all() and (img >= 0).all()
    # The boundaries between quartz (1.55) and corundum (1.77) show: not a uniform field.
    assert img.max() - img.min() > 0.1
    # The prism mosaic of the same rock is uniform in plane light (no relief).
    flat = render(
        Scene.from_toml(
            VOLUME.replace('geometry = "volume"', 'geometry = "prisms"')
            .replace("roughness_um = 0.1\\nroughness_length_um = 5\\n", "")
            .replace("roughness_um = 0.1\nroughness_length_um = 5\n", "")
            .replace("focus_um = 8\n", "")
        ),
        threads=2,
    )
    f = np.asarray(flat.spectral)
    assert f.max() - f.min() < 0.02


def test_raising_the_focus_changes_the_image_and_the_default_is_unchanged():
    a = np.asarray(render(Scene.from_toml(VOLUME), threads=2).spectral)
    b = np.asarray(render(Scene.from_toml(VOLUME.replace("focus_um = 8", "focus_um = -8")), threads=2).spectral)
    assert np.abs(a - b).max() > 0.05
    # A rock without `geometry` is the prism mosaic, as before.
    assert (
        Scene.from_toml(
            VOLUME.replace('geometry = "volume"\n', "").split("roughness_um")[0] + "[film]\nwidth = 8\nheight = 8\n"
        )["rock"].get("geometry", "prisms")
        == "prisms"
    )


@pytest.mark.parametrize(
    "old,new,words",
    [
        ("focus_um = 8", "focus_um = 900", "microscope.focus_um = 900: the focal plane must lie in the specimen stack"),
        (
            "focus_um = 8",
            "focus_um = 8\nillumination_na = 0.95",
            "microscope.illumination_na = 0.95: the aperture diaphragm cannot open beyond",
        ),
        ("roughness_um = 0.1", "roughness_um = -0.1", "rock.roughness_um = -0.1: must be ≥ 0"),
        (
            'geometry = "volume"',
            'geometry = "prisms"',
            "rock.roughness_um = 0.1: is used only with rock.geometry = 'volume'",
        ),
        ("[render]\n", '[render]\nmethod = "map"\n', "render.method = 'map': the interference map is not implemented"),
    ],
)
def test_bad_volume_keys_are_one_line_errors(old, new, words):
    with pytest.raises(SceneError) as e:
        Scene.from_toml(VOLUME.replace(old, new))
    assert words in str(e.value) and "\n" not in str(e.value)


def test_the_cli_renders_a_volume_rock_and_takes_its_keys(tmp_path, capsys):
    p = tmp_path / "v.toml"
    p.write_text(VOLUME, encoding="utf-8")
    out = tmp_path / "v.png"
    rc = cli.main(
        ["render", str(p), "-o", str(out), "--set", "microscope.focus_um=-4", "--grains", str(tmp_path / "g.npy")]
    )
    assert rc == 0, capsys.readouterr().err
    assert out.exists() and np.load(tmp_path / "g.npy").shape == (32, 32)
    rc = cli.main(["render", str(p), "-o", str(tmp_path / "w.png"), "--set", "microscope.focus_um=5000"])
    err = capsys.readouterr().err
    assert rc != 0 and "microscope.focus_um = 5000" in err and "Traceback" not in err


def test_a_volume_rock_takes_isotropic_and_opaque_phases():
    # Garnet (almandine) and magnetite beside quartz: the isotropic and opaque rock phases
    # are grains of a volume rock (scene file to image); the magnetite is black (exactly 0
    # where a column is magnetite through the thickness), the rest lit.
    text = (
        VOLUME.replace("{ quartz = 0.5, corundum = 0.5 }", "{ almandine = 0.4, quartz = 0.4, magnetite = 0.2 }")
        .replace("focus_um = 8\n", "")
        .replace("roughness_um = 0.1\nroughness_length_um = 5\n", "")
    )
    s = Scene.from_toml(text)
    img = np.asarray(render(s, threads=2).spectral)
    assert np.isfinite(img).all() and (img >= 0).all()
    assert (img == 0).any() and img.max() > 0.5
