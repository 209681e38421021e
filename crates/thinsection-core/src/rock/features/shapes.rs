//! The shapes inside a grain that [`super`] builds from its pixels: the outline (the
//! convex hull of the pixel centres) that zoning shells scale, and the grid of sericite
//! crystallites.

use crate::rock::features::SERICITE_SIZE_UM;
use crate::sampler::{rng, uniform};

/// Stream purpose of the sericite's random numbers.
const SERICITE: u64 = 0x6665_6174_5365;

/// A grain's outline: per edge, its outward unit normal and distance from the centroid.
pub(super) type Outline = Vec<([f64; 2], f64)>;

/// A grain's sericite crystallites (see [`Plan::sericite`]).
pub(super) struct Sericite {
    origin: [f64; 2],
    step: f64,
    cols: usize,
    rows: usize,
    pub(super) cells: Vec<([f64; 2], Option<[f64; 3]>)>,
}

impl Sericite {
    /// The cell whose seed is nearest to `q` among the 3 × 3 cells about q's (its index),
    /// if it is a muscovite crystallite.
    pub(super) fn crystallite(&self, q: [f64; 2]) -> Option<u32> {
        let ci = (((q[0] - self.origin[0]) / self.step).floor() as isize).clamp(0, self.cols as isize - 1);
        let ri = (((q[1] - self.origin[1]) / self.step).floor() as isize).clamp(0, self.rows as isize - 1);
        let mut best = (f64::INFINITY, 0usize);
        for r in (ri - 1).max(0)..=(ri + 1).min(self.rows as isize - 1) {
            for c in (ci - 1).max(0)..=(ci + 1).min(self.cols as isize - 1) {
                let k = r as usize * self.cols + c as usize;
                let s = self.cells[k].0;
                let d = (q[0] - s[0]).powi(2) + (q[1] - s[1]).powi(2);
                if d < best.0 {
                    best = (d, k);
                }
            }
        }
        self.cells[best.1].1.map(|_| best.1 as u32)
    }
}

/// The sericite crystallites of grain `root` from its pixels `px` (`h` µm).
pub(super) fn sericite(seed: u64, root: u32, frac: f64, px: &[u32], centre: &impl Fn(u32) -> [f64; 2], h: f64) -> Sericite {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &i in px {
        let q = centre(i);
        lo = [lo[0].min(q[0]), lo[1].min(q[1])];
        hi = [hi[0].max(q[0]), hi[1].max(q[1])];
    }
    let step = SERICITE_SIZE_UM.max(2.0 * h);
    let cols = (((hi[0] - lo[0]) / step).floor() as usize + 1).max(1);
    let rows = (((hi[1] - lo[1]) / step).floor() as usize + 1).max(1);
    let mut r = rng(seed, root as u64, SERICITE);
    let cells = (0..rows * cols)
        .map(|k| {
            let (c, rr) = ((k % cols) as f64, (k / cols) as f64);
            let at = [lo[0] + (c + uniform(&mut r)) * step, lo[1] + (rr + uniform(&mut r)) * step];
            let u = [uniform(&mut r), uniform(&mut r), uniform(&mut r)];
            let mica = uniform(&mut r) < frac;
            (at, mica.then(|| crate::material::biaxial::uniform_orientation(u)))
        })
        .collect();
    Sericite { origin: lo, step, cols, rows, cells }
}

/// The edges of the convex hull of the pixel centres `px` (raster order): each edge's
/// outward unit normal and its distance from `c` (inside). Empty if the hull is flat.
pub(super) fn outline(px: &[u32], centre: &impl Fn(u32) -> [f64; 2], c: [f64; 2]) -> Outline {
    // The first and last pixel of each row are the row's extremes (raster order).
    let mut pts: Vec<[f64; 2]> = Vec::new();
    for run in px.chunk_by(|a, b| centre(*a)[1] == centre(*b)[1]) {
        pts.push(centre(run[0]));
        if run.len() > 1 {
            pts.push(centre(run[run.len() - 1]));
        }
    }
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return Vec::new();
    }
    // Andrew's monotone chain, counter-clockwise.
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let floor = hull.len();
        let it: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &q in it {
            while hull.len() >= floor + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    let mut edges = Vec::with_capacity(hull.len());
    for i in 0..hull.len() {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len == 0.0 {
            continue;
        }
        let nrm = [dy / len, -dx / len];
        let dist = (a[0] - c[0]) * nrm[0] + (a[1] - c[1]) * nrm[1];
        if dist > 0.0 {
            edges.push((nrm, dist));
        }
    }
    if edges.len() < 3 {
        return Vec::new();
    }
    edges
}
