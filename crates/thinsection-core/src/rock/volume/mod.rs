//! Rocks in three dimensions: the grains of a section as volumes, their boundaries exact
//! planes (no raster), and the section's two polished surfaces.
//!
//! **Cells.** A three-dimensional Laguerre (power) diagram: point p belongs to the seed
//! sᵢ minimising |p − sᵢ|² − wᵢ, so every cell is a convex polyhedron bounded by the
//! planes where two seeds' powers are equal (normal sⱼ − sᵢ). The seeds fill a box of the
//! map's side and of the section's thickness plus a margin above and below, so the
//! section is a slice of a space-filling tessellation: its boundaries are inclined and a
//! grain may lie above another within the thickness.
//!
//! **Laths** are rectangular boxes (3-D prisms) on top of the cells, the earlier one
//! holding a point both contain; **twins** split a grain by its composition planes at
//! their crystallographic orientation in three dimensions (lamellae between parallel
//! planes, or one plane through the seed for a simple twin).
//!
//! **Surfaces.** The section lies between a bottom and a top surface, z = ∓d/2 + h(x, y):
//! flat, or polished to a roughness, a Gaussian random height field of rms `roughness_um`
//! and correlation exp(−r²/ℓ²), ℓ = `roughness_length_um`, made of [`SURFACE_MODES`]
//! cosines of random phase with wave vectors drawn from its spectrum (Gaussian, standard
//! deviation √2/ℓ per component): E[h(r) h(r′)] = σ² exp(−|r − r′|²/ℓ²) exactly, the rms
//! slope 2σ/ℓ. The top surface may be tilted (a wedge: the thickness grows towards +x).
//!
//! Coordinates: µm in the specimen frame (x right, y up, z towards the camera, the
//! section's mid-plane z = 0), before the stage turns it.
//!
//! The walk ([`Volume::next_hit`]) follows a straight segment from region to region: at
//! each step it takes the nearest plane among the current cell's bisectors with the
//! seeds that can be nearest anywhere on the segment, the faces of the current lath and of
//! the laths that take precedence, the twin planes, and the surface; the region beyond is
//! then found by point location, which decides exactly (a plane crossed that bounds no
//! region change is skipped).

mod cells;
mod generator;
mod laths;
mod surface;

pub use generator::{expected_cells, generate, median_diameter_um, validate, work, VolumeRock, BREADTH_FACTOR};
pub use surface::{
    Surface, SurfaceSpec, MAX_ROUGHNESS_LENGTH_UM, MAX_ROUGHNESS_SLOPE, MAX_ROUGHNESS_UM, MAX_WEDGE_DEG, MIN_ROUGHNESS_LENGTH_UM,
    SURFACE_MODES,
};

use super::{Grain, Labels, MAX_GRAINS};
use crate::error::{Error, Result};
use cells::Cells;
use laths::{Lath, LathGrid, Twin};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub type V3 = Vector3<f64>;

/// Nudge past a plane crossed (µm): the region beyond is looked up there.
const NUDGE_UM: f64 = 1e-9;

/// What holds a point of the section: a cell of the diagram or a lath.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Owner {
    Cell(u32),
    Lath(u32),
}

/// A region of the section: its grain-table id and what holds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    pub grain: u32,
    pub owner: Owner,
}

/// Where a segment leaves its region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Beyond {
    /// Another region of the section.
    Region(Region),
    /// The mounting medium above the top surface or below the bottom one.
    Top,
    Bottom,
    /// The map's side (no crystal beyond it).
    Side,
}

/// The next boundary along a segment: at p + t u, unit normal `normal` pointing from
/// the current region into `beyond`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub normal: V3,
    pub beyond: Beyond,
}

/// Explicit cells (for tests and imported 3-D data): seeds, weights (µm²) and one grain
/// of the table per seed, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSpec {
    pub seeds: Vec<[f64; 3]>,
    pub weights: Vec<f64>,
    pub grains: Vec<Grain>,
}

/// A section's grains in three dimensions (see the module doc).
#[derive(Debug, Clone)]
pub struct Volume {
    pub half_side: f64,
    /// The section's lateral extent (beyond it no crystal): the map and a margin for the
    /// oblique rays of its edge, 8 half thicknesses and 50 µm.
    reach: f64,
    pub half_thickness: f64,
    cells: Cells,
    /// The grain-table id of each cell (its parent).
    cell_grain: Vec<u32>,
    laths: Vec<Lath>,
    lath_grain: Vec<u32>,
    lath_grid: LathGrid,
    /// Per parent grain id: its twin.
    twins: Vec<Option<Twin>>,
    pub top: Surface,
    pub bottom: Surface,
}

/// A scratch buffer for the walk's candidates (one per thread).
#[derive(Debug, Default, Clone)]
pub struct Scratch {
    cells: Vec<u32>,
    laths: Vec<u32>,
}

impl Volume {
    fn surfaces(half_thickness: f64, s: &SurfaceSpec) -> (Surface, Surface) {
        surface::surfaces(half_thickness, s)
    }

    /// A volume of explicit cells over the square of half side `half_side_um`, cell i
    /// being grain i of the table.
    pub fn from_cells(spec: &CellSpec, half_side_um: f64, thickness_um: f64, surfaces: &SurfaceSpec, key: &str) -> Result<Volume> {
        let n = spec.seeds.len();
        if n == 0 || spec.weights.len() != n || spec.grains.len() < n || n > MAX_GRAINS {
            return Err(Error::param(
                format!("{key}.cells"),
                n,
                format!(
                    "give 1-{MAX_GRAINS} seeds, as many weights and a grain for each (got {} weights, {} grains)",
                    spec.weights.len(),
                    spec.grains.len()
                ),
            ));
        }
        if spec.seeds.iter().flatten().chain(&spec.weights).any(|v| !v.is_finite()) {
            return Err(Error::param(format!("{key}.cells"), "seeds", "seeds and weights must be finite"));
        }
        let seeds = spec.seeds.iter().map(|s| V3::from(*s)).collect();
        let (top, bottom) = Volume::surfaces(0.5 * thickness_um, surfaces);
        Ok(Volume {
            half_side: half_side_um,
            reach: half_side_um + 4.0 * thickness_um + 50.0,
            half_thickness: 0.5 * thickness_um,
            cells: Cells::new(seeds, &spec.weights, half_side_um),
            cell_grain: (0..n as u32).collect(),
            laths: Vec::new(),
            lath_grain: Vec::new(),
            lath_grid: LathGrid::default(),
            twins: vec![None; spec.grains.len()],
            top,
            bottom,
        })
    }

    /// The region at p (inside the slab: the caller knows p lies between the
    /// surfaces), `None` beyond the map's side.
    pub fn region_at(&self, p: &V3, sc: &mut Scratch) -> Option<Region> {
        if p.x.abs() > self.reach || p.y.abs() > self.reach {
            return None;
        }
        self.lath_grid.candidates([p.x, p.x, p.y, p.y], &self.laths, &mut sc.laths);
        let owner = match sc.laths.iter().find(|&&k| self.laths[k as usize].contains(p)) {
            Some(&k) => Owner::Lath(k),
            None => Owner::Cell(self.cells.nearest(p)),
        };
        Some(Region { grain: self.grain_of(owner, p), owner })
    }

    #[inline]
    fn grain_of(&self, owner: Owner, p: &V3) -> u32 {
        let parent = match owner {
            Owner::Cell(i) => self.cell_grain[i as usize],
            Owner::Lath(k) => self.lath_grain[k as usize],
        };
        match &self.twins[parent as usize] {
            Some(t) if t.is_member(p) => t.member,
            _ => parent,
        }
    }

    /// Whether p lies between the surfaces.
    pub fn inside(&self, p: &V3) -> bool {
        p.z < self.top.height(p.x, p.y) && p.z > self.bottom.height(p.x, p.y)
    }

    /// The next boundary of `here` along p + t u (u unit), t ≤ `t_max`; `None` when the
    /// segment stays in the region up to t_max.
    pub fn next_hit(&self, p: &V3, u: &V3, here: Region, t_max: f64, sc: &mut Scratch) -> Option<Hit> {
        // The surface ahead, or the side.
        let mut end = t_max;
        let mut end_hit: Option<Hit> = None;
        let side_t = [(u.x, p.x), (u.y, p.y)]
            .iter()
            .filter(|(du, _)| du.abs() > 0.0)
            .map(|&(du, x)| ((if du > 0.0 { self.reach } else { -self.reach }) - x) / du)
            .fold(f64::INFINITY, f64::min);
        if side_t < end {
            end = side_t.max(0.0);
            end_hit = Some(Hit { t: end, normal: V3::zeros(), beyond: Beyond::Side });
        }
        for (surface, below, beyond) in [(&self.top, true, Beyond::Top), (&self.bottom, false, Beyond::Bottom)] {
            if let Some(t) = surface.hit(p, u, below, end) {
                if t <= end {
                    end = t;
                    let q = p + u * t;
                    let n = surface.normal(q.x, q.y);
                    end_hit = Some(Hit { t, normal: if below { n } else { -n }, beyond });
                }
            }
        }
        // Candidates over the segment's box.
        let q = p + u * end.min(1e6);
        let bbox = [p.x.min(q.x), p.x.max(q.x), p.y.min(q.y), p.y.max(q.y), p.z.min(q.z), p.z.max(q.z)];
        self.cells.candidates(&bbox, &mut sc.cells);
        self.lath_grid.candidates([bbox[0], bbox[1], bbox[2], bbox[3]], &self.laths, &mut sc.laths);
        let mut t0 = 0.0;
        let mut region = here;
        loop {
            let at = p + u * t0;
            let (mut best, mut normal) = (end, V3::zeros());
            match region.owner {
                Owner::Cell(c) => {
                    let sc_c = self.cells.seeds[c as usize];
                    let wc = self.cells.weights[c as usize];
                    for &j in &sc.cells {
                        if j == c {
                            continue;
                        }
                        let sj = self.cells.seeds[j as usize];
                        let d = sc_c - sj;
                        let slope = -2.0 * u.dot(&d);
                        if slope <= 0.0 {
                            continue;
                        }
                        let f = -2.0 * at.dot(&d) + sc_c.norm_squared() - sj.norm_squared() - wc + self.cells.weights[j as usize];
                        let t = t0 + (-f / slope).max(0.0);
                        if t < best {
                            best = t;
                            normal = (sj - sc_c).normalize();
                        }
                    }
                    for &k in &sc.laths {
                        if let Some((tin, tout, nin, _)) = self.laths[k as usize].span(&at, u) {
                            if tout > 0.0 && tin >= 0.0 && t0 + tin < best {
                                best = t0 + tin;
                                normal = nin;
                            }
                        }
                    }
                }
                Owner::Lath(k) => {
                    if let Some((_, tout, _, nout)) = self.laths[k as usize].span(&at, u) {
                        if t0 + tout.max(0.0) < best {
                            best = t0 + tout.max(0.0);
                            normal = nout;
                        }
                    }
                    for &j in sc.laths.iter().take_while(|&&j| j < k) {
                        if let Some((tin, tout, nin, _)) = self.laths[j as usize].span(&at, u) {
                            if tout > 0.0 && tin >= 0.0 && t0 + tin < best {
                                best = t0 + tin;
                                normal = nin;
                            }
                        }
                    }
                }
            }
            let parent = match region.owner {
                Owner::Cell(i) => self.cell_grain[i as usize],
                Owner::Lath(k) => self.lath_grain[k as usize],
            };
            if let Some(tw) = &self.twins[parent as usize] {
                if let Some(t) = tw.next(&at, u) {
                    if t0 + t < best {
                        best = t0 + t;
                        normal = if u.dot(&tw.normal) > 0.0 { tw.normal } else { -tw.normal };
                    }
                }
            }
            if best >= end {
                return end_hit;
            }
            // The region beyond the plane, found where the segment is past it.
            let beyond_t = best + NUDGE_UM;
            let b = p + u * beyond_t;
            let in_lath = sc.laths.iter().copied().find(|&k| self.laths[k as usize].contains(&b));
            let owner = match in_lath {
                Some(k) => Owner::Lath(k),
                None => Owner::Cell(self.cells.argmin(&sc.cells, &b)),
            };
            let next = Region { grain: self.grain_of(owner, &b), owner };
            if next.grain != here.grain {
                return Some(Hit { t: best, normal, beyond: Beyond::Region(next) });
            }
            region = next;
            t0 = beyond_t;
            if t0 >= end {
                return end_hit;
            }
        }
    }

    /// The grain ids of the plane z = `z_um` on a `side`² raster of `pixel_um` pixels
    /// centred on the origin (row 0 at the top), as [`Labels`].
    pub fn plane_labels(&self, side: u32, pixel_um: f64, z_um: f64) -> Labels {
        let n = side as usize;
        let l = side as f64 * pixel_um;
        let mut ids = vec![0u32; n * n];
        ids.par_chunks_mut(n * TILE).enumerate().for_each(|(band, rows)| {
            let mut sc = Scratch::default();
            let nrows = rows.len() / n;
            for c0 in (0..n).step_by(TILE) {
                let ncols = TILE.min(n - c0);
                let x = |c: usize| (c as f64 + 0.5) * pixel_um - 0.5 * l;
                let y = |r: usize| 0.5 * l - (r as f64 + 0.5) * pixel_um;
                let (r0, r1) = (band * TILE, band * TILE + nrows - 1);
                let bbox = [x(c0), x(c0 + ncols - 1), y(r1), y(r0), z_um, z_um];
                self.cells.candidates(&bbox, &mut sc.cells);
                self.lath_grid.candidates([bbox[0], bbox[1], bbox[2], bbox[3]], &self.laths, &mut sc.laths);
                for dr in 0..nrows {
                    for dc in 0..ncols {
                        let p = V3::new(x(c0 + dc), y(r0 + dr), z_um);
                        let owner = match sc.laths.iter().find(|&&k| self.laths[k as usize].contains(&p)) {
                            Some(&k) => Owner::Lath(k),
                            None => Owner::Cell(if sc.cells.len() == 1 { sc.cells[0] } else { self.cells.argmin(&sc.cells, &p) }),
                        };
                        rows[dr * n + c0 + dc] = self.grain_of(owner, &p);
                    }
                }
            }
        });
        Labels { width: side, height: side, pixel_um, ids }
    }
}

const TILE: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::{rng, uniform};

    fn two_cells(normal: V3) -> Volume {
        let g = |i| Grain { mineral: "calcite".into(), euler_deg: [0.0; 3], parent: i, twin: None, input_id: None, input_phase: None };
        let spec =
            CellSpec { seeds: vec![(-normal * 10.0).into(), (normal * 10.0).into()], weights: vec![0.0, 0.0], grains: vec![g(0), g(1)] };
        Volume::from_cells(&spec, 100.0, 30.0, &SurfaceSpec::FLAT, "rock").unwrap()
    }

    #[test]
    fn a_segment_crosses_an_inclined_bisector_where_the_plane_is() {
        let n = V3::new(1.0, 0.0, 1.0).normalize();
        let v = two_cells(n);
        let mut sc = Scratch::default();
        let p = V3::new(-5.0, 0.0, -14.0);
        let here = v.region_at(&p, &mut sc).unwrap();
        assert_eq!(here.grain, 0);
        let u = V3::z();
        let hit = v.next_hit(&p, &u, here, 1e3, &mut sc).unwrap();
        // The plane x + z = 0: at x = −5, z = 5.
        assert!((hit.t - 19.0).abs() < 1e-9, "{hit:?}");
        assert!((hit.normal - n).norm() < 1e-12);
        assert_eq!(hit.beyond, Beyond::Region(Region { grain: 1, owner: Owner::Cell(1) }));
        let q = p + u * (hit.t + 1e-6);
        let h2 = v.next_hit(&q, &u, v.region_at(&q, &mut sc).unwrap(), 1e3, &mut sc).unwrap();
        assert_eq!(h2.beyond, Beyond::Top);
        assert!((q.z + h2.t - 15.0).abs() < 1e-9);
    }

    #[test]
    fn rough_surfaces_have_their_rms_and_are_hit_exactly() {
        let s = SurfaceSpec::rough(0.2, 4.0, 3);
        let (top, _) = Volume::surfaces(15.0, &s);
        let mut r = rng(1, 0, 9);
        let (mut m2, n) = (0.0, 20000);
        for _ in 0..n {
            let (x, y) = (2000.0 * (uniform(&mut r) - 0.5), 2000.0 * (uniform(&mut r) - 0.5));
            m2 += (top.height(x, y) - 15.0).powi(2) / n as f64;
        }
        // 32 cosines: the rms over a large area is σ within a few per cent.
        assert!((m2.sqrt() / 0.2 - 1.0).abs() < 0.15, "{}", m2.sqrt());
        for k in 0..200 {
            let p = V3::new(k as f64 * 3.1, -k as f64 * 1.7, 0.0);
            let u = V3::new(0.3, -0.2, 1.0).normalize();
            let t = top.hit(&p, &u, true, 100.0).unwrap();
            let q = p + u * t;
            assert!((q.z - top.height(q.x, q.y)).abs() < 1e-9);
        }
    }
}
