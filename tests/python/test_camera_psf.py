"""The objective's point-spread function and the vignetting of the camera
(thinsection.camera): the edge of a grain boundary against the closed-form line-spread
function of a circular pupil, and the cos⁴ falloff."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image as PILImage
from scipy.special import struve

from thinsection import Scene
from thinsection import camera as C

PIXEL_UM = 0.25


def edge_scene(tmp_path, na: float, line_nm: float) -> Scene:
    """Two quartz grains meeting along x = 0 (the film's column boundary 100 | 101 of 200):
    left, the c axis in the section at 45° (bright in crossed polars), right, the c axis
    along the light (extinct). Lit by a line."""
    n = 260  # map pixels (PIXEL_UM each), centred on the specimen origin: covers the field
    labels = np.ones((n, n), dtype=np.uint16)
    labels[:, n // 2 :] = 2
    PILImage.fromarray(labels).save(tmp_path / "edge.png")
    (tmp_path / "edge.csv").write_text("id,mineral,phi1,Phi,phi2\n1,quartz,45,90,0\n2,quartz,0,0,0\n")
    return Scene.from_dict(
        {
            "microscope": {"na": na},
            "illuminant": {"line_nm": line_nm},
            "rock": {"labels": "edge.png", "table": "edge.csv", "pixel_um": PIXEL_UM, "thickness_um": 30},
            "film": {"width": 200, "height": 24, "field_of_view_um": 200 * PIXEL_UM},
            "render": {"method": "analytic", "supersample": 1},
            "camera": {"sensor": "cie", "white_balance": "none"},
        },
        base_dir=tmp_path,
    )


def width_10_90(x: np.ndarray, falling: np.ndarray) -> float:
    """Distance between the 90 % and 10 % crossings of a falling edge (linear interpolation)."""

    def crossing(level: float) -> float:
        i = int(np.nonzero(falling < level)[0][0])
        return float(x[i - 1] + (falling[i - 1] - level) / (falling[i - 1] - falling[i]) * (x[i] - x[i - 1]))

    return crossing(0.1) - crossing(0.9)


def predicted_width_um(na: float, line_nm: float) -> float:
    """10-90 % width of the edge of an aberration-free circular pupil: the line-spread
    function L(v) = 4 H₁(2v)/v² (Struve; v = 2π NA x/λ), integrated — a closed form
    independent of the Airy (Bessel) kernel the camera convolves with. Beyond v = V the
    tail is 8/(πV) (H₁ → 2/π)."""
    top = 3000.0
    v = np.linspace(1e-6, top, 3_000_001)
    lsf = 4 * struve(1, 2 * v) / v**2
    half = np.concatenate([[0.0], np.cumsum(0.5 * (lsf[1:] + lsf[:-1]) * np.diff(v))])
    half_total = half[-1] + 8 / (math.pi * top)
    beyond = half_total - half  # the light of the line beyond +v
    vs = np.linspace(-6, 6, 1201)
    b = np.interp(np.abs(vs), v, beyond)
    falling = np.where(vs >= 0, b, 2 * half_total - b) / (2 * half_total)  # fraction beyond vs
    w_v = width_10_90(vs, falling)
    return w_v * line_nm / 1000 / (2 * math.pi * na)


@pytest.mark.parametrize("na, line_nm", [(0.2, 550.0), (0.12, 650.0)])
def test_edge_width_matches_the_diffraction_limit(tmp_path, na, line_nm):
    s = edge_scene(tmp_path, na, line_nm)
    frame = C.capture(s)
    assert frame.metadata["camera"]["psf"]["applied"] == "yes"
    y = np.asarray(frame.signal[..., 1], float).mean(axis=0)  # Y across the boundary
    sharp = np.asarray(C.capture(C.with_camera(s, psf="none")).signal[..., 1], float).mean(axis=0)
    assert sharp[99] > 0.3 and sharp[100] < 1e-3  # the render itself has a sharp edge
    bright, dark = sharp[:90].mean(), sharp[110:].mean()
    x_um = (np.arange(200) + 0.5) * PIXEL_UM
    measured = width_10_90(x_um, (y - dark) / (bright - dark))
    want = predicted_width_um(na, line_nm)
    assert measured == pytest.approx(want, rel=0.10), (measured, want)
    assert want > 4 * PIXEL_UM  # resolved by the film's pixels


def test_a_psf_below_the_pixel_is_skipped_and_said_so():
    s = Scene(width=16, height=16, field_of_view_um=160, na=0.85, method="analytic", supersample=1)
    frame = C.capture(s.replace(camera={"white_balance": "none"}))
    assert frame.metadata["camera"]["psf"]["applied"].startswith("no")


def test_kernel_is_normalised_and_scales_with_lambda_over_na():
    a = C.airy_kernel(0.2, 500.0, 0.1)
    b = C.airy_kernel(0.4, 1000.0, 0.1)  # the same λ/NA
    assert a.sum() == pytest.approx(1.0) and a.shape == b.shape
    np.testing.assert_allclose(a, b, atol=1e-12)
    r = a.shape[0] // 2
    assert a[r, r] == a.max() and np.allclose(a, a[::-1, ::-1]) and np.allclose(a, a.T)


def test_vignetting_is_cos4_of_the_field_angle():
    s = Scene(
        mineral="quartz",
        thickness_um=1e-3,
        plunge_deg=90,
        analyzer_deg=False,
        width=90,
        height=60,
        method="analytic",
        supersample=1,
        wavelengths=(400, 700, 31),
    )
    corner = 0.6
    flat = C.capture(s.replace(camera={"white_balance": "none", "psf": "none"})).signal[..., 1]
    vig = C.capture(s.replace(camera={"white_balance": "none", "psf": "none", "vignetting": corner})).signal[..., 1]
    ratio = vig / flat
    # Field angle θ with tan θ = a·ρ, a from the corner: cos⁴θ there equals `corner`.
    a = math.sqrt(corner**-0.5 - 1)
    half_diag = 0.5 * math.hypot(90, 60)
    for j, i in [(0, 0), (59, 89), (30, 45), (0, 45), (30, 0)]:
        rho = math.hypot(i + 0.5 - 45, j + 0.5 - 30) / half_diag
        assert ratio[j, i] == pytest.approx(math.cos(math.atan(a * rho)) ** 4, rel=1e-6)
    assert ratio[0, 0] == pytest.approx(corner, rel=0.03)  # the corner pixel's centre is near the corner


@pytest.mark.parametrize("channels", [1, 3])
def test_the_blocked_fft_blur_equals_a_direct_convolution(channels):
    """The blur by FFT blocks (thinsection.psf) against scipy.ndimage's direct convolution
    in double precision, edges mirrored, over a crop that spans two blocks and a film edge:
    equal to single-precision rounding. And the same values on 1 and 3 threads, bit for bit."""
    from scipy import ndimage

    from thinsection import psf

    rng = np.random.default_rng(5)
    film = (psf.PSF_BLOCK + 88, 40)  # (width, height): two blocks across
    wl = (450.0, 520.0, 600.0, 690.0)
    pixel_um, na = 0.3, 0.3
    spectral = rng.random((film[1], film[0], len(wl))).astype(np.float32)
    weights = rng.random((len(wl), channels))
    basis = psf.kernel_basis(na, wl, pixel_um, channels)
    assert basis[0].shape[0] == len(wl)  # full rank: each wavelength its own kernel
    crop = (300, 3, film[0] - 300, 30)
    got = psf.blurred_signal(spectral, (0, 0), film, crop, weights, basis, workers=1)
    want = np.zeros((film[1], film[0], channels))
    for i, w in enumerate(wl):
        k = psf.airy_kernel(na, w, pixel_um)
        blurred = ndimage.convolve(spectral[..., i].astype(np.float64), k, mode="mirror")
        want += blurred[..., None] * weights[i]
    x, y, cw, ch = crop
    want = want[y : y + ch, x : x + cw]
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-6 * float(np.abs(want).max()))
    again = psf.blurred_signal(spectral, (0, 0), film, crop, weights, basis, workers=3)
    assert np.array_equal(got, again)


def test_the_camera_does_not_depend_on_its_threads(monkeypatch):
    """Noise, demosaicing, blur and colour in bands of rows on the cores' threads: the
    frame is the same bit for bit on one core and on four."""
    from thinsection import psf

    s = Scene(width=150, height=140, field_of_view_um=40, na=0.4, method="analytic", supersample=1)
    s = s.replace(stage_deg=30)
    frames = []
    for n in (1, 4):
        monkeypatch.setattr(psf, "cores", lambda n=n: n)
        frames.append(
            [
                C.capture(s.replace(camera={"sensor": name, "psf": "airy", "vignetting": 0.8}))
                for name in ("d5100", "cis115")
            ]
        )
    for a, b in zip(*frames):
        assert a.metadata["camera"]["psf"]["applied"] == "yes"
        assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.raw, b.raw) and np.array_equal(a.signal, b.signal)
