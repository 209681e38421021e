//! The cells: a three-dimensional Laguerre (power) diagram of seeds bucketed in x and y,
//! and the fit of its weights to the cells' target volumes.

use super::{TILE, V3};
use crate::control::Part;
use crate::error::Result;
use rayon::prelude::*;

/// Voxels per cell of the coarse raster the weights are fitted on.
pub(super) const FIT_VOXELS_PER_CELL: f64 = 64.0;
pub(super) const FIT_MAX_ITERATIONS: usize = 24;
/// The fit stops when this fraction of the box's volume is in the wrong cells.
const FIT_TOLERANCE: f64 = 0.04;
/// Most voxels of the fit's raster.
const FIT_MAX_VOXELS: f64 = 8e6;
/// A three-dimensional power diagram of seeds, bucketed in x and y.
#[derive(Debug, Clone)]
pub(super) struct Cells {
    pub(super) seeds: Vec<V3>,
    /// Shifted so that the least is 0.
    pub(super) weights: Vec<f64>,
    pub(super) half: f64,
    pub(super) nb: usize,
    pub(super) b: f64,
    pub(super) start: Vec<usize>,
    pub(super) ids: Vec<u32>,
    pub(super) bucket_w: Vec<f64>,
    pub(super) max_w: f64,
}

impl Cells {
    pub(super) fn new(seeds: Vec<V3>, weights: &[f64], half: f64) -> Cells {
        let lo = weights.iter().copied().fold(f64::INFINITY, f64::min);
        let weights: Vec<f64> = weights.iter().map(|w| w - lo).collect();
        // Buckets of about one seed each in x, y (the seeds span a thin box in z).
        let nb = ((seeds.len() as f64).sqrt().floor() as usize).clamp(1, 4096);
        let l = 2.0 * half;
        let b = l / nb as f64;
        let (start, ids, bucket_w) = crate::rock::generate::bucket_seeds(seeds.iter().map(|s| [s.x + half, s.y + half]), &weights, nb, b);
        let max_w = weights.iter().copied().fold(0.0, f64::max);
        Cells { seeds, weights, half, nb, b, start, ids, bucket_w, max_w }
    }

    #[inline]
    pub(super) fn power(&self, i: u32, p: &V3) -> f64 {
        (p - self.seeds[i as usize]).norm_squared() - self.weights[i as usize]
    }

    /// The seeds that can be the least-power seed somewhere in the box
    /// `r` = [x0, x1, y0, y1, z0, z1], in increasing id (see the 2-D generator's
    /// `Diagram::candidates`: a seed is kept when its least power over the box does not
    /// exceed the least greatest power of any seed).
    pub(super) fn candidates(&self, r: &[f64; 6], out: &mut Vec<u32>) {
        out.clear();
        let mut found: Vec<(u32, f64)> = Vec::new();
        let (nb, b, h) = (self.nb as isize, self.b, self.half);
        let cell = |v: f64| (((v + h) / b).floor() as isize).clamp(0, nb - 1);
        let (bx0, bx1, by0, by1) = (cell(r[0]), cell(r[1]), cell(r[2]), cell(r[3]));
        let mut best_ub = f64::INFINITY;
        let gap = |lo: f64, hi: f64, a: f64, z: f64| (a - hi).max(lo - z).max(0.0);
        let scan = |i: isize, j: isize, best_ub: &mut f64, found: &mut Vec<(u32, f64)>| {
            let k = j as usize * self.nb + i as usize;
            let (x0, y0) = (i as f64 * b - h, j as f64 * b - h);
            let (dx, dy) = (gap(r[0], r[1], x0, x0 + b), gap(r[2], r[3], y0, y0 + b));
            if dx * dx + dy * dy - self.bucket_w[k] > *best_ub {
                return;
            }
            for &id in &self.ids[self.start[k]..self.start[k + 1]] {
                let s = self.seeds[id as usize];
                let w = self.weights[id as usize];
                let (nx, ny, nz) = (gap(r[0], r[1], s.x, s.x), gap(r[2], r[3], s.y, s.y), gap(r[4], r[5], s.z, s.z));
                let far = |a: f64, lo: f64, hi: f64| (a - lo).abs().max((a - hi).abs());
                let (fx, fy, fz) = (far(s.x, r[0], r[1]), far(s.y, r[2], r[3]), far(s.z, r[4], r[5]));
                let (lb, ub) = (nx * nx + ny * ny + nz * nz - w, fx * fx + fy * fy + fz * fz - w);
                *best_ub = best_ub.min(ub);
                if lb <= *best_ub {
                    found.push((id, lb));
                }
            }
        };
        for k in 0..=nb {
            let (i0, i1, j0, j1) = (bx0 - k, bx1 + k, by0 - k, by1 + k);
            for j in j0.max(0)..=j1.min(nb - 1) {
                if k == 0 || j == j0 || j == j1 {
                    for i in i0.max(0)..=i1.min(nb - 1) {
                        scan(i, j, &mut best_ub, &mut found);
                    }
                } else {
                    for i in [i0, i1] {
                        if i >= 0 && i < nb {
                            scan(i, j, &mut best_ub, &mut found);
                        }
                    }
                }
            }
            let edge = [
                r[0] - (i0 as f64 * b - h),
                ((i1 + 1) as f64 * b - h) - r[1],
                r[2] - (j0 as f64 * b - h),
                ((j1 + 1) as f64 * b - h) - r[3],
            ];
            let d = edge.iter().copied().fold(f64::INFINITY, f64::min);
            if d * d - self.max_w > best_ub || (i0 <= 0 && j0 <= 0 && i1 >= nb - 1 && j1 >= nb - 1) {
                break;
            }
        }
        out.extend(found.iter().filter(|&&(_, lb)| lb <= best_ub).map(|&(id, _)| id));
        out.sort_unstable();
    }

    /// The least-power seed at p among `candidates` (ties: the lowest id).
    #[inline]
    pub(super) fn argmin(&self, candidates: &[u32], p: &V3) -> u32 {
        let (mut best, mut best_id) = (f64::INFINITY, u32::MAX);
        for &id in candidates {
            let pw = self.power(id, p);
            if pw < best {
                best = pw;
                best_id = id;
            }
        }
        best_id
    }

    pub(super) fn nearest(&self, p: &V3) -> u32 {
        let mut c = Vec::new();
        self.candidates(&[p.x, p.x, p.y, p.y, p.z, p.z], &mut c);
        self.argmin(&c, p)
    }
}

/// Fits the weights giving each seed its target volume (µm³) in the box
/// [−half, half]² × [−hz, hz], on a coarse voxel raster: damped fixed-point steps
/// wᵢ += η (Vᵢ − vᵢ)/(πDᵢ/2), the growth of a round cell's volume with its weight
/// (its faces move by δw/(2D) each, over an area πD²).
pub(super) fn fit_weights(seeds: &[V3], targets: &[f64], half: f64, hz: f64, ctl: &Part) -> Result<Vec<f64>> {
    let n = seeds.len();
    let box_v = 8.0 * half * half * hz;
    let voxels = (n as f64 * FIT_VOXELS_PER_CELL).min(FIT_MAX_VOXELS);
    let h = (box_v / voxels).cbrt();
    let (nx, nz) = (((2.0 * half / h).ceil() as usize).max(1), ((2.0 * hz / h).ceil() as usize).max(1));
    let (hx, hzv) = (2.0 * half / nx as f64, 2.0 * hz / nz as f64);
    let vox = hx * hx * hzv;
    let diam: Vec<f64> = targets.iter().map(|v| (6.0 * v / std::f64::consts::PI).cbrt()).collect();
    let mut w: Vec<f64> = diam.iter().map(|d| 0.25 * d * d).collect();
    for _ in 0..FIT_MAX_ITERATIONS {
        ctl.check()?;
        let cells = Cells::new(seeds.to_vec(), &w, half);
        let counts: Vec<Vec<u32>> = (0..nz)
            .into_par_iter()
            .map(|k| {
                let z = -hz + (k as f64 + 0.5) * hzv;
                let mut local = vec![0u32; n];
                let mut cand = Vec::new();
                for j0 in (0..nx).step_by(TILE) {
                    for i0 in (0..nx).step_by(TILE) {
                        let (i1, j1) = ((i0 + TILE).min(nx) - 1, (j0 + TILE).min(nx) - 1);
                        let x = |i: usize| -half + (i as f64 + 0.5) * hx;
                        cells.candidates(&[x(i0), x(i1), x(j0), x(j1), z, z], &mut cand);
                        for j in j0..=j1 {
                            for i in i0..=i1 {
                                let id = if cand.len() == 1 { cand[0] } else { cells.argmin(&cand, &V3::new(x(i), x(j), z)) };
                                local[id as usize] += 1;
                            }
                        }
                    }
                }
                local
            })
            .collect();
        ctl.advance((nx * nx * nz) as u64 / 2);
        let mut volume = vec![0.0; n];
        for c in &counts {
            for (v, &k) in volume.iter_mut().zip(c) {
                *v += k as f64 * vox;
            }
        }
        let misfit = targets.iter().zip(&volume).map(|(t, v)| (t - v).abs()).sum::<f64>() / (2.0 * box_v);
        if misfit < FIT_TOLERANCE {
            break;
        }
        for i in 0..n {
            w[i] += 0.8 * (targets[i] - volume[i]) / (std::f64::consts::FRAC_PI_2 * diam[i]);
        }
    }
    Ok(w)
}
