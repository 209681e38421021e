//! A section in three dimensions: a rock whose grains are volumes ([`crate::rock::volume`])
//! between two polished surfaces, and the tracer that follows a ray and every child it
//! makes through them.
//!
//! **The tracer.** A ray from the condenser (a plane wave of one direction, at one point)
//! enters the bottom surface from the mounting medium. At every boundary it meets — a
//! cell's face, a lath's, a twin plane, a surface — the wave is turned into the
//! boundary's frame (z along its normal, x along the tangential wave vector) and the
//! general 4 × 4 boundary solution of [`crate::interface`] gives the amplitudes of the two
//! transmitted and the two reflected modes, anisotropic or isotropic, for any
//! inclination: refraction, reflection, mode conversion, total internal reflection
//! (evanescent modes carry no energy and are dropped). Each child travels along its
//! Poynting vector (walk-off) to the next boundary, accumulating the phase k₀ k·Δr of its
//! wave vector and the weak absorption of its vibration direction. Amplitudes are power
//! amplitudes: |a|² is the fraction of the ray's power the child carries, so a boundary's
//! children carry exactly what their parent did (flux-normalised coefficients, every
//! child's flux through the boundary referred to its own direction).
//!
//! **Grains.** A crystal's tensors, or an isotropic rock phase's index (garnet, glass,
//! pores: an isotropic medium, its κ attenuating as in the prism mosaic); an opaque phase
//! absorbs every wave transmitted into it (`Leaves::absorbed`), its surface reflecting by
//! the Fresnel coefficients of its real index.
//!
//! **Bounding the tree.** Transmitted children are kept; a reflected child of power P
//! below [`TreeLimits::roulette`] survives with probability P/roulette and its power is
//! raised to `roulette` (Russian roulette: the estimate stays unbiased); children below
//! [`TreeLimits::min_power`], beyond [`TreeLimits::max_depth`] boundaries or
//! [`TreeLimits::max_waves`] per ray, or leaving the map's side, are dropped and their
//! power is counted as lost (`Leaves::lost`).
//!
//! **What is neglected.** Optical activity (quartz turns the vibration by 0.65° in 30 µm;
//! the prism mosaic keeps it); the lateral dispersion of the ray paths is not neglected
//! (each wavelength is traced on its own path); diffraction at boundaries and surfaces;
//! multiple reflections between the stack's plane layers (the section's own reflections
//! are traced); light reflected back down out of the section (lost to the image).

use super::specimen::{LocalCrystal, Specimen};
use super::Scene;
use crate::crystal::C;
use crate::error::{Error, Result};
use crate::imaging::Imaging;
use crate::interface::transmission_isotropic;
use crate::rock::generate::RockParams;
use crate::rock::volume::{self, CellSpec, SurfaceSpec, Volume};
use crate::rock::{Grain, GrainMap, Labels};
use nalgebra::{Matrix2, Matrix3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

mod image;
mod tracer;

pub use image::ps_basis;
pub use tracer::SectionTracer;

/// Where a section's grains come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "lowercase")]
pub enum SectionGrains {
    /// Generated in three dimensions from the 2-D generator's parameters.
    Generated(RockParams),
    /// Explicit cells.
    Cells(Arc<CellSpec>),
}

/// A rock with grains as volumes: the specimen layer `{"kind": "section", …}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SectionLayer {
    #[serde(default)]
    pub name: String,
    pub thickness_um: f64,
    pub grains: SectionGrains,
    #[serde(default = "flat")]
    pub surfaces: SurfaceSpec,
    /// The mounting medium's index (nondispersive), for the layers touching the section;
    /// `None`: their own materials.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mount_index: Option<f64>,
    #[serde(default)]
    pub imaging: Imaging,
    /// Conoscopy: the field point the Bertrand lens is centred on (lab, µm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conoscopic_point_um: Option<[f64; 2]>,
    /// Follow the light reflected inside the section (false: a single pass, as the prism
    /// mosaic and the plate, whose multiple reflections are dropped).
    #[serde(default = "yes")]
    pub reflections: bool,
}

fn yes() -> bool {
    true
}

fn flat() -> SurfaceSpec {
    SurfaceSpec::FLAT
}

/// How far the tree of one ray goes (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeLimits {
    pub roulette: f64,
    pub min_power: f64,
    pub max_depth: u16,
    pub max_waves: usize,
    /// Longest straight path inside the section, µm.
    pub max_path_um: f64,
    /// Reflected children are followed (else dropped, as lost).
    pub reflections: bool,
}

impl TreeLimits {
    pub const DEFAULT: TreeLimits =
        TreeLimits { roulette: 0.01, min_power: 1e-10, max_depth: 48, max_waves: 256, max_path_um: 2000.0, reflections: true };
    /// Every child kept (no roulette): for energy checks.
    pub const ALL: TreeLimits =
        TreeLimits { roulette: 0.0, min_power: 1e-14, max_depth: 400, max_waves: 1_000_000, max_path_um: 1e5, reflections: true };
}

/// A prepared section: its volume, the mid-plane's grain map (the grain-id outputs and
/// the grains' crystals), its imaging.
#[derive(Debug)]
pub struct Section {
    map: GrainMap,
    volume: Arc<Volume>,
    pub imaging: Imaging,
    pub mount_index: Option<f64>,
    pub limits: TreeLimits,
}

impl Section {
    pub fn volume(&self) -> &Volume {
        &self.volume
    }

    pub fn map(&self) -> &GrainMap {
        &self.map
    }
}

impl Specimen for Section {
    fn at(&self, x: f64, y: f64) -> LocalCrystal {
        self.map.at(x, y)
    }

    fn grain_map(&self) -> Option<&GrainMap> {
        Some(&self.map)
    }

    fn section(&self) -> Option<&Section> {
        Some(self)
    }
}

/// The volumes of the last few generated sections (a stage series, the tiles of a slide
/// show the same rock).
type Memo = Vec<((RockParams, u32, u64, u64, SurfaceKey), Generated)>;
type SurfaceKey = (u64, u64, u64, u64);
type Generated = (Arc<Volume>, Arc<Labels>, Arc<Vec<Grain>>);
static MEMO: std::sync::Mutex<Memo> = std::sync::Mutex::new(Vec::new());

fn surface_key(s: &SurfaceSpec) -> SurfaceKey {
    (
        s.roughness_um.to_bits(),
        s.roughness_length_um.to_bits(),
        s.wedge_deg.to_bits(),
        s.seed ^ (u64::from(s.rough_top) << 62) ^ (u64::from(s.rough_bottom) << 63),
    )
}

/// Prepares a section layer for a film: its volume (generated, or from the memo), the
/// mid-plane map and the grains' crystals (`material` resolves a mineral as for a rock).
/// `ctl`: `None` checks without generating (one stand-in grain per mineral).
pub fn prepare(
    layer: &SectionLayer,
    key: &str,
    film: &crate::film::Film,
    ctl: Option<&crate::control::Control>,
    material: impl FnMut(&str) -> Result<(usize, Matrix3<f64>)>,
) -> Result<Section> {
    let d = layer.thickness_um;
    let (volume, labels, grains): Generated = match &layer.grains {
        SectionGrains::Generated(p) => {
            let (side, pixel_um) = crate::rock::generate::map_geometry(film, p.pixel_um, &format!("{key}.grains"))?;
            let half_diag = std::f64::consts::SQRT_2 * 0.5 * side as f64 * pixel_um;
            layer.surfaces.validate(key, d, half_diag)?;
            match ctl {
                None => {
                    let (labels, grains) = crate::rock::generate::stand_in(p, side, pixel_um, &format!("{key}.grains"))?;
                    volume::validate(p, side, pixel_um, d, &format!("{key}.grains"))?;
                    let spec = CellSpec { seeds: vec![[0.0; 3]], weights: vec![0.0], grains: (*grains).clone() };
                    (Arc::new(Volume::from_cells(&spec, 0.5 * side as f64 * pixel_um, d, &layer.surfaces, key)?), labels, grains)
                }
                Some(ctl) => {
                    let mut q = p.clone();
                    q.minerals.sort_by(|a, b| a.name.cmp(&b.name));
                    q.pixel_um = None;
                    let k = (q, side, pixel_um.to_bits(), d.to_bits(), surface_key(&layer.surfaces));
                    let hit = MEMO.lock().unwrap_or_else(|e| e.into_inner()).iter().find(|(m, _)| *m == k).map(|(_, g)| g.clone());
                    match hit {
                        Some(g) => g,
                        None => {
                            let (v, l, g) = volume::generate(p, side, pixel_um, d, &layer.surfaces, &format!("{key}.grains"), ctl)?;
                            let g: Generated = (Arc::new(v), Arc::new(l), Arc::new(g));
                            let mut m = MEMO.lock().unwrap_or_else(|e| e.into_inner());
                            m.push((k, g.clone()));
                            if m.len() > 2 {
                                m.remove(0);
                            }
                            g
                        }
                    }
                }
            }
        }
        SectionGrains::Cells(spec) => {
            // The map covers the field's circumscribed circle at the film's pixel.
            let (side, pixel_um) = crate::rock::generate::map_geometry(film, None, &format!("{key}.grains"))?;
            let half = 0.5 * side as f64 * pixel_um;
            layer.surfaces.validate(key, d, std::f64::consts::SQRT_2 * half)?;
            let v = Volume::from_cells(spec, half, d, &layer.surfaces, key)?;
            let labels =
                if ctl.is_some() { v.plane_labels(side, pixel_um, 0.0) } else { Labels { width: 1, height: 1, pixel_um, ids: vec![0] } };
            (Arc::new(v), Arc::new(labels), Arc::new(spec.grains.clone()))
        }
    };
    if let Some(n) = layer.mount_index {
        if !(n.is_finite() && (1.0..=3.0).contains(&n)) {
            return Err(Error::param(format!("{key}.mount_index"), n, "a mounting medium's index must be in [1, 3]"));
        }
    }
    let map = GrainMap::new(labels, grains, d, &format!("{key}.grains"), material)?;
    let limits = TreeLimits { reflections: layer.reflections, ..TreeLimits::DEFAULT };
    Ok(Section { map, volume, imaging: layer.imaging, mount_index: layer.mount_index, limits })
}

/// One ray of the illumination: the point its undisturbed line (straight through the
/// mount's index) passes at height `z_um` (specimen frame, µm), and its direction in air
/// (sin θ, azimuth in the lab).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionRay {
    pub x_um: f64,
    pub y_um: f64,
    pub z_um: f64,
    pub sin_theta: f64,
    pub azimuth: f64,
}

/// Where the light of a ray leaving the top surface goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Landing {
    /// The undisturbed line's point: the ray's own film point (its children left parallel
    /// to it, unreflected).
    Own,
    /// Orthoscopy: a point of the focal plane, lab µm.
    Point([f64; 2]),
    /// A direction in air: (sin θ, lab azimuth).
    Direction(f64, f64),
}

/// The end of one ray's tree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leaf {
    /// Exit point on the surface (specimen frame, µm).
    pub at: [f64; 3],
    /// Wave vector in the mount (units of k₀), specimen frame.
    pub k: [f64; 3],
    /// Power amplitudes along p̂ and ŝ of its plane of incidence on z (rows), per input.
    pub ps: Matrix2<C>,
    pub phase: f64,
    pub reflections: u16,
}

/// What one ray's tree left: children out of the top and bottom surfaces, and the
/// power (mean of the two inputs) lost to the tree's limits.
#[derive(Debug, Default, Clone)]
pub struct Leaves {
    pub top: Vec<Leaf>,
    pub bottom: Vec<Leaf>,
    pub lost: f64,
    /// Powers (mean of the inputs) of `top` and `bottom`, of the light that left through
    /// the map's side (trapped in the section by total reflection), and of the wave that
    /// entered.
    pub top_power: f64,
    pub bottom_power: f64,
    pub side_power: f64,
    pub incident: f64,
    /// Power that entered opaque grains (absorbed there).
    pub absorbed: f64,
}

/// Checks a prepared scene's section against the rest of the scene: the imaging against
/// the specimen stack, the condenser and the mount, and every other layer on the stage
/// isotropic.
pub(super) fn check(scene: &Scene) -> Result<()> {
    let Some(sec) = scene.section() else { return Ok(()) };
    let (below, above) = scene.section_stack();
    let mut least = f64::INFINITY;
    for wl in 0..scene.n_wavelengths() {
        for (j, &i) in below.iter().enumerate().chain(above.iter().enumerate()) {
            let n = scene.plane_index(i, wl, j == 0)?;
            if j == 0 {
                least = least.min(n);
            }
        }
    }
    let condenser = match scene.spec.optics {
        crate::camera::Optics::Conoscopic { condenser_na, .. } => condenser_na,
        crate::camera::Optics::Orthoscopic => 1.0,
    };
    sec.imaging.validate(
        "imaging",
        scene.stack_extent_um(),
        condenser,
        if least.is_finite() { least } else { 1.0 },
        scene.spec.film.field_of_view_um,
    )
}

impl Scene {
    /// The section, when the specimen is one.
    pub fn section(&self) -> Option<&Section> {
        self.layers.iter().find_map(|l| match l {
            super::Layer::Specimen(sp) => sp.section(),
            _ => None,
        })
    }

    /// Indices of the plane layers below and above the section, from the section out.
    fn section_stack(&self) -> (Vec<usize>, Vec<usize>) {
        let at = self.layers.iter().position(|l| matches!(l, super::Layer::Specimen(_))).unwrap_or(0);
        ((0..at).rev().collect(), (at + 1..self.layers.len()).collect())
    }

    /// The index of plane layer `i` at wavelength sample `wl` (the section's neighbours
    /// take the mount's index when it is given).
    fn plane_index(&self, i: usize, wl: usize, neighbour: bool) -> Result<f64> {
        match &self.layers[i] {
            super::Layer::Uniform { material, frame: None, .. } => {
                let sec = self.section();
                Ok(match (neighbour, sec.and_then(|s| s.mount_index)) {
                    (true, Some(n)) => n,
                    _ => self.indices[*material][wl][0],
                })
            }
            _ => Err(Error::Scene("a volume section needs every other layer on the stage isotropic (no on-stage crystal plates)".into())),
        }
    }

    /// The mount's index below and above the section at `wl` (air where no layer touches it).
    fn mount_indices(&self, wl: usize) -> Result<(f64, f64)> {
        let (below, above) = self.section_stack();
        let n = |v: &[usize]| -> Result<f64> { v.first().map_or(Ok(1.0), |&i| self.plane_index(i, wl, true)) };
        Ok((n(&below)?, n(&above)?))
    }

    /// Transmission diag(t_p, t_s) (flux-normalised) through the plane layers `list`
    /// (from the section out) between the mount and air, for |t| = `tau`; `None` if a
    /// wave is evanescent (trapped by total reflection).
    fn plane_transmission(&self, list: &[usize], wl: usize, tau: f64) -> Result<Option<(f64, f64)>> {
        let mut n: Vec<f64> = Vec::with_capacity(list.len() + 1);
        for (j, &i) in list.iter().enumerate() {
            n.push(self.plane_index(i, wl, j == 0)?);
        }
        n.push(1.0);
        let (mut tp, mut ts) = (1.0, 1.0);
        for w in n.windows(2) {
            match transmission_isotropic(w[0], w[1], tau) {
                Some(t) => {
                    tp *= t[(0, 0)].re;
                    ts *= t[(1, 1)].re;
                }
                None => return Ok(None),
            }
        }
        Ok(Some((tp, ts)))
    }
}

impl Scene {
    /// The extent of the specimen stack, (lowest, highest) z from the section's
    /// mid-plane, µm: from the bottom of the plane layers below to the top of those above.
    pub fn stack_extent_um(&self) -> (f64, f64) {
        let half = self.section().map_or(0.0, |s| s.volume.half_thickness);
        let (below, above) = self.section_stack();
        let t = |v: &[usize]| -> f64 {
            v.iter()
                .map(|&i| match &self.layers[i] {
                    super::Layer::Uniform { thickness_um, .. } => *thickness_um,
                    _ => 0.0,
                })
                .sum()
        };
        (-half - t(&below), half + t(&above))
    }
}
