"""The camera: from the rendered spectral image to the pixels a microscope camera records.

A scene's ``[camera]`` table (``docs/scene-format.md``) names a sensor of
:mod:`thinsection.sensors` and its settings; :func:`capture` renders the scene and records
it (``docs/camera.md`` gives the model and its sources). In order:

1. **The objective's image** (``psf = "airy"``): each wavelength's transmittance is
   convolved with the diffraction-limited (Airy) point-spread function of the objective,
   NA ``microscope.na``: ``I(r) ∝ [2 J₁(v)/v]²``, ``v = 2π NA r/λ`` (incoherent imaging),
   sampled at the film's pixel offsets (the rendered pixels already average over their
   area), truncated at v = 8π (radius 4 λ/NA, 97.5 % of the energy) and renormalised;
   film edges mirrored (numpy ``reflect``). By FFT in blocks anchored on the film's grid
   (:mod:`thinsection.psf`), so a window's pixels equal the whole film's bit for bit. Where
   the kernel's centre pixel holds ≥ 99.9 % of the energy at every λ the blur is skipped.
2. **Vignetting** (``vignetting`` = the relative illumination at the film's corner): the
   irradiance falls off as ``cos⁴ θ`` of a field angle θ with ``tan θ = a ρ`` (ρ the
   distance from the film centre over the half-diagonal), ``a`` set by the corner value:
   ``V(ρ) = 1/(1 + a²ρ²)²``.
3. **Photons and electrons** (EMVA 1288 release 4.0 names): the lamp seen directly
   (T ≡ 1) brings ``photons_per_ms`` photons per pixel per ms, spread over the grid as the
   lamp's photons (``S(λ) λ``, the lamp's power turned into photon counts, trapezoid
   weights). The mean photo-electrons of channel c are
   ``μ_e = t_exp · photons_per_ms · Σᵢ T(λᵢ) pᵢ η_c(λᵢ)`` (pᵢ the lamp's photon fraction
   at sample i, η the sensor's QE). ``exposure_ms = "auto"``: the exposure at which the
   blank field's brightest channel reaches :data:`AUTO_LEVEL` of the saturation capacity.
4. **Noise**, all from the seed: fixed-pattern PRNU (gain ``1 + prnu·z``) and DSNU (an
   offset of ``dsnu_e·z`` electrons) per film pixel and channel, the same in every frame;
   shot noise (Poisson of photo-electrons plus dark electrons
   ``dark_current_e_per_s · t_exp``), the well clipped at ``full_well_e``; read noise
   (normal, ``read_noise_e`` rms); then ``DN = round(K·e + black_level_dn)``, clipped to
   ``0 … 2^bit_depth − 1`` (K = ``gain``, DN/e⁻). Each value comes from a counter-based
   stream (numpy's Philox keyed by (camera.seed, stream), counter = the pixel's index in
   the whole film), so tiles of a slide agree with the whole film. The Poisson draw is
   the exact inverse CDF for μ < 50 and its Cornish-Fisher expansion above.
5. **White balance** (diagonal gains in the sensor's channels, the reference channel's
   gain 1): ``"blank"`` makes the blank field neutral — the scene's light path with the
   specimen and the accessory plates taken out and the **analyzer out** (the polarizer as
   in the scene), as a microscopist balances on an empty part of the slide in
   plane-polarized light and keeps the gains for crossed polars; ``"grey"``: grey world
   (the image's channel means made neutral); ``"none"``.
6. **Colour and tone**: a colour sensor with a filter mosaic (Bayer RGGB, phase anchored on
   the film) records one channel per pixel (``.raw`` is the mosaic), demosaiced
   bilinearly (each channel the normalised 3 × 3 convolution of its own pixels); its
   white-balanced RGB goes to linear sRGB by a
   3 × 3 colour-correction matrix fitted (least squares, white kept: rows add up to 1) to
   the 24 patches of the ColorChecker (colour-science's "ColorChecker N Ohta" spectra)
   under the scene's lamp, against their CIE colours adapted to D65 (CAT02); a
   monochrome sensor gives grey; the ideal film's XYZ goes through the IEC 61966-2-1
   matrix. Real sensors' display white is the ADC's full scale; the ideal film keeps the
   display exposure of ``[display]``. Then ``display.clip``, the ``tone`` curve (sRGB or
   linear), 8 bits, and JPEG at ``jpeg_quality`` (Pillow, 4:2:0).

The ideal film (``sensor = "cie"``) records the expected signal: no photons, noise or
quantisation but the output's; with ``white_balance = "none"``, no PSF and no vignetting
under D65 it is today's colour pipeline exactly (:attr:`thinsection.Image.srgb`).
"""

from __future__ import annotations

import io as _stdio
import math
import os
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from thinsection import colour as _colour
from thinsection import psf as _psf
from thinsection import sensors as _sensors
from thinsection.psf import PSF_BLOCK, airy_kernel, vignetting_profile
from thinsection.scene import Scene, SceneError

__all__ = [
    "AUTO_LEVEL",
    "PSF_BLOCK",
    "SATURATION_WARNING",
    "Camera",
    "CameraError",
    "Frame",
    "SaturationWarning",
    "airy_kernel",
    "camera_of",
    "capture",
    "develop",
    "vignetting_profile",
]

AUTO_LEVEL = 0.8
"""``exposure_ms = "auto"``: the blank field's brightest channel at this fraction of the
saturation capacity."""

SATURATION_WARNING = 0.05
"""A frame with more than this fraction of saturated pixel channels warns."""

POISSON_EXACT = 50.0
"""Below this mean the Poisson draw is the exact inverse CDF."""

# Stream kinds of the noise (the low byte of the Philox key's second word is the channel).
_SHOT, _READ, _PRNU, _DSNU = 1, 2, 3, 4
# Keys that the ideal film (no noise) does not take.
_SENSOR_ONLY = ("gain", "full_well_e", "read_noise_e", "dark_current_e_per_s", "prnu_percent", "dsnu_e", "bit_depth")


class CameraError(SceneError):
    """A camera that cannot record (one line, naming the key)."""


class SaturationWarning(UserWarning):
    """A frame whose exposure saturates many pixels (the message gives the fraction)."""


@dataclass(frozen=True)
class Camera:
    """A scene's ``[camera]`` with the sensor's values filled in (:func:`camera_of`)."""

    sensor: _sensors.Sensor
    white_balance: str
    exposure_ms: float | None
    photons_per_ms: float
    gain: float | None
    full_well_e: float | None
    read_noise_e: float
    dark_current_e_per_s: float
    prnu_percent: float
    dsnu_e: float
    bit_depth: int | None
    black_level_dn: float
    tone: str
    jpeg_quality: int | None
    vignetting: float
    psf: str
    magnification: float | None
    seed: int

    @property
    def ideal(self) -> bool:
        return self.sensor.kind == "ideal"

    @property
    def dn_max(self) -> int:
        return (1 << int(self.bit_depth or 16)) - 1

    @property
    def system_gain(self) -> float:
        """K, DN/e⁻: ``gain``, or the ADC's range above the black level at the full well."""
        if self.gain is not None:
            return float(self.gain)
        return (self.dn_max - self.black_level_dn) / float(self.full_well_e or 1.0)

    @property
    def saturation_e(self) -> float:
        """Saturation capacity (EMVA μ_e.sat): the full well or the ADC's top, the lower."""
        return min(float(self.full_well_e or math.inf), (self.dn_max - self.black_level_dn) / self.system_gain)


def camera_of(scene: Scene) -> Camera | None:
    """The scene's camera (None without a ``[camera]`` table); :class:`CameraError` for an
    unknown sensor, noise keys on the ideal film, a black level above the ADC's range or a
    magnification that disagrees with the film's pixel."""
    if "camera" not in scene:
        return None
    c = scene["camera"]
    try:
        s = _sensors.sensor(c["sensor"])
    except _sensors.UnknownSensorError as e:
        raise CameraError(str(e)) from None
    if s.kind == "ideal":
        for k in _SENSOR_ONLY:
            if k in c:
                raise CameraError(
                    f"camera.{k}: the ideal film 'cie' records the expected signal, without noise or an ADC; "
                    f"name a sensor (thinsection sensors) to set it"
                )
        if c["black_level_dn"]:
            raise CameraError("camera.black_level_dn: the ideal film 'cie' has no ADC; name a sensor to set it")
    cam = Camera(
        sensor=s,
        white_balance=c["white_balance"],
        exposure_ms=None if c["exposure_ms"] == "auto" else float(c["exposure_ms"]),
        photons_per_ms=float(c["photons_per_ms"]),
        gain=c.get("gain", s.gain),
        full_well_e=c.get("full_well_e", s.full_well_e),
        read_noise_e=float(c.get("read_noise_e", s.read_noise_e or 0.0)),
        dark_current_e_per_s=float(c.get("dark_current_e_per_s", s.dark_current_e_per_s or 0.0)),
        prnu_percent=float(c.get("prnu_percent", s.prnu_percent or 0.0)),
        dsnu_e=float(c.get("dsnu_e", s.dsnu_e or 0.0)),
        bit_depth=c.get("bit_depth", s.bit_depth),
        black_level_dn=float(c["black_level_dn"]),
        tone=c["tone"],
        jpeg_quality=c.get("jpeg_quality"),
        vignetting=float(c["vignetting"]),
        psf=c["psf"],
        magnification=c.get("magnification"),
        seed=int(c["seed"]),
    )
    if not cam.ideal and cam.black_level_dn >= cam.dn_max:
        raise CameraError(
            f"camera.black_level_dn = {cam.black_level_dn:g}: at or above the ADC's top ({cam.dn_max} DN at "
            f"{cam.bit_depth} bits)"
        )
    if cam.magnification is not None:
        if s.pixel_um is None:
            raise CameraError(f"camera.magnification: the sensor '{s.name}' has no pixel pitch; leave it out")
        want = s.pixel_um / cam.magnification
        f = scene["film"]
        have = f["field_of_view_um"] / f["width"]
        if abs(have - want) > 1e-3 * want:
            raise CameraError(
                f"camera.magnification = {cam.magnification:g}: the sensor's {s.pixel_um:g} µm pixels give "
                f"{want:.6g} µm per pixel, but film.field_of_view_um / film.width = {have:.6g} µm; give "
                f"field_of_view_um = {f['width'] * want:.6g} or leave magnification out"
            )
    return cam


# --- spectral weights ----------------------------------------------------------------------


def channel_weights(cam: Camera, wavelengths_nm, illuminant) -> np.ndarray:
    """(N, channels): the signal of each channel is ``T @ weights``. The ideal film: the
    XYZ weights (lamp white Y = 1); a sensor: ``pᵢ η_c(λᵢ)``, electrons per photon of the
    lamp (pᵢ its photon fraction on the grid)."""
    wl = np.asarray(wavelengths_nm, dtype=float)
    if cam.ideal:
        return _colour.xyz_weights(wl, illuminant)
    from thinsection.illuminants import illuminant as lamp

    photons = lamp(illuminant, wl) * wl * _colour.quadrature_weights(wl)
    p = photons / photons.sum()
    try:
        qe = cam.sensor.response(wl)
    except ValueError as e:
        raise CameraError(str(e)) from None
    return p[:, None] * qe


# --- the objective's PSF (thinsection.psf) ---------------------------------------------


def psf_halo(scene: Scene, cam: Camera) -> int:
    """Pixels a window must be rendered beyond its blocks for the blur (0 without one)."""
    if cam.psf != "airy" or scene.conoscopic:
        return 0
    f = scene["film"]
    _, r, negligible = _psf.kernels(scene["microscope"]["na"], scene.wavelengths_nm, f["field_of_view_um"] / f["width"])
    return 0 if negligible else r


# --- noise ---------------------------------------------------------------------------------


def _uniforms(seed: int, stream: int, film_width: int, crop: tuple[int, int, int, int]) -> np.ndarray:
    """Uniforms in (0, 1) of one stream on the crop: word k of Philox(key = (seed,
    stream)) belongs to the film pixel of index k (row-major in the whole film)."""
    cx, cy, cw, ch = crop
    key = np.array([seed, stream], dtype=np.uint64)
    if cw == film_width:  # whole rows: one run of the stream
        start = cy * film_width
        raw = np.random.Philox(key=key, counter=start // 4).random_raw(cw * ch + start % 4)[start % 4 :]
        out = raw.reshape(ch, cw)
    else:
        out = np.empty((ch, cw), dtype=np.uint64)
        for j in range(ch):
            start = (cy + j) * film_width + cx
            gen = np.random.Philox(key=key, counter=start // 4)
            skip = start % 4
            out[j] = gen.random_raw(cw + skip)[skip:]
    return ((out >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0**-53


def _normal(u: np.ndarray) -> np.ndarray:
    from scipy.special import ndtri

    return ndtri(u)


def _poisson(mu: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Poisson variates of means ``mu`` from uniforms ``u`` (one each): the smallest k with
    F(k) ≥ u, exactly for μ < :data:`POISSON_EXACT`, else from the Cornish-Fisher expansion
    of the quantile (skewness μ^-½, excess kurtosis μ^-1) with a continuity correction."""
    mu = np.maximum(mu, 0.0)
    out = np.empty(mu.shape)
    small = mu < POISSON_EXACT
    if small.any():
        # Sequential search, over the still undecided draws only.
        m, uu = mu[small], u[small]
        k = np.zeros(m.shape)
        idx = np.arange(m.size)
        p = np.exp(-m)
        cdf = p.copy()
        n = 0
        top = int(POISSON_EXACT + 12 * math.sqrt(POISSON_EXACT) + 40)
        live = uu > cdf
        idx, p, cdf, mm, ul = idx[live], p[live], cdf[live], m[live], uu[live]
        while idx.size and n < top:
            n += 1
            k[idx] = n
            p = p * mm / n
            cdf = cdf + p
            live = ul > cdf
            idx, p, cdf, mm, ul = idx[live], p[live], cdf[live], mm[live], ul[live]
        out[small] = k
    big = ~small
    if big.any():
        m = mu if not small.any() else mu[big]
        z = _normal(u if not small.any() else u[big])
        root = np.sqrt(m)
        # Cornish-Fisher: w = z + γ₁(z²−1)/6 + γ₂(z³−3z)/24 − γ₁²(2z³−5z)/36, γ₁ = m^-½, γ₂ = 1/m,
        # i.e. √m·w = √m·z + (z² − 1)(1/6 − z/(72√m)); then the continuity correction.
        q = z * z - 1.0
        q *= 1.0 / 6.0 - z / (72.0 * root)
        q += root * z
        q += m - 0.5
        k = np.maximum(np.ceil(q), 0.0)
        if small.any():
            out[big] = k
        else:
            out = k
    return out


def _stream(kind: int, channel: int, frame: int = 0) -> int:
    return (int(frame) << 16) | (kind << 8) | channel


def expose(
    mean_e: np.ndarray, cam: Camera, t_ms: float, film_width: int, crop: tuple[int, int, int, int], frame: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The sensor: mean photo-electrons (h, w, C) → DN (uint16) and the saturated mask."""
    h, w, nc = mean_e.shape
    dn = np.empty((h, w, nc), dtype=np.uint16)
    sat = np.zeros((h, w, nc), dtype=bool)
    dark = cam.dark_current_e_per_s * t_ms / 1000.0
    k = cam.system_gain
    well = float(cam.full_well_e or math.inf)

    cx, cy, cw, _ = crop

    def part(c: int, j0: int, j1: int) -> None:
        band = (cx, cy + j0, cw, j1 - j0)  # rows j0:j1 of the crop: the same counters as the whole
        mu = mean_e[j0:j1, :, c]
        if cam.prnu_percent:
            mu = mu * (
                1.0 + cam.prnu_percent / 100.0 * _normal(_uniforms(cam.seed, _stream(_PRNU, c), film_width, band))
            )
        n = _poisson(mu + dark, _uniforms(cam.seed, _stream(_SHOT, c, frame), film_width, band))
        full = n >= well
        e = np.minimum(n, well)
        if cam.dsnu_e:
            e += cam.dsnu_e * _normal(_uniforms(cam.seed, _stream(_DSNU, c), film_width, band))
        if cam.read_noise_e:
            e += cam.read_noise_e * _normal(_uniforms(cam.seed, _stream(_READ, c, frame), film_width, band))
        e *= k
        e += cam.black_level_dn + 0.5
        d = np.clip(np.floor(e, out=e), 0, cam.dn_max, out=e)
        dn[j0:j1, :, c] = d
        sat[j0:j1, :, c] = full | (d >= cam.dn_max)

    # Every value is a function of its pixel and channel alone (counter-based streams): the
    # channels and bands of rows are computed side by side (numpy releases the GIL).
    _psf.in_parallel(part, [(c, j0, j1) for c in range(nc) for j0, j1 in _psf.bands(h, nc)])
    return dn, sat


# --- the blank field -----------------------------------------------------------------------


def blank_scene(scene: Scene) -> Scene:
    """The field white balance is set on: the scene's lamp, grid, polarizer and mount with
    no specimen (a 1 nm plate of quartz with its optic axis along the light, which changes
    nothing at normal incidence), no plates, the analyzer out; one orthoscopic pixel."""
    d = scene.to_dict()
    m = dict(d["microscope"], mode="orthoscopic", analyzer_deg=False, stage_deg=0.0)
    return Scene(
        {
            "microscope": m,
            "illuminant": d["illuminant"],
            "wavelengths": d["wavelengths"],
            "mount": d["mount"],
            "specimen": {"mineral": "quartz", "thickness_um": 0.001, "plunge_deg": 90.0},
            "film": {"width": 1, "height": 1, "field_of_view_um": 1.0},
            "render": {"method": "analytic", "supersample": 1, "threads": 1},
        },
        _base_dir=None,
    )


@lru_cache(maxsize=64)
def _blank_transmittance(toml: str) -> np.ndarray:
    from thinsection.render import render

    image = render(Scene.from_toml(toml), progress=False)
    return np.asarray(image.spectral[0, 0], dtype=np.float64)


def blank_transmittance(scene: Scene) -> np.ndarray:
    """(N,) the blank field's transmittance (:func:`blank_scene`), rendered once per scene."""
    return _blank_transmittance(blank_scene(scene).to_toml())


# --- colour --------------------------------------------------------------------------------


def _neutral(cam: Camera) -> np.ndarray:
    """A neutral colour in the sensor's channels: D65's XYZ (Y = 1) for the ideal film,
    equal channels for a sensor (its colour matrix keeps them neutral)."""
    if cam.ideal:
        return np.asarray(_colour._srgb().white_xyz, dtype=float)
    return np.ones(len(cam.sensor.channels))


@lru_cache(maxsize=32)
def _ccm(sensor_name: str, wl: tuple[float, ...], illuminant_key: str) -> np.ndarray:
    import json

    import colour as cs

    illuminant = json.loads(illuminant_key)
    grid = np.asarray(wl)
    cam_weights = channel_weights(camera_of(Scene(camera={"sensor": sensor_name})), grid, illuminant)
    patches = cs.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    refl = np.stack(
        [np.interp(grid, np.asarray(sd.wavelengths, float), np.asarray(sd.values, float)) for sd in patches.values()]
    )
    a = refl @ cam_weights
    a = a / (np.ones(grid.size) @ cam_weights)  # balanced to the lamp: white = (1, 1, 1)
    xyz = _colour.spectral_to_xyz(refl, grid, illuminant)
    cat = _colour.applied_adaptation(illuminant)
    if cat is not None:
        xyz = cs.adaptation.chromatic_adaptation_VonKries(
            xyz, _colour.white_xyz(illuminant, grid), _colour._srgb().white_xyz, transform=cat
        )
    target = np.asarray(xyz) @ _colour._srgb().to_rgb.T
    ata_inv = np.linalg.inv(a.T @ a)
    one = np.ones(3)
    rows = []
    for j in range(3):
        m = ata_inv @ a.T @ target[:, j]
        m = m - ata_inv @ one * (one @ m - 1.0) / (one @ ata_inv @ one)
        rows.append(m)
    return np.array(rows)


def colour_matrix(cam: Camera, wavelengths_nm, illuminant) -> np.ndarray:
    """(3, channels): the sensor's white-balanced channels → linear sRGB."""
    if cam.ideal:
        return np.asarray(_colour._srgb().to_rgb, dtype=float)
    if cam.sensor.kind == "mono":
        return np.ones((3, 1))
    import json

    from thinsection.illuminants import as_table

    key = json.dumps(as_table(illuminant), sort_keys=True, default=str)
    return _ccm(cam.sensor.name, tuple(float(w) for w in np.asarray(wavelengths_nm)), key)


def _gains(cam: Camera, reference: np.ndarray) -> np.ndarray:
    n = _neutral(cam)
    ref = cam.sensor.reference
    with np.errstate(divide="ignore", invalid="ignore"):
        g = (reference[ref] / reference) * (n / n[ref])
    return np.where(np.isfinite(g) & (g > 0), g, 1.0)


def _jpeg(rgb: np.ndarray, quality: int) -> np.ndarray:
    from PIL import Image as PILImage

    buf = _stdio.BytesIO()
    PILImage.fromarray(rgb).save(buf, format="JPEG", quality=int(quality), subsampling=2, optimize=False)
    buf.seek(0)
    return np.asarray(PILImage.open(buf).convert("RGB"))


# --- the frame -----------------------------------------------------------------------------


class Frame:
    """What the camera recorded: ``.rgb`` (uint8, h × w × 3, tone-encoded, after JPEG),
    ``.raw`` (DN, uint16, h × w × channels; None for the ideal film), ``.signal`` (the
    developed linear channels before the colour matrix, float32), ``.metadata``."""

    def __init__(self, rgb: np.ndarray, raw: np.ndarray | None, signal: np.ndarray, metadata: dict) -> None:
        self.rgb, self.raw, self.signal, self.metadata = rgb, raw, signal, metadata
        for a in (rgb, raw, signal):
            if a is not None:
                a.setflags(write=False)

    def save(self, path: str | os.PathLike) -> Path:
        """``.png`` (rgb, metadata in text chunks), ``.npy`` (raw DN, or the ideal film's
        developed XYZ), ``.json`` (metadata); atomically."""
        from thinsection import files as _files

        p = Path(path)
        ext = p.suffix.lower()
        if ext == ".png":
            _files.write_png(p, self.rgb, self.metadata)
        elif ext == ".npy":
            _files.write_npy(p, self.raw if self.raw is not None else np.asarray(self.signal, dtype=np.float32))
        elif ext == ".json":
            _files.write_json(p, self.metadata)
        else:
            raise ValueError(f"{p}: a camera frame is saved as .png, .npy or .json, not {ext or '(none)'!r}")
        return p


def _window(scene: Scene) -> tuple[int, int, int, int]:
    f = scene["film"]
    if "window_x" in f:
        return f["window_x"], f["window_y"], f["window_width"], f["window_height"]
    return 0, 0, f["width"], f["height"]


def _grow(crop: tuple[int, int, int, int], n: int, film: tuple[int, int]) -> tuple[int, int, int, int]:
    """A window grown by ``n`` pixels on every side, within the film."""
    x, y, w, h = crop
    x0, y0 = max(0, x - n), max(0, y - n)
    return x0, y0, min(film[0], x + w + n) - x0, min(film[1], y + h + n) - y0


_CFA = {"RGGB": np.array([[0, 1], [1, 2]])}
"""Channel of each pixel of a 2 × 2 cell of a filter array, by (row, column) parity."""


def _cfa(pattern: str, crop: tuple[int, int, int, int]) -> np.ndarray:
    """(h, w) channel index of each pixel of the crop (the phase anchored on the film)."""
    x, y, w, h = crop
    cell = _CFA[pattern]
    return cell[(np.arange(y, y + h) % 2)[:, None], (np.arange(x, x + w) % 2)[None, :]]


def _demosaic(mosaic: np.ndarray, cfa: np.ndarray, channels: int) -> np.ndarray:
    """Bilinear demosaicing: each channel is the normalised 3 × 3 convolution of its own
    pixels (weights 4 at the centre, 2 at the sides, 1 at the corners; 0 at the corners for
    green, whose pixels touch diagonally), so its own pixels keep their value and the others
    take the mean of their nearest own neighbours. Edges mirrored (``reflect``, which keeps
    the mosaic's parity, so that every pixel's own weights add up to 4)."""
    p = np.pad(mosaic, 1, mode="reflect")
    q = np.pad(cfa, 1, mode="reflect")
    out = np.empty((*mosaic.shape, channels))
    for c in range(channels):
        own = q == c
        v = np.where(own, p, 0.0)
        if own.mean() > 0.4:  # green: the cross
            r = 4 * v[1:-1, 1:-1] + v[:-2, 1:-1] + v[2:, 1:-1] + v[1:-1, :-2] + v[1:-1, 2:]
        else:  # red, blue: [1 2 1] ⊗ [1 2 1]
            t = v[:, :-2] + 2 * v[:, 1:-1] + v[:, 2:]
            r = t[:-2] + 2 * t[1:-1] + t[2:]
        out[..., c] = r * 0.25
    return out


def _with_window(scene: Scene, window: tuple[int, int, int, int]) -> Scene:
    """The scene through a film window (none when it is the whole film). A window on a
    scene that has one is the core's quick update (the scene is not read again)."""
    f = scene["film"]
    if "window_x" in f and window != (0, 0, f["width"], f["height"]):
        return scene.replace(**dict(zip(("window_x", "window_y", "window_width", "window_height"), window)))
    d = scene.to_dict()
    f = d["film"]
    for k in ("window_x", "window_y", "window_width", "window_height"):
        f.pop(k, None)
    if window != (0, 0, f["width"], f["height"]):
        f.update(zip(("window_x", "window_y", "window_width", "window_height"), window))
    return Scene.from_dict(d)


def render_region(scene: Scene, cam: Camera) -> tuple[tuple[int, int, int, int], int]:
    """The film window to render for the scene's window: the PSF blocks covering it and
    their halo, within the film; and the halo."""
    f = scene["film"]
    fw, fh = f["width"], f["height"]
    x, y, w, h = _grow(_window(scene), 1 if cam.sensor.mosaic else 0, (fw, fh))
    r = psf_halo(scene, cam)
    if r == 0:
        return (x, y, w, h), 0
    bx = _psf.blocks(x, x + w, fw)
    by = _psf.blocks(y, y + h, fh)
    x0, x1 = max(0, bx[0][0] - r), min(fw, bx[-1][1] + r)
    y0, y1 = max(0, by[0][0] - r), min(fh, by[-1][1] + r)
    return (x0, y0, x1 - x0, y1 - y0), r


def capture(scene: Scene, *, frame: int = 0, threads: int | None = None, progress: Any = False) -> Frame:
    """Renders the scene (its window and the PSF's halo) and records it with its camera.
    ``frame`` numbers the exposure: the temporal noise differs between frames, the
    fixed-pattern noise does not. CameraError without a ``[camera]`` table."""
    from thinsection.render import render

    cam = camera_of(scene)
    if cam is None:
        raise CameraError("the scene has no [camera] table (docs/camera.md)")
    (rx, ry, rw, rh), _ = render_region(scene, cam)
    crop = _window(scene)
    target = scene if (rx, ry, rw, rh) == crop else _with_window(scene, (rx, ry, rw, rh))
    image = render(target, threads=threads, progress=progress)
    return develop(image, scene, cam, region=(rx, ry), crop=crop, frame=frame)


def _metadata(cam: Camera, meta_psf: dict, pixel_um: float, frame: int) -> dict[str, Any]:
    """The frame's ``camera`` metadata that the settings give (the exposure's is added)."""
    meta: dict[str, Any] = {
        "sensor": cam.sensor.name,
        "sensor_source": cam.sensor.source,
        "parameters_source": cam.sensor.parameters_source,
        "white_balance": cam.white_balance,
        "tone": cam.tone,
        "jpeg_quality": cam.jpeg_quality,
        "vignetting": {"corner": cam.vignetting, "profile": "cos⁴ of the field angle: 1/(1 + a²ρ²)²"},
        "psf": meta_psf,
        "um_per_pixel": pixel_um,
        "frame": int(frame),
        "seed": cam.seed,
        "model": "EMVA 1288 release 4.0 linear camera model (docs/camera.md)",
    }
    if cam.sensor.mosaic:
        meta["mosaic"] = {"pattern": cam.sensor.mosaic, "phase": "red at even film rows and columns"}
        meta["demosaicing"] = "bilinear (normalised 3 × 3 convolution per channel), edges mirrored"
    if cam.sensor.pixel_um is not None:
        meta["magnification"] = cam.magnification if cam.magnification is not None else cam.sensor.pixel_um / pixel_um
    return meta


def _to_rgb(balanced: np.ndarray, m: np.ndarray, cam: Camera, clip: str) -> np.ndarray:
    """(h, w, 3) uint8 of the balanced channels: the colour matrix, ``display.clip``, the
    tone curve, 8 bits; pixel by pixel, so in bands of rows on the cores' threads."""
    rgb = np.empty((*balanced.shape[:2], 3), dtype=np.uint8)
    lin = balanced @ m.T  # one product: the BLAS has threads of its own
    if not cam.ideal:
        lin = lin.astype(np.float32)  # 8-bit output: single precision suffices (the ideal film keeps float64)

    def band(j0: int, j1: int) -> None:
        clipped = _colour._clip_linear(lin[j0:j1], clip)
        encoded = _colour._srgb_encode(clipped) if cam.tone == "srgb" else clipped
        rgb[j0:j1] = _colour.srgb_to_uint8(encoded)

    _psf.in_parallel(band, _psf.bands(balanced.shape[0]))
    return rgb


def develop(
    image: Any,
    scene: Scene,
    cam: Camera | None = None,
    *,
    region: tuple[int, int] = (0, 0),
    crop: tuple[int, int, int, int] | None = None,
    frame: int = 0,
    blank: np.ndarray | None = None,
) -> Frame:
    """Records a rendered image (:class:`thinsection.Image` with spectra, of the film window
    at ``region``) with the camera; ``crop`` (film coordinates, default the image) is the
    part returned. ``blank``: the blank field's transmittance (default rendered)."""
    cam = cam or camera_of(scene)
    if cam is None:
        raise CameraError("the scene has no [camera] table (docs/camera.md)")
    if not image.has_spectral:
        raise CameraError("the camera needs the spectral image: render with spectral=True")
    f = scene["film"]
    film = (int(f["width"]), int(f["height"]))
    h, w = image.height, image.width
    crop = crop or (region[0], region[1], w, h)
    # A mosaic is demosaiced from each pixel's neighbours: the work region has a pixel more.
    out_crop = crop
    crop = _grow(crop, 1 if cam.sensor.mosaic else 0, film)
    cx, cy, cw, ch = crop
    if not (region[0] <= cx and region[1] <= cy and cx + cw <= region[0] + w and cy + ch <= region[1] + h):
        raise CameraError(f"develop: the image (at {region}, {w} × {h}) does not cover the pixels {crop} needs")
    wl = image.wavelengths_nm
    ill = scene.illuminant
    weights = channel_weights(cam, wl, ill)
    pixel_um = f["field_of_view_um"] / f["width"]
    meta_psf: dict[str, Any] = {"model": "none"}
    blurred = False
    if cam.psf == "airy" and not scene.conoscopic:
        ks, r, negligible = _psf.kernels(scene["microscope"]["na"], wl, pixel_um)
        meta_psf = {
            "model": "Airy, incoherent, NA microscope.na, per wavelength, sampled per pixel, truncated at 4 λ/NA",
            "na": scene["microscope"]["na"],
            "radius_px": r,
            "edges": "mirrored (numpy reflect)",
        }
        if negligible:
            meta_psf["applied"] = "no: the centre pixel holds ≥ 99.9 % of the PSF at every wavelength"
        else:
            meta_psf["applied"] = "yes"
            basis = _psf.kernel_basis(
                float(scene["microscope"]["na"]), tuple(float(w) for w in wl), float(pixel_um), weights.shape[1]
            )
            meta_psf["rank"] = int(basis[0].shape[0])
            signal = _psf.blurred_signal(image.spectral, region, film, crop, weights, basis)
            blurred = True
    if not blurred:
        sub = image.spectral[cy - region[1] : cy - region[1] + ch, cx - region[0] : cx - region[0] + cw]
        if cam.ideal:
            signal = _colour.spectral_to_xyz(sub.astype(np.float64), wl, ill)
        else:  # float32 products, float64 from here on
            signal = (sub @ weights.astype(np.float32)).astype(np.float64)
    vig = vignetting_profile(cam.vignetting, film, crop)
    if vig is not None:
        signal = signal * vig[..., None]
    if cam.white_balance == "blank" or (not cam.ideal and cam.exposure_ms is None):
        t_blank = blank if blank is not None else blank_transmittance(scene)
        blank_signal = _colour.spectral_to_xyz(t_blank, wl, ill) if cam.ideal else np.asarray(t_blank, float) @ weights
    else:
        blank_signal = None
    meta = _metadata(cam, meta_psf, pixel_um, frame)
    raw = None
    if cam.ideal:
        level = signal * scene.exposure
        ref_level = None if blank_signal is None else blank_signal * scene.exposure
        meta["exposure"] = scene.exposure
    else:
        t_ms = cam.exposure_ms
        if t_ms is None:
            brightest = float(np.max(blank_signal)) if blank_signal is not None else 0.0
            if not brightest > 0:
                raise CameraError("camera.exposure_ms = 'auto': the blank field is dark; give exposure_ms")
            t_ms = AUTO_LEVEL * cam.saturation_e / (cam.photons_per_ms * brightest)
        mean_e = t_ms * cam.photons_per_ms * signal
        inner = (
            slice(out_crop[1] - cy, out_crop[1] - cy + out_crop[3]),
            slice(out_crop[0] - cx, out_crop[0] - cx + out_crop[2]),
        )
        if cam.sensor.mosaic:  # one filter per pixel: the mosaic is what the sensor records
            cfa = _cfa(cam.sensor.mosaic, crop)
            work_dn, work_sat = expose(
                np.take_along_axis(mean_e, cfa[..., None], axis=-1), cam, t_ms, film[0], crop, frame
            )
        else:
            work_dn, work_sat = expose(mean_e, cam, t_ms, film[0], crop, frame)
        raw, sat = work_dn[inner], work_sat[inner]
        frac = float(sat.mean())
        if frac > SATURATION_WARNING:
            warnings.warn(
                f"camera: {frac:.1%} of the pixel channels are saturated (exposure {t_ms:.4g} ms, "
                f"{cam.photons_per_ms:g} photons/ms); lower camera.exposure_ms or photons_per_ms",
                SaturationWarning,
                stacklevel=2,
            )
        full_scale = cam.dn_max - cam.black_level_dn
        if cam.sensor.mosaic:
            work = (work_dn[..., 0].astype(np.float64) - cam.black_level_dn) / full_scale
            level = _demosaic(work, cfa, signal.shape[-1])[inner]
        else:
            level = (raw.astype(np.float64) - cam.black_level_dn) / full_scale
        ref_level = None
        if blank_signal is not None:
            ref_level = t_ms * cam.photons_per_ms * blank_signal * cam.system_gain / full_scale
        meta.update(
            exposure_ms=t_ms,
            exposure_rule="auto: the blank field's brightest channel at 80 % of saturation"
            if cam.exposure_ms is None
            else "given",
            photons_per_ms=cam.photons_per_ms,
            photons_rule="photons per pixel per ms of the lamp seen directly, spread as its photons S(λ)·λ",
            gain_dn_per_e=cam.system_gain,
            full_well_e=cam.full_well_e,
            saturation_e=cam.saturation_e,
            read_noise_e=cam.read_noise_e,
            dark_current_e_per_s=cam.dark_current_e_per_s,
            prnu_percent=cam.prnu_percent,
            dsnu_e=cam.dsnu_e,
            bit_depth=cam.bit_depth,
            black_level_dn=cam.black_level_dn,
            saturated_fraction=frac,
        )
    if cam.white_balance == "blank":
        assert ref_level is not None
        gains = _gains(cam, ref_level)
    elif cam.white_balance == "grey":
        gains = _gains(cam, level.reshape(-1, level.shape[-1]).mean(axis=0))
    else:
        gains = np.ones(level.shape[-1])
    meta["white_balance_gains"] = [float(g) for g in gains]
    balanced = level * gains
    m = colour_matrix(cam, wl, ill)
    meta["colour_matrix"] = [[float(x) for x in row] for row in m]
    rgb = _to_rgb(balanced, m, cam, scene["display"]["clip"])
    if cam.jpeg_quality is not None:
        rgb = _jpeg(rgb, cam.jpeg_quality)
    metadata = {k: v for k, v in image.metadata.items() if k != "colour"}
    metadata.update(width=out_crop[2], height=out_crop[3], colour=dict(image.metadata.get("colour", {})), camera=meta)
    metadata["scene"] = scene.to_toml()
    return Frame(rgb, raw, np.asarray(balanced, dtype=np.float32), metadata)


def with_camera(scene: Scene, **keys: Any) -> Scene:
    """The scene with ``[camera]`` keys set (a table is created)."""
    cur = scene["camera"] if "camera" in scene else {}
    return scene.replace(camera={**cur, **keys})


__all__ += ["blank_scene", "blank_transmittance", "channel_weights", "colour_matrix", "expose", "with_camera"]
