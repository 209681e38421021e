"""Latency for interactive use (issue 14): how long a microscope that re-renders on
every change waits for a first preview and for a converged frame.

Per scene (``fig5_vertical``: the paper's Fig. 5 conoscopic figure, uniaxial;
``muscovite_bxa``: a biaxial Bxa figure; both on a 256 × 256 film) and per thread
count (2 and 1), in this process (the extension already imported, as in a viewer):

- the reference: ``analytic`` with supersample :data:`REFERENCE_SS` (the pixel average
  the estimators converge to), untimed;
- **preview**: ``coherent`` with all wavelengths, one ray per lit pixel, on a film of
  a quarter of the side (64 × 64 for 256 × 256), upscaled by the viewer; its mean
  ΔE00 is against the reference averaged over 4 × 4 blocks, which is exactly the
  coarse pixels' average;
- **first full frame**: the same at full resolution, one ray per lit pixel;
- **converged**: the first render (from scratch, fresh renderer) whose mean ΔE00
  against the reference is below 1: ``coherent`` at 1, 2, 4, … rays per lit pixel,
  and ``analytic`` at supersample 1 (pixel centres) and 2; the faster of the two.

Besides, :func:`cost`: the cost of a λ-sample of conoscopy (Fig. 5) and of a biaxial
figure against orthoscopy (the Fig. 6 wedge), each on its own film, ``coherent`` with all
wavelengths, interleaved rounds in this process, and the 1 → 2 thread speedups.

Times are wall seconds of construction + passes + image assembly (``bench.worker.
render_once``), the median of :data:`REPEATS` renders. ΔE00: ``bench.run.PaperMetric``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence

import numpy as np

from . import suite
from .measure import cpu_snapshot, other_cpu_cores

__all__ = ["DEFINITION", "PREVIEW_TARGET_S", "CONVERGED_TARGET_S", "cost", "measure"]

#: Targets (issue 14), on 2 cores: a 256² conoscopic preview, and the converged figure.
PREVIEW_TARGET_S = 0.1
CONVERGED_TARGET_S = 1.0
REFERENCE_SS = 4
PREVIEW_DIVISOR = 4
REPEATS = 3
SCENES = ("fig5_vertical", "muscovite_bxa")
THRESHOLD = 1.0

DEFINITION = (
    "latency (issue 14): wall seconds (construction + passes + image, median of 3 renders in one warm process) of a"
    f" preview (coherent, all λ, 1 ray per lit pixel, film side / {PREVIEW_DIVISOR}; its ΔE00 against the reference"
    " averaged over the same blocks), of a first full frame (the same at full size), and of the first render from"
    f" scratch whose mean ΔE00 against analytic supersample {REFERENCE_SS} is < 1 (coherent at 1, 2, 4, … rays per"
    f" lit pixel, analytic at supersample 1, 2; the faster). Targets on 2 cores at 256²: preview ≤ {PREVIEW_TARGET_S:g} s,"
    f" converged ≤ {CONVERGED_TARGET_S:g} s"
)


def _timed(scene, threads: int, repeats: int):
    from .worker import render_once

    runs = [render_once(scene, threads) for _ in range(repeats)]
    walls = [r[2]["wall_s"] for r in runs]
    k = sorted(range(repeats), key=lambda i: walls[i])[repeats // 2]
    return runs[k][0], runs[k][1], {"wall_s": walls[k], "wall_s_all": walls, "stats": runs[k][2]["stats"]}


def _blocks(img: np.ndarray, f: int) -> np.ndarray:
    h, w, n = img.shape
    return img[: h - h % f, : w - w % f].reshape(h // f, f, w // f, f, n).mean(axis=(1, 3))


#: Cost per λ-sample: (scene, film) rendered by ``coherent`` with all wavelengths.
COST_SCENES = ("wedge", "fig5_vertical", "muscovite_bxa")
CONO_TARGET_RATIO = 3.0
SCALING_TARGET = 1.8


def cost(names: Sequence[str] | None = None, threads: Sequence[int] = (1, 2), *, rounds: int = 3,
         target_s: float = 1.0, log: Callable[[str], None] = lambda s: None) -> dict:
    """λ-samples per second per core of ``coherent`` (all wavelengths) for each scene on
    its own film, each thread count: a calibration render, then ``rounds`` interleaved
    rounds (every scene × threads once per round, the order rotated), median. Ratios:
    conoscopy (Fig. 5) and the biaxial figure against orthoscopy (the wedge), per
    λ-sample on 1 thread, and the 1 → 2 thread speedup of each."""
    from .worker import render_once

    names = names or COST_SCENES
    cells = [(n, t) for n in names for t in threads]
    sized = {}
    for n, t in cells:
        sc = suite.load(n)
        lit = int(sc.lit_pixels)
        probe = suite.with_render(sc, "coherent_all", lit)
        _, _, info = render_once(probe, t)
        rays = max(lit, int(lit * target_s / max(info["wall_s"], 1e-6)))
        sized[(n, t)] = suite.with_render(sc, "coherent_all", rays)
    rates: dict = {c: [] for c in cells}
    load0 = os.getloadavg()
    for k in range(rounds):
        for n, t in cells[k % len(cells):] + cells[:k % len(cells)]:
            _, _, info = render_once(sized[(n, t)], t)
            rates[(n, t)].append(info["stats"]["wavelength_samples"] / info["wall_s"] / t)
    med = {f"{n}/{t}": float(np.median(v)) for (n, t), v in rates.items()}
    for key, v in med.items():
        log(f"  {key}: {v / 1e6:.2f} M λ-samples/s/core")
    t1, t2 = min(threads), max(threads)
    ratios = {f"{n}_vs_wedge": med[f"wedge/{t1}"] / med[f"{n}/{t1}"] for n in names if n != "wedge"}
    speedup = {n: med[f"{n}/{t2}"] * t2 / (med[f"{n}/{t1}"] * t1) for n in names} if t2 != t1 else {}
    return {"rounds": rounds, "target_s": target_s, "threads": list(threads),
            "per_core": med, "per_core_all": {f"{n}/{t}": v for (n, t), v in rates.items()},
            "cost_vs_wedge": ratios, "speedup": speedup, "loadavg_before": list(load0), "loadavg_after": list(os.getloadavg()),
            "targets": {"conoscopy_vs_orthoscopy": CONO_TARGET_RATIO, "speedup_1_to_2": SCALING_TARGET}}


def measure(names: Sequence[str] | None = None, size: int = 256, threads: Sequence[int] = (2, 1), *,
            repeats: int = REPEATS, max_spp: int = 64, log: Callable[[str], None] = lambda s: None) -> dict:
    """Measures as in the module notes; returns the JSON section ``latency``."""
    from .run import PaperMetric

    names = names or SCENES
    started = time.strftime("%Y-%m-%d %H:%M:%S %z")
    load0, snap, t0 = os.getloadavg(), cpu_snapshot(), time.perf_counter()
    scenes: dict[str, dict] = {}
    for name in names:
        base = suite.load(name, size, size)
        ref, wl, ref_info = _timed(suite.with_render(base, "analytic", REFERENCE_SS), max(threads), 1)
        metric = PaperMetric(ref, wl)
        small = suite.load(name, size // PREVIEW_DIVISOR, size // PREVIEW_DIVISOR)
        small_metric = PaperMetric(_blocks(ref, PREVIEW_DIVISOR), wl)
        lit, lit_small = int(base.lit_pixels), int(small.lit_pixels)
        entry: dict = {"title": base.title, "file": f"bench/scenes/{name}.toml", "film": [size, size], "lit_pixels": lit,
                       "reference": {"supersample": REFERENCE_SS, "wall_s": ref_info["wall_s"], "threads": max(threads)},
                       "threads": {}}
        for n in threads:
            row: dict = {}
            img, _, info = _timed(suite.with_render(small, "coherent_all", lit_small), n, repeats)
            row["preview"] = {**info, "film": [size // PREVIEW_DIVISOR] * 2, "delta_e00": small_metric(img)}
            img, _, info = _timed(suite.with_render(base, "coherent_all", lit), n, repeats)
            row["first_full_frame"] = {**info, "delta_e00": metric(img)}
            candidates = []
            for integ, amounts in (("analytic", [1, 2]), ("coherent_all", [s * lit for s in (1, 2, 4, 8, 16, 32, 64) if s <= max_spp])):
                curve = []
                for a in amounts:
                    img, _, info = _timed(suite.with_render(base, integ, a), n, 1 if a != amounts[0] else repeats)
                    d = metric(img)
                    curve.append({"amount": a, "wall_s": info["wall_s"], "delta_e00": d})
                    log(f"  {name} {n} thr {integ} {a}: {info['wall_s']:.3f} s, mean ΔE00 {d['mean']:.3f}")
                    if d["mean"] < THRESHOLD:
                        candidates.append({"integrator": integ, "amount": a, "wall_s": info["wall_s"], "delta_e00": d})
                        break
                row[f"curve_{integ}"] = curve
            row["converged"] = min(candidates, key=lambda c: c["wall_s"]) if candidates else None
            entry["threads"][str(n)] = row
            c = row["converged"]
            log(f"  {name} {n} thread(s): preview {row['preview']['wall_s'] * 1e3:.0f} ms (ΔE00 {row['preview']['delta_e00']['mean']:.2f}),"
                f" first frame {row['first_full_frame']['wall_s'] * 1e3:.0f} ms, converged "
                + (f"{c['wall_s'] * 1e3:.0f} ms ({c['integrator']} {c['amount']})" if c else "not reached"))
        scenes[name] = entry
    return {
        "started": started,
        "size": size,
        "threads": list(threads),
        "targets": {"preview_s": PREVIEW_TARGET_S, "converged_s": CONVERGED_TARGET_S},
        "scenes": scenes,
        "other_cpu_cores": other_cpu_cores(snap),
        "loadavg_before": list(load0),
        "loadavg_after": list(os.getloadavg()),
        "wall_s": time.perf_counter() - t0,
        "repeats": repeats,
    }
