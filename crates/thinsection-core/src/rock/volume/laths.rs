//! Laths (boxes on top of the cells) and twins (composition planes) of a volume rock, and
//! the placement of the laths against the modes.

use super::generator::LATHS3;
use super::{Volume, V3};
use crate::control::Part;
use crate::error::Result;
use crate::material::biaxial::bunge;
use crate::rock::generate::{normal, oriented, RockParams};
use crate::rock::{Labels, MAX_GRAINS};
use crate::sampler::{rng, uniform};

/// A lath: a box of half extents `half` along the orthonormal `axes` about `centre`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Lath {
    pub(super) centre: V3,
    pub(super) axes: [V3; 3],
    pub(super) half: [f64; 3],
    /// Its x, y bounds [x0, x1, y0, y1].
    pub(super) bounds: [f64; 4],
}

impl Lath {
    pub(super) fn new(centre: V3, axes: [V3; 3], half: [f64; 3]) -> Lath {
        let ex = (0..3).map(|k| axes[k].x.abs() * half[k]).sum::<f64>();
        let ey = (0..3).map(|k| axes[k].y.abs() * half[k]).sum::<f64>();
        Lath { centre, axes, half, bounds: [centre.x - ex, centre.x + ex, centre.y - ey, centre.y + ey] }
    }

    #[inline]
    pub(super) fn contains(&self, p: &V3) -> bool {
        let d = p - self.centre;
        (0..3).all(|k| d.dot(&self.axes[k]).abs() <= self.half[k])
    }

    /// The parameter interval [t_in, t_out] of p + t u inside the box, with the normals
    /// (outward) of the faces at either end; `None` if the line misses it.
    pub(super) fn span(&self, p: &V3, u: &V3) -> Option<(f64, f64, V3, V3)> {
        let d = p - self.centre;
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        let (mut n0, mut n1) = (V3::zeros(), V3::zeros());
        for k in 0..3 {
            let (a, du) = (d.dot(&self.axes[k]), u.dot(&self.axes[k]));
            if du.abs() < 1e-300 {
                if a.abs() > self.half[k] {
                    return None;
                }
                continue;
            }
            let (ta, tb) = ((-self.half[k] - a) / du, (self.half[k] - a) / du);
            let (lo, hi, nlo, nhi) = if ta < tb { (ta, tb, -self.axes[k], self.axes[k]) } else { (tb, ta, self.axes[k], -self.axes[k]) };
            if lo > t0 {
                t0 = lo;
                n0 = nlo;
            }
            if hi < t1 {
                t1 = hi;
                n1 = nhi;
            }
        }
        (t0 <= t1).then_some((t0, t1, n0, n1))
    }
}

/// Laths bucketed by their x, y bounds.
#[derive(Debug, Clone, Default)]
pub(super) struct LathGrid {
    pub(super) nb: usize,
    pub(super) b: f64,
    pub(super) half: f64,
    pub(super) start: Vec<usize>,
    pub(super) ids: Vec<u32>,
}

impl LathGrid {
    pub(super) fn new(laths: &[Lath], half: f64) -> LathGrid {
        if laths.is_empty() {
            return LathGrid::default();
        }
        let nb = ((laths.len() as f64).sqrt().ceil() as usize).clamp(1, 2048);
        let b = 2.0 * half / nb as f64;
        let range = |lo: f64, hi: f64| {
            let c = |v: f64| (((v + half) / b).floor() as isize).clamp(0, nb as isize - 1) as usize;
            c(lo)..=c(hi)
        };
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nb * nb];
        for (id, l) in laths.iter().enumerate() {
            for j in range(l.bounds[2], l.bounds[3]) {
                for i in range(l.bounds[0], l.bounds[1]) {
                    lists[j * nb + i].push(id as u32);
                }
            }
        }
        let mut start = vec![0usize; nb * nb + 1];
        for k in 0..nb * nb {
            start[k + 1] = start[k] + lists[k].len();
        }
        LathGrid { nb, b, half, start, ids: lists.concat() }
    }

    /// The laths whose bounds may meet the rectangle [x0, x1, y0, y1], in increasing id.
    pub(super) fn candidates(&self, r: [f64; 4], laths: &[Lath], out: &mut Vec<u32>) {
        out.clear();
        if self.nb == 0 {
            return;
        }
        let c = |v: f64| (((v + self.half) / self.b).floor() as isize).clamp(0, self.nb as isize - 1) as usize;
        for j in c(r[2])..=c(r[3]) {
            for i in c(r[0])..=c(r[1]) {
                let k = j * self.nb + i;
                for &id in &self.ids[self.start[k]..self.start[k + 1]] {
                    let b = laths[id as usize].bounds;
                    if b[0] <= r[1] && b[1] >= r[0] && b[2] <= r[3] && b[3] >= r[2] {
                        out.push(id);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// A twinned grain: which of its points are the member's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Twin {
    /// Unit normal of the composition plane (specimen frame).
    pub(super) normal: V3,
    pub(super) origin: V3,
    /// Offset and thickness of the lamellae (µm), or `None`: a simple twin.
    pub(super) lamellae: Option<(f64, f64)>,
    pub(super) member: u32,
}

impl Twin {
    #[inline]
    pub(super) fn is_member(&self, p: &V3) -> bool {
        let s = (p - self.origin).dot(&self.normal);
        match self.lamellae {
            Some((offset, spacing)) => ((s + offset) / spacing).floor().rem_euclid(2.0) == 1.0,
            None => s >= 0.0,
        }
    }

    /// The first t > 0 at which p + t u crosses one of the composition planes.
    pub(super) fn next(&self, p: &V3, u: &V3) -> Option<f64> {
        let s0 = (p - self.origin).dot(&self.normal);
        let du = u.dot(&self.normal);
        if du.abs() < 1e-300 {
            return None;
        }
        let target = match self.lamellae {
            Some((offset, spacing)) => {
                let k = ((s0 + offset) / spacing).floor();
                (if du > 0.0 { k + 1.0 } else { k }) * spacing - offset
            }
            None => 0.0,
        };
        let t = (target - s0) / du;
        (t > 0.0).then_some(t)
    }
}

/// A lath as placed.
#[derive(Debug, Clone, Copy)]
pub(super) struct Placed {
    pub(super) centre: V3,
    pub(super) mineral: usize,
    pub(super) euler_deg: [f64; 3],
    /// Pixels it shows on the planes.
    pub(super) shown: u64,
}

/// Places the laths of `p`'s lath minerals as boxes on the volume's cells (ids below
/// `first`): length/width = aspect, a square cross-section with faces on (010) for a
/// feldspar (its spin about its length uniform), centres uniform over the map (with a
/// margin) and over the section's thickness (with half a lath's width), long axes in the
/// section plane (uniform azimuth or `lineation_deg`), each lath drawn as the 2-D
/// generator draws it; a lath is kept when it shows on a plane, and counts the pixels it
/// takes there from the cells and from no earlier lath.
pub(super) fn place_laths(
    p: &RockParams,
    volume: &mut Volume,
    planes: &[Labels],
    h: f64,
    thickness_um: f64,
    first: usize,
    ctl: &Part,
) -> Result<(Vec<Placed>, Vec<u64>)> {
    let mut covered_cells = vec![0u64; first];
    let mut placed: Vec<Placed> = Vec::new();
    if !p.minerals.iter().any(|m| m.aspect > 1.0) {
        return Ok((placed, covered_cells));
    }
    let side = planes[0].width as usize;
    let l = side as f64 * h;
    let total = (side * side * planes.len()) as f64;
    let zs: Vec<f64> = match planes.len() {
        1 => vec![0.0],
        _ => vec![-thickness_um / 3.0, 0.0, thickness_um / 3.0],
    };
    let mut deficit: Vec<f64> = p.minerals.iter().map(|m| if m.aspect > 1.0 { m.mode * total } else { 0.0 }).collect();
    let mean_px =
        std::f64::consts::FRAC_PI_4 * p.grain_size_um.powi(2) * (2.0 * p.size_sigma * p.size_sigma).exp() / (h * h) * planes.len() as f64;
    let longest = p.minerals.iter().map(|m| m.aspect).fold(1.0, f64::max);
    let margin = 0.5 * (longest * std::f64::consts::FRAC_PI_4).sqrt() * p.grain_size_um * (2.0 * p.size_sigma).exp();
    let span = l + 2.0 * margin;
    let max_laths = MAX_GRAINS / 2 - first.min(MAX_GRAINS / 2);
    let elongation: Vec<V3> = p.minerals.iter().map(|m| crate::rock::twins::feldspar_a(&m.name).unwrap_or_else(V3::z)).collect();
    let flat: Vec<Option<V3>> = p.minerals.iter().map(|m| crate::rock::twins::feldspar_b_star(&m.name)).collect();
    // Per plane pixel: the lath holding it (u32::MAX: none).
    let mut held: Vec<Vec<u32>> = planes.iter().map(|_| vec![u32::MAX; side * side]).collect();
    let mut covered = 0.0;
    let mut r = rng(p.seed, 0, LATHS3);
    for draw in 0..64 * max_laths {
        if draw % 256 == 0 {
            ctl.check()?;
        }
        let threshold = 0.5 * mean_px * (1.0 - covered / total);
        let open: f64 = deficit.iter().filter(|&&d| d > threshold).sum();
        if open <= 0.0 || placed.len() >= max_laths {
            break;
        }
        let cx = (uniform(&mut r) - 0.5) * span;
        let cy = (uniform(&mut r) - 0.5) * span;
        let d = p.grain_size_um * (p.size_sigma * normal(&mut r)).exp();
        let azimuth = std::f64::consts::PI * uniform(&mut r);
        let theta = p.lineation_deg.map_or(azimuth, f64::to_radians);
        let spin = std::f64::consts::TAU * uniform(&mut r);
        let xi = uniform(&mut r) * open;
        let zeta = uniform(&mut r);
        let (mut acc, mut m) = (0.0, 0);
        for (j, &dj) in deficit.iter().enumerate() {
            if dj > threshold {
                acc += dj;
                m = j;
                if xi < acc {
                    break;
                }
            }
        }
        let aspect = p.minerals[m].aspect;
        let width = (std::f64::consts::FRAC_PI_4 * d * d / aspect).sqrt();
        let along = V3::new(theta.cos(), theta.sin(), 0.0);
        let euler_deg = oriented(&elongation[m], &along, spin);
        // The box's faces: its length along the elongation, the others along the
        // crystal's b* (the (010) faces) and normal to both.
        let g = bunge(euler_deg).transpose();
        let b_star = flat[m].map(|b| g * b).unwrap_or_else(|| V3::z().cross(&along));
        let e2 = (b_star - along * along.dot(&b_star)).try_normalize(1e-12).unwrap_or_else(|| V3::z().cross(&along));
        let e3 = along.cross(&e2);
        let half = [0.5 * aspect * width, 0.5 * width, 0.5 * width];
        let cz = (zeta - 0.5) * (thickness_um + width);
        let lath = Lath::new(V3::new(cx, cy, cz), [along, e2, e3], half);
        let id = placed.len() as u32;
        let mut shown = 0u64;
        let px = |v: f64| (v + 0.5 * l) / h - 0.5;
        let (c0, c1) = (px(lath.bounds[0]).ceil().max(0.0), px(lath.bounds[1]).floor().min(side as f64 - 1.0));
        let (r0, r1) = (px(-lath.bounds[3]).ceil().max(0.0), px(-lath.bounds[2]).floor().min(side as f64 - 1.0));
        if c0 <= c1 && r0 <= r1 {
            for (k, &z) in zs.iter().enumerate() {
                for row in r0 as usize..=r1 as usize {
                    let y = 0.5 * l - (row as f64 + 0.5) * h;
                    for col in c0 as usize..=c1 as usize {
                        let x = (col as f64 + 0.5) * h - 0.5 * l;
                        let i = row * side + col;
                        if held[k][i] == u32::MAX && lath.contains(&V3::new(x, y, z)) {
                            held[k][i] = id;
                            shown += 1;
                            covered_cells[planes[k].ids[i] as usize] += 1;
                        }
                    }
                }
            }
        }
        if shown == 0 {
            continue;
        }
        deficit[m] -= shown as f64;
        covered += shown as f64;
        placed.push(Placed { centre: lath.centre, mineral: m, euler_deg, shown });
        volume.laths.push(lath);
    }
    volume.lath_grain = (0..placed.len()).map(|k| (first + k) as u32).collect();
    volume.lath_grid = LathGrid::new(&volume.laths, volume.half_side);
    Ok((placed, covered_cells))
}
