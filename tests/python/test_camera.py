"""The camera (thinsection.camera, docs/camera.md): the ideal film equals the colour
pipeline; noise follows the photon budget; white balance on the blank field is neutral;
windows agree with the whole film; bad camera input is one line."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from PIL import Image as PILImage

from thinsection import Scene
from thinsection import camera as C
from thinsection.colour import delta_e00_srgb, quadrature_weights
from thinsection.illuminants import illuminant as lamp
from thinsection.render import render
from thinsection.sensors import sensor

QUARTZ = {"mineral": "quartz", "thickness_um": 30, "azimuth_deg": 30}


def small(**kw) -> Scene:
    base = dict(QUARTZ, width=24, height=16, method="analytic", supersample=1, wavelengths=(400, 700, 31))
    return Scene(**{**base, **kw})


def blank_field(**kw) -> Scene:
    """A uniform field: a basal quartz plate (optic axis along the light), analyzer out."""
    d = dict(mineral="quartz", thickness_um=1e-3, plunge_deg=90, analyzer_deg=False, method="analytic")
    return Scene(**{**d, "supersample": 1, "wavelengths": (400, 700, 31), **kw})


# --- the ideal film is today's colour pipeline -------------------------------------------


@pytest.mark.parametrize("kw", [{}, {"analyzer_deg": 0.0}, {"clip": "hue"}])
def test_ideal_film_equals_the_colour_pipeline(kw):
    s = small(**kw)
    today = render(s, progress=False).srgb
    frame = C.capture(s.replace(camera={"sensor": "cie", "white_balance": "none", "psf": "none"}))
    np.testing.assert_array_equal(frame.rgb, today)
    assert frame.raw is None and frame.metadata["camera"]["sensor"] == "cie"


def test_ideal_film_equals_the_colour_pipeline_on_a_rock():
    s = Scene(
        rock={"minerals": {"quartz": 0.6, "albite": 0.4}, "grain_size_um": 60, "seed": 3},
        width=48,
        height=40,
        method="analytic",
        supersample=2,
        wavelengths=(400, 700, 31),
    )
    frame = C.capture(s.replace(camera={"white_balance": "none", "psf": "none"}))
    np.testing.assert_array_equal(frame.rgb, render(s, progress=False).srgb)


# --- noise: the photon budget ------------------------------------------------------------


def _uniform_camera(mu_target: float, read: float, **extra) -> tuple[Scene, float]:
    """A uniform field through the monochrome sensor with exposure set for ``mu_target``
    mean photo-electrons, computed here from the lamp, the grid and the QE (the budget's
    definition, independently of the camera module)."""
    s = blank_field(width=96, height=80)
    t = np.asarray(render(s, progress=False).spectral[0, 0], float)  # uniform: any pixel
    wl = s.wavelengths_nm
    photons = lamp("D65", wl) * wl * quadrature_weights(wl)
    qe = sensor("cis115").response(wl)[:, 0]
    per_ms = 2000.0
    electrons_per_ms = per_ms * float(np.sum(photons * t * qe) / np.sum(photons))
    t_ms = mu_target / electrons_per_ms
    cam = {
        "sensor": "cis115",
        "exposure_ms": t_ms,
        "photons_per_ms": per_ms,
        "read_noise_e": read,
        "dark_current_e_per_s": 0.0,
        "prnu_percent": 0.0,
        "dsnu_e": 0.0,
        "gain": 1.0,
        "black_level_dn": 100.0,
        "white_balance": "none",
        "psf": "none",
        **extra,
    }
    return s.replace(camera=cam), mu_target


@pytest.mark.parametrize("mu, read", [(6.0, 0.0), (40.0, 2.0), (5000.0, 4.0)])
def test_mean_and_variance_follow_poisson_plus_read_noise(mu, read):
    s, mu = _uniform_camera(mu, read)
    frame = C.capture(s)
    x = frame.raw[..., 0].astype(float).ravel() - 100.0  # gain 1 DN/e⁻
    n = x.size
    var = mu + read**2 + (1 / 12 if read else 0.0)  # quantisation of a continuous read noise
    assert abs(x.mean() - mu) < 5 * np.sqrt(var / n), (x.mean(), mu)
    # The sample variance's standard error (4th moment of a Poisson + normal mix, ≈ 2σ⁴ + μ).
    se = np.sqrt((2 * var**2 + mu) / (n - 1))
    assert abs(x.var(ddof=1) - var) < 5 * se, (x.var(ddof=1), var)


def test_small_means_are_exactly_poisson():
    from scipy.stats import poisson

    s, mu = _uniform_camera(3.0, 0.0)
    counts = C.capture(s).raw[..., 0].astype(int).ravel() - 100
    ks = np.arange(0, 9)
    observed = np.array([(counts == k).sum() for k in ks])
    expected = poisson.pmf(ks, mu) * counts.size
    chi2 = float(np.sum((observed - expected) ** 2 / expected))
    assert chi2 < 30, (observed, expected.round(1))  # 9 classes: p ≈ 4e-4 at 30


def test_the_seed_reproduces_the_noise_bit_for_bit_and_frames_differ():
    s, _ = _uniform_camera(500.0, 3.0, prnu_percent=2.0, dsnu_e=2.0)
    a, b = C.capture(s), C.capture(s)
    np.testing.assert_array_equal(a.raw, b.raw)
    other = C.capture(C.with_camera(s, seed=1))
    assert np.mean(other.raw != a.raw) > 0.5
    f1 = C.capture(s, frame=1)
    assert np.mean(f1.raw != a.raw) > 0.5

    # The fixed pattern is the sensor's: the same in every frame, unlike the temporal noise.
    def corr(**kw):
        fp, _ = _uniform_camera(1e6, 0.0, full_well_e=1e7, gain=0.01, **kw)
        x, y = C.capture(fp).raw.astype(float).ravel(), C.capture(fp, frame=1).raw.astype(float).ravel()
        return np.corrcoef(x, y)[0, 1]

    assert corr(prnu_percent=2.0) > 0.99 and abs(corr(prnu_percent=0.0)) < 0.05


def test_a_window_equals_the_whole_film_with_noise_blur_and_vignetting():
    s = small(width=300, height=40, field_of_view_um=60, na=0.3).replace(
        camera={"sensor": "d5100", "vignetting": 0.7, "seed": 5}
    )
    whole = C.capture(s)
    assert whole.metadata["camera"]["psf"]["applied"] == "yes"
    for x, y, w, h in [(0, 0, 40, 16), (250, 7, 50, 33), (17, 3, 270, 20)]:
        win = C.capture(s.replace(window_x=x, window_y=y, window_width=w, window_height=h))
        np.testing.assert_array_equal(win.raw, whole.raw[y : y + h, x : x + w])
        np.testing.assert_array_equal(win.rgb, whole.rgb[y : y + h, x : x + w])


# --- white balance -----------------------------------------------------------------------


def _neutral_error(rgb: np.ndarray) -> float:
    """ΔE00 of the frame's mean colour (averaged in linear sRGB, which removes the noise)
    from the grey of its luminance."""
    import colour as cs

    lin = cs.models.eotf_sRGB(rgb.reshape(-1, 3).astype(float) / 255.0).mean(axis=0)
    grey = np.full(3, lin @ np.array([0.2126, 0.7152, 0.0722]))
    enc = cs.models.eotf_inverse_sRGB
    return float(delta_e00_srgb(enc(lin), enc(grey)))


@pytest.mark.parametrize("sensor_name", ["d5100", "cie"])
@pytest.mark.parametrize("lamp_name", ["D65", "A"])
def test_white_balance_on_the_blank_field_is_neutral(sensor_name, lamp_name):
    s = blank_field(width=64, height=48, illuminant=lamp_name)
    cam = {"sensor": sensor_name, "white_balance": "blank", "psf": "none"}
    if sensor_name != "cie":
        cam.update(read_noise_e=2.0, prnu_percent=1.0, dsnu_e=1.0)
    frame = C.capture(s.replace(camera=cam))
    assert _neutral_error(frame.rgb) < 0.5
    grey = C.capture(s.replace(camera={**cam, "white_balance": "grey"}))
    assert _neutral_error(grey.rgb) < 0.5
    if lamp_name == "A":  # without white balance the tungsten lamp shows its colour
        none = C.capture(s.replace(camera={**cam, "white_balance": "none"}))
        assert _neutral_error(none.rgb) > 5


def test_blank_rule_keeps_the_polarizer_and_drops_the_analyzer_and_plates():
    s = small(plate=[{"accessory": "first_order_red"}])
    b = C.blank_scene(s)
    assert b["microscope"]["analyzer_deg"] is False and b["plate"] == []
    assert b["microscope"]["polarizer_deg"] == s["microscope"]["polarizer_deg"]
    t = C.blank_transmittance(s)
    assert 0.40 < t.min() <= t.max() < 0.5  # half of the lamp through the polarizer, less the mount's losses


# --- tone, JPEG, magnification ----------------------------------------------------------


def test_linear_tone_and_jpeg():
    s = blank_field(width=64, height=64).replace(camera={"sensor": "cie", "white_balance": "none", "psf": "none"})
    srgb = C.capture(s).rgb.astype(float) / 255
    lin = C.capture(C.with_camera(s, tone="linear")).rgb.astype(float) / 255
    import colour as cs

    np.testing.assert_allclose(cs.models.eotf_sRGB(srgb), lin, atol=2 / 255)
    q = C.with_camera(small(width=64, height=64), sensor="d5100", jpeg_quality=30)
    a, b = C.capture(q), C.capture(q)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    plain = C.capture(C.with_camera(q, jpeg_quality=None))
    assert np.any(a.rgb != plain.rgb) and np.abs(a.rgb.astype(int) - plain.rgb).mean() < 10


def test_magnification_sets_the_sampling_it_is_checked_against():
    pitch = sensor("d5100").pixel_um
    s = small(width=100, field_of_view_um=100 * pitch / 20)
    frame = C.capture(s.replace(camera={"sensor": "d5100", "magnification": 20}))
    assert frame.metadata["camera"]["um_per_pixel"] == pytest.approx(pitch / 20)
    with pytest.raises(C.CameraError, match="field_of_view_um = 47.8 or leave") as e:
        C.camera_of(s.replace(camera={"sensor": "d5100", "magnification": 10}))
    assert "\n" not in str(e.value)


# --- bad input ---------------------------------------------------------------------------


def test_bad_camera_input_is_one_line():
    cases = [
        ({"sensor": "imx999"}, "unknown sensor"),
        ({"sensor": "cie", "read_noise_e": 2.0}, "ideal film"),
        ({"sensor": "cis115", "black_level_dn": 70000.0}, "black_level_dn"),
    ]
    for cam, words in cases:
        with pytest.raises(ValueError, match=words) as e:
            C.capture(small().replace(camera=cam))
        assert "\n" not in str(e.value)
    for cam, words in [({"read_noise_e": -1}, "≥ 0"), ({"exposure_ms": 0}, "> 0"), ({"bit_depth": 20}, "1-16")]:
        with pytest.raises(ValueError, match=words):
            small(camera={"sensor": "cis115", **cam})


def test_an_exposure_that_saturates_everything_warns_with_the_fraction():
    s = blank_field(width=32, height=32).replace(camera={"sensor": "d5100", "exposure_ms": 1e5, "psf": "none"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        frame = C.capture(s)
    msgs = [str(w.message) for w in caught if issubclass(w.category, C.SaturationWarning)]
    assert len(msgs) == 1 and "100.0% of the pixel channels are saturated" in msgs[0]
    assert frame.metadata["camera"]["saturated_fraction"] == 1.0


def test_scene_with_camera_round_trips_through_toml_and_image_metadata(tmp_path):
    s = small(camera={"sensor": "D5100", "read_noise_e": 2.5, "jpeg_quality": 80})
    assert s["camera"]["sensor"] == "d5100"
    assert Scene.from_toml(s.to_toml()) == s
    frame = C.capture(s)
    p = frame.save(tmp_path / "f.png")
    assert Scene.from_image(p) == s
    assert "camera" not in small()  # no table: the ideal film of [display], as before


def test_cli_render_records_through_the_scene_camera(tmp_path, capsys):
    from thinsection.apps.cli import main
    from thinsection.files import read_metadata

    scene = tmp_path / "s.toml"
    scene.write_text(small(camera={"sensor": "d5100", "seed": 2}).to_toml())
    out = tmp_path / "o.png"
    assert main(["render", str(scene), "-o", str(out), "--json", str(tmp_path / "o.json"), "--no-progress"]) == 0
    assert "through the d5100 camera" in capsys.readouterr().out
    meta = read_metadata(out)
    assert meta["camera"]["sensor"] == "d5100" and (tmp_path / "o.json").exists()
    np.testing.assert_array_equal(np.asarray(PILImage.open(out)), C.capture(Scene.load(scene)).rgb)
    bad = tmp_path / "b.png"
    for argv, words in [
        (["--set", "camera.sensor=d510"], "did you mean 'd5100'"),
        (["--set", "camera.read_noise_e=-3"], "camera.read_noise_e"),
        (["--spectral", str(tmp_path / "b.npy")], "--spectral is not available"),
    ]:
        assert main(["render", str(scene), "-o", str(bad), *argv, "--no-progress"]) == 1
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err, err
    assert not bad.exists() and not (tmp_path / "b.npy").exists()
    hot = ["--set", "camera.exposure_ms=100000", "--set", "camera.psf='none'"]
    assert main(["render", str(scene), "-o", str(bad), *hot, "--no-progress"]) == 0
    assert "warning: camera: 100.0% of the pixel channels are saturated" in capsys.readouterr().err


def test_the_colour_sensor_records_a_bayer_mosaic():
    frame = C.capture(
        blank_field(width=40, height=30, illuminant="A").replace(camera={"sensor": "d5100", "psf": "none"})
    )
    assert frame.raw.shape == (30, 40, 1) and frame.metadata["camera"]["mosaic"]["pattern"] == "RGGB"
    raw = frame.raw[..., 0].astype(float)
    red, blue = raw[0::2, 0::2].mean(), raw[1::2, 1::2].mean()
    assert red > 1.5 * blue  # tungsten light: the red filter's pixels collect more
    # Bilinear demosaicing keeps each channel's own pixels and interpolates the others.
    rng = np.random.default_rng(1)
    m = rng.uniform(size=(9, 12))
    cfa = C._cfa("RGGB", (3, 2, 12, 9))
    out = C._demosaic(m, cfa, 3)
    for c in range(3):
        np.testing.assert_array_equal(out[..., c][cfa == c], m[cfa == c])
    # At a blue pixel inside, red is the mean of its four diagonal red neighbours.
    y, x = np.argwhere(cfa == 2)[3]
    assert 0 < y < 8 and 0 < x < 11
    assert out[y, x, 0] == pytest.approx(m[[y - 1, y - 1, y + 1, y + 1], [x - 1, x + 1, x - 1, x + 1]].mean())
    # and green the mean of its four side neighbours.
    assert out[y, x, 1] == pytest.approx(m[[y - 1, y + 1, y, y], [x, x, x - 1, x + 1]].mean())


def test_a_window_of_a_windowed_scene_is_the_scene_a_full_read_gives():
    """capture renders a window's blocks and halo through the core's quick update of the
    window (no second read of the scene): the same scene as a full read."""
    s = Scene(width=64, height=48, method="analytic", supersample=1).replace(
        window_x=8, window_y=4, window_width=20, window_height=16
    )
    quick = C._with_window(s, (4, 0, 40, 30))
    d = s.to_dict()
    d["film"].update(window_x=4, window_y=0, window_width=40, window_height=30)
    full = Scene.from_dict(d)
    assert quick == full and quick.to_toml() == full.to_toml()
    assert "window_x" not in C._with_window(s, (0, 0, 64, 48))["film"]  # the whole film: no window
