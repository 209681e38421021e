"""The objective's image and the illumination's falloff, for :mod:`thinsection.camera`
(``docs/camera.md``, steps 1 and 3): the diffraction-limited (Airy) point-spread function
per wavelength, its convolution with the spectral image by FFT in blocks anchored on the
whole film's grid, and the cos⁴ vignetting profile; and the bands of rows that the
camera's pixel-by-pixel work runs in on the cores' threads.

The Airy intensity PSF of an aberration-free objective in incoherent imaging:
``I(v) ∝ [2 J₁(v)/v]²``, ``v = 2π NA r/λ`` (Born & Wolf, *Principles of Optics*, 7th ed.,
§8.5.2, 1999).
"""

from __future__ import annotations

import math
import os
from functools import lru_cache

import numpy as np

__all__ = [
    "PSF_BLOCK",
    "PSF_NEGLIGIBLE",
    "PSF_RANK_TOLERANCE",
    "PSF_V_MAX",
    "airy_kernel",
    "blocks",
    "bands",
    "blurred_signal",
    "cores",
    "in_parallel",
    "kernel_basis",
    "kernels",
    "vignetting_profile",
]

PSF_BLOCK = 512
"""Side of the PSF's FFT blocks (pixels), anchored on the whole film's grid."""

PSF_V_MAX = 8 * math.pi
"""The Airy kernel's radius in v = 2π NA r/λ (4 λ/NA: 97.5 % of the energy)."""

PSF_NEGLIGIBLE = 0.999
"""The blur is skipped when the kernel's centre pixel holds this fraction at every λ."""


@lru_cache(maxsize=256)
def airy_kernel(na: float, wavelength_nm: float, pixel_um: float) -> np.ndarray:
    """The Airy intensity PSF of an aberration-free objective of numerical aperture ``na``
    at one wavelength, sampled at the film's pixel offsets (``pixel_um`` apart: the
    rendered pixels already average the image over their area), truncated at v = 8π and
    normalised to add up to 1; odd square array, centre in the middle."""
    from scipy.special import j1

    lam_um = wavelength_nm / 1000.0
    radius_um = PSF_V_MAX * lam_um / (2 * math.pi * na)
    r = max(1, math.ceil(radius_um / pixel_um))
    x = np.arange(-r, r + 1, dtype=float) * pixel_um
    v = 2 * math.pi * na * np.hypot(x[:, None], x[None, :]) / lam_um
    safe = np.where(v > 1e-9, v, 1.0)
    k = np.where(v > 1e-9, (2 * j1(safe) / safe) ** 2, 1.0)
    k[v > PSF_V_MAX] = 0.0
    return k / k.sum()


def kernels(na: float, wl: np.ndarray, pixel_um: float) -> tuple[list[np.ndarray], int, bool]:
    """Kernels per wavelength, their common radius, and whether the blur is negligible."""
    ks = [airy_kernel(float(na), float(w), float(pixel_um)) for w in wl]
    negligible = all(k[k.shape[0] // 2, k.shape[1] // 2] >= PSF_NEGLIGIBLE for k in ks)
    return ks, max(k.shape[0] // 2 for k in ks), negligible


def blocks(x0: int, x1: int, n: int) -> list[tuple[int, int]]:
    """The PSF blocks (start, stop) of the film's grid (side ``n``) covering [x0, x1)."""
    b0 = (x0 // PSF_BLOCK) * PSF_BLOCK
    return [(b, min(b + PSF_BLOCK, n)) for b in range(b0, x1, PSF_BLOCK)]


def _reflect(idx: np.ndarray, n: int) -> np.ndarray:
    """Indices mirrored into [0, n) (the edge pixel not repeated)."""
    if n == 1:
        return np.zeros_like(idx)
    period = 2 * (n - 1)
    m = np.mod(idx, period)
    return np.where(m < n, m, period - m)


PSF_RANK_TOLERANCE = 1e-5
"""The kernels of all wavelengths are expanded in the fewest singular vectors of their
stack whose residual is at most this fraction of the stack's norm (Frobenius)."""


@lru_cache(maxsize=32)
def kernel_basis(
    na: float, wl: tuple[float, ...], pixel_um: float, channels: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """(basis (R, 2r+1, 2r+1), coefficients (N, R), r): ``Kᵢ ≈ Σⱼ cᵢⱼ Bⱼ`` to
    :data:`PSF_RANK_TOLERANCE`; the kernels themselves (R = N) when R × ``channels``
    transforms would not be at most half of N."""
    ks = [airy_kernel(na, w, pixel_um) for w in wl]
    r = max(k.shape[0] // 2 for k in ks)
    stack = np.zeros((len(ks), 2 * r + 1, 2 * r + 1))
    for i, k in enumerate(ks):
        kr = k.shape[0] // 2
        stack[i, r - kr : r + kr + 1, r - kr : r + kr + 1] = k
    flat = stack.reshape(len(ks), -1)
    u, sv, vt = np.linalg.svd(flat, full_matrices=False)
    tail = np.sqrt(np.concatenate([np.cumsum((sv**2)[::-1])[::-1], [0.0]]))
    rank = int(np.nonzero(tail <= PSF_RANK_TOLERANCE * tail[0])[0][0])
    if 2 * rank * channels > len(ks):  # the mixing costs a product per pixel too
        return stack, np.eye(len(ks)), r
    return vt[:rank].reshape(rank, 2 * r + 1, 2 * r + 1), u[:, :rank] * sv[:rank], r


def _wrapped(kernels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Kernels (K, 2r+1, 2r+1) placed with their centre at (0, 0) of an FFT grid."""
    r = kernels.shape[1] // 2
    p = np.zeros((kernels.shape[0], *shape))
    p[:, : r + 1, : r + 1] = kernels[:, r:, r:]
    p[:, : r + 1, -r:] = kernels[:, r:, :r]
    p[:, -r:, : r + 1] = kernels[:, :r, r:]
    p[:, -r:, -r:] = kernels[:, :r, :r]
    return p


CHUNK = 8
"""Wavelengths (or basis planes) transformed together: their spectra are multiplied and
summed into the channels before the next ones, so a block's transforms never sit in
memory all at once."""


def cores() -> int:
    """Cores this process may run on (the FFTs' and the camera's threads)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


_SPECTRA: dict[tuple[bytes, tuple[int, int]], np.ndarray] = {}
"""The kernels' transforms by (the kernels' digest, FFT shape), across calls (a scan's
tiles, a protocol's images share them); the last few kept."""


def _kernel_spectra(kern: np.ndarray, shape: tuple[int, int], workers: int) -> np.ndarray:
    """rfft2 of the kernels (K, 2r+1, 2r+1) wrapped on an FFT grid of ``shape``, single
    precision (the same values whichever call computes them)."""
    import hashlib

    import scipy.fft as sfft

    key = (hashlib.sha256(np.ascontiguousarray(kern).tobytes()).digest(), shape)
    got = _SPECTRA.get(key)
    if got is None:
        got = sfft.rfft2(_wrapped(kern, shape).astype(np.float32), axes=(1, 2), workers=workers)
        got.setflags(write=False)
        while len(_SPECTRA) >= 4:
            _SPECTRA.pop(next(iter(_SPECTRA)))
        _SPECTRA[key] = got
    return got


def _planes(
    spectral: np.ndarray, ys: np.ndarray, xs: np.ndarray, mix: np.ndarray | None, shape: tuple[int, int], workers: int
) -> np.ndarray:
    """The block's planes on the FFT grid, (P, *shape), zero beyond the block: the
    wavelengths of the spectral image's rows ``ys`` and columns ``xs`` (P = N), gathered
    and transposed a row at a time (a row's spectra fit in the cache) in bands of rows on
    ``workers`` threads; or their mixtures ``@ mix`` (one matrix product)."""
    n = spectral.shape[2] if mix is None else mix.shape[1]
    out = np.zeros((n, *shape), dtype=np.float32)
    if mix is not None:
        mixed = spectral[np.ix_(ys, xs)].reshape(-1, spectral.shape[2]) @ mix
        out[:, : len(ys), : len(xs)] = mixed.T.reshape(n, len(ys), len(xs))
        return out

    def rows(j0: int, j1: int) -> None:
        for j in range(j0, j1):
            out[:, j, : len(xs)] = spectral[ys[j], xs].T

    edges = [round(i * len(ys) / workers) for i in range(workers + 1)]
    _threads(rows, list(zip(edges[:-1], edges[1:])), workers)
    return out


BAND_ROWS = 64
"""The fewest rows of a band of the camera's work on threads."""


def bands(h: int, channels: int = 1) -> list[tuple[int, int]]:
    """Bands of rows [j0, j1) covering h rows: enough for every core (with ``channels``
    tasks per band), at least :data:`BAND_ROWS` rows each."""
    n = max(1, min(-(-cores() // channels), h // BAND_ROWS))
    edges = [round(i * h / n) for i in range(n + 1)]
    return list(zip(edges[:-1], edges[1:]))


def in_parallel(fn, tasks: list[tuple]) -> None:
    """``fn(*t)`` for every task, on the cores' threads."""
    _threads(fn, tasks, cores())


def _threads(fn, tasks: list[tuple], workers: int) -> list:
    """``[fn(*t) for t in tasks]``, on up to ``workers`` threads (numpy and the FFTs release
    the GIL), the results in the tasks' order."""
    if workers <= 1 or len(tasks) <= 1:
        return [fn(*t) for t in tasks]
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
        return [f.result() for f in [pool.submit(fn, *t) for t in tasks]]


def _blur_block(planes: np.ndarray, kf: np.ndarray, wt: np.ndarray, low: bool, workers: int) -> np.ndarray:
    """The channels' spectra (C, fy, fx) of a block's planes: each chunk of
    :data:`CHUNK` planes transformed, multiplied by its kernels and added into the channels
    (on the threads; elementwise, no matrix products, which would contend with the BLAS's
    own threads), the chunks' sums then added in their order, so the result does not
    depend on the threads."""
    import scipy.fft as sfft

    nc = wt.shape[0]

    def chunk(p0: int, p1: int) -> np.ndarray:
        spec = sfft.rfft2(planes[p0:p1], axes=(1, 2), workers=1)
        acc = np.zeros((nc, *spec.shape[1:]), dtype=np.complex64)
        if low:  # plane j·C + c is blurred by Bⱼ into channel c
            for q in range(p0, p1):
                j, c = divmod(q, nc)
                acc[c] += spec[q - p0] * kf[j]
        else:  # each wavelength blurred by its kernel, added to the channels with its weights
            spec *= kf[p0:p1]
            for q in range(p0, p1):
                for c in range(nc):
                    acc[c] += wt[c, q] * spec[q - p0]
        return acc

    n = planes.shape[0]
    parts = _threads(chunk, [(p0, min(p0 + CHUNK, n)) for p0 in range(0, n, CHUNK)], workers)
    acc = parts[0]
    for part in parts[1:]:
        acc += part
    return acc


def blurred_signal(
    spectral: np.ndarray,
    region: tuple[int, int],
    film: tuple[int, int],
    crop: tuple[int, int, int, int],
    weights: np.ndarray,
    basis: tuple[np.ndarray, np.ndarray, int],
    workers: int | None = None,
) -> np.ndarray:
    """``Σᵢ wᵢ (Kᵢ ∗ Tᵢ)`` on the crop (film coordinates x, y, w, h), by blocks, with the
    kernels in their basis: ``Σⱼ Bⱼ ∗ (Σᵢ cᵢⱼ wᵢ Tᵢ)`` (single-precision FFTs on
    ``workers`` threads, default every core; the result does not depend on them)."""
    import scipy.fft as sfft

    kern, coeff, r = basis
    rank, nc = kern.shape[0], weights.shape[1]
    rx0, ry0 = region
    fw, fh = film
    cx, cy, cw, ch = crop
    workers = workers or cores()
    out = np.empty((ch, cw, nc))
    low = rank < coeff.shape[0]
    # Low rank: the planes to transform are mixtures (N, R·C) of the wavelengths, plane
    # j·C + c blurred by Bⱼ into channel c; full rank: the wavelengths themselves, each
    # blurred by its own kernel and added to the channels with the weights.
    mix = (coeff[:, :, None] * weights[:, None, :]).reshape(coeff.shape[0], rank * nc).astype(np.float32)
    wt = np.ascontiguousarray(weights.T).astype(np.float32)  # (C, N)
    for by0, by1 in blocks(cy, cy + ch, fh):
        ys = _reflect(np.arange(by0 - r, by1 + r), fh) - ry0
        for bx0, bx1 in blocks(cx, cx + cw, fw):
            xs = _reflect(np.arange(bx0 - r, bx1 + r), fw) - rx0
            bh, bw = len(ys), len(xs)
            shape = (sfft.next_fast_len(bh, real=True), sfft.next_fast_len(bw, real=True))
            kf = _kernel_spectra(kern, shape, workers)
            planes = _planes(spectral, ys, xs, mix if low else None, shape, workers)
            acc = _blur_block(planes, kf, wt, low, workers)
            conv = sfft.irfft2(acc, s=shape, axes=(1, 2), workers=workers)[:, r : r + by1 - by0, r : r + bx1 - bx0]
            # The part of the block inside the crop.
            y0, y1 = max(by0, cy), min(by1, cy + ch)
            x0, x1 = max(bx0, cx), min(bx1, cx + cw)
            out[y0 - cy : y1 - cy, x0 - cx : x1 - cx] = np.moveaxis(
                conv[:, y0 - by0 : y1 - by0, x0 - bx0 : x1 - bx0], 0, -1
            )
    return out


def vignetting_profile(corner: float, film: tuple[int, int], crop: tuple[int, int, int, int]) -> np.ndarray | None:
    """(h, w) relative illumination of the crop (film coordinates): ``1/(1 + a²ρ²)²`` with
    ``V(corner) = corner``; None for 1 (none)."""
    if corner >= 1.0:
        return None
    fw, fh = film
    cx, cy, cw, ch = crop
    a2 = corner**-0.5 - 1.0
    half_diag = 0.5 * math.hypot(fw, fh)
    y = (np.arange(cy, cy + ch) + 0.5 - fh / 2) / half_diag
    x = (np.arange(cx, cx + cw) + 0.5 - fw / 2) / half_diag
    rho2 = y[:, None] ** 2 + x[None, :] ** 2
    return 1.0 / (1.0 + a2 * rho2) ** 2
