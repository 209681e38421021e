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
use super::{medium_of, principal_tensor, Scene};
use crate::crystal::{Medium, Mode, Tangential, C};
use crate::error::{Error, Result};
use crate::imaging::Imaging;
use crate::interface::{transmission_isotropic, Interface};
use crate::material::phases::{attenuating_kappa, IsotropicKind};
use crate::rock::generate::RockParams;
use crate::rock::volume::{self, Beyond, CellSpec, Region, Scratch, SurfaceSpec, Volume, V3};
use crate::rock::{Grain, GrainMap, Labels};
use crate::sampler::uniform;
use nalgebra::{Matrix2, Matrix3, Vector3};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

type CVec3 = Vector3<C>;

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

/// Where a child is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Place {
    Below,
    Above,
    Grain(Region),
}

#[derive(Debug, Clone, Copy)]
struct Wave {
    at: V3,
    /// Wave vector (units of k₀), shared by its rows.
    k: V3,
    /// Unit energy direction.
    ray: V3,
    /// Unit-|S| fields of its rows (a zero row unused).
    fields: [CVec3; 2],
    /// Power amplitudes: rows its modes, columns the two input polarizations.
    amp: Matrix2<C>,
    /// Amplitude decay per µm travelled along `decay_normal`, per row.
    decay: [f64; 2],
    decay_normal: V3,
    phase: f64,
    place: Place,
    reflections: u16,
    depth: u16,
    /// Its node in the recorded tree.
    node: u32,
}

impl Wave {
    fn power(&self) -> f64 {
        0.5 * self.amp.iter().map(|z| z.norm_sqr()).sum::<f64>()
    }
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

/// Per-thread state of the section tracer.
#[derive(Debug, Default)]
pub struct SectionTracer {
    scratch: Scratch,
    /// The waves inside, the strongest traced first (so that the tree's limits drop the
    /// weakest), ties in the order made.
    queue: std::collections::BinaryHeap<Queued>,
    made: u64,
    pub leaves: Leaves,
    /// The last traced tree, for [`Scene::replay_section`].
    nodes: Vec<Node>,
    entry: V3,
    /// Per node: its top leaf at the wavelength last traced or replayed.
    node_leaf: Vec<Option<Leaf>>,
    replayed: Vec<Option<Wave>>,
}

/// A node of a ray's tree: a wave, where it came from and where it went.
#[derive(Debug, Clone)]
struct Node {
    /// Which child of its parent's crossing: reflected or transmitted, and its (first)
    /// mode there.
    reflected: bool,
    mode: usize,
    /// The Russian roulette's amplitude factor.
    scale: f64,
    /// Its travel and the boundary it crossed at its end: displacement, normal, beyond.
    step: Option<(V3, V3, Place)>,
    /// 1: a top leaf, 2: a bottom leaf.
    leaf: u8,
    children: Vec<u32>,
}

const NO_PARENT: u32 = u32::MAX;

#[derive(Debug)]
struct Queued(f64, u64, Box<Wave>);

impl PartialEq for Queued {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == std::cmp::Ordering::Equal
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Queued {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0).then(other.1.cmp(&self.1))
    }
}

/// A medium at one wavelength with its absorption tensor.
#[derive(Debug, Clone, Copy)]
struct Med {
    medium: Medium,
    absorption: Option<Matrix3<f64>>,
}

/// The rotation of a medium's tensors into a frame whose rows are `r`.
fn rotated(m: &Medium, r: &Matrix3<f64>) -> Medium {
    match *m {
        Medium::Isotropic { n } => Medium::Isotropic { n },
        Medium::Uniaxial { n_o, n_e, axis } => Medium::Uniaxial { n_o, n_e, axis: r * axis },
        Medium::Biaxial { eps } => Medium::Biaxial { eps: r * eps * r.transpose() },
    }
}

/// A coherent group of top leaves: its first member's tangential wave vector, whether it
/// is coherent (unreflected), its members (leaf, lab Jones matrix).
type Group = ([f64; 2], bool, Vec<(usize, Matrix2<C>)>);

fn tangential(m: &Mode) -> [C; 4] {
    [m.e.x, m.e.y, m.h.x, m.h.y]
}

fn cross_c(a: &CVec3, b: &CVec3) -> CVec3 {
    CVec3::new(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x)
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

    /// Grain `grain`'s medium at `wl`: a crystal's tensors in the specimen frame, or an
    /// isotropic rock phase's index with its κ (bounded as the prism mosaic bounds it,
    /// [`attenuating_kappa`] over the section's thickness).
    fn grain_medium(&self, grain: u32, wl: usize) -> Med {
        let sec = self.section().expect("a section");
        let (material, frame) = sec.map.crystal(grain);
        if !self.materials[material].is_birefringent() {
            let k = self.kappa[material][wl][0];
            let d = 2.0 * sec.volume.half_thickness;
            let absorption = (k > 0.0).then(|| Matrix3::identity() * attenuating_kappa(k, self.wavelengths_nm[wl], d));
            return Med { medium: Medium::Isotropic { n: self.indices[material][wl][0] }, absorption };
        }
        let medium = medium_of(self.indices[material][wl], self.biaxial[material], Some(frame));
        Med { medium, absorption: principal_tensor(&self.kappa[material][wl], &frame) }
    }

    /// Whether a place is an opaque grain (`material::phases`: no transmitted light at
    /// thin-section thickness): the tracer absorbs every wave that enters one.
    fn opaque(&self, place: Place) -> bool {
        let Place::Grain(r) = place else { return false };
        let (material, _) = self.section().expect("a section").map.crystal(r.grain);
        self.materials[material].isotropic_kind() == Some(IsotropicKind::Opaque)
    }

    fn place_medium(&self, place: Place, wl: usize, mounts: (f64, f64)) -> Med {
        match place {
            Place::Below => Med { medium: Medium::Isotropic { n: mounts.0 }, absorption: None },
            Place::Above => Med { medium: Medium::Isotropic { n: mounts.1 }, absorption: None },
            Place::Grain(r) => self.grain_medium(r.grain, wl),
        }
    }

    /// Traces one ray at wavelength sample `wl` through the section, leaving its leaves in
    /// `st.leaves`. `r` draws the Russian roulette.
    pub fn trace_section(&self, ray: &SectionRay, wl: usize, limits: &TreeLimits, r: &mut Pcg64, st: &mut SectionTracer) -> Result<()> {
        let sec = self.section().ok_or_else(|| Error::Scene("no section".into()))?;
        let vol = &sec.volume;
        let k0 = 2.0 * std::f64::consts::PI / (self.wavelengths_nm[wl] * 1e-3);
        let mounts = self.mount_indices(wl)?;
        st.leaves = Leaves::default();
        st.queue.clear();
        st.made = 0;
        st.nodes.clear();
        st.node_leaf.clear();
        let (s_st, c_st) = self.stage_sin_cos;
        let Some(mut incident) = self.incident_wave(ray, wl, mounts)? else { return Ok(()) };
        // The specimen-frame point of the undisturbed line at z_um; its entry point.
        let (x, y) = (ray.x_um + self.specimen_offset_um.0, ray.y_um + self.specimen_offset_um.1);
        let origin = V3::new(c_st * x + s_st * y, -s_st * x + c_st * y, ray.z_um);
        let u = incident.ray;
        let start = origin - u * ((ray.z_um - (-vol.half_thickness)) / u.z + 10.0 * (1.0 + vol.bottom.band()));
        let Some(t) = vol.bottom.hit(&start, &u, true, 1e7) else { return Ok(()) };
        let entry = start + u * t;
        incident.at = entry;
        st.entry = entry;
        st.leaves.incident = incident.power();
        let normal = vol.bottom.normal(entry.x, entry.y);
        let inside = vol.region_at(&(entry + u * 1e-9), &mut st.scratch);
        let Some(region) = inside else {
            st.leaves.lost += incident.power();
            return Ok(());
        };
        st.nodes.push(Node {
            reflected: false,
            mode: 0,
            scale: 1.0,
            step: Some((V3::zeros(), normal, Place::Grain(region))),
            leaf: 0,
            children: Vec::new(),
        });
        st.node_leaf.push(None);
        self.cross(&incident, &normal, Place::Grain(region), k0, wl, mounts, limits, r, st)?;
        let mut waves = 1usize;
        while let Some(Queued(_, _, w)) = st.queue.pop() {
            let mut w = *w;
            waves += 1;
            let Place::Grain(here) = w.place else { unreachable!("only waves inside are stacked") };
            if w.depth >= limits.max_depth || waves > limits.max_waves {
                st.leaves.lost += w.power();
                continue;
            }
            let Some(hit) = vol.next_hit(&w.at, &w.ray, here, limits.max_path_um, &mut st.scratch) else {
                st.leaves.lost += w.power();
                continue;
            };
            let step = w.ray * hit.t;
            w.phase += k0 * w.k.dot(&step);
            let along = step.dot(&w.decay_normal);
            for (row, rate) in w.decay.iter().enumerate() {
                if *rate != 0.0 {
                    let f = C::from((-rate * along).exp());
                    w.amp[(row, 0)] *= f;
                    w.amp[(row, 1)] *= f;
                }
            }
            w.at += step;
            let next = match hit.beyond {
                Beyond::Region(r) => Place::Grain(r),
                Beyond::Top => Place::Above,
                Beyond::Bottom => Place::Below,
                Beyond::Side => {
                    st.leaves.side_power += w.power();
                    continue;
                }
            };
            st.nodes[w.node as usize].step = Some((step, hit.normal, next));
            self.cross(&w, &hit.normal, next, k0, wl, mounts, limits, r, st)?;
        }
        Ok(())
    }

    /// The children of wave `w` at a boundary of unit normal `n` (from its place into
    /// `next`): the transmitted waves into `next` and the reflected ones, each with the
    /// index of its (first) mode; `None` if the boundary's equations are singular.
    #[allow(clippy::type_complexity)]
    fn children(
        &self,
        w: &Wave,
        n: &V3,
        next: Place,
        k0: f64,
        wl: usize,
        mounts: (f64, f64),
    ) -> Result<Option<(Vec<(usize, Wave)>, Vec<(usize, Wave)>)>> {
        let n = if w.ray.dot(n) < 0.0 { -n } else { *n };
        let kt = w.k - n * w.k.dot(&n);
        let x = match kt.try_normalize(1e-13) {
            Some(x) => x,
            None => {
                let helper = if n.x.abs() < 0.9 { V3::x() } else { V3::y() };
                (helper - n * n.dot(&helper)).normalize()
            }
        };
        let y = n.cross(&x);
        let rot = Matrix3::from_rows(&[x.transpose(), y.transpose(), n.transpose()]);
        let m1 = self.place_medium(w.place, wl, mounts);
        let m2 = self.place_medium(next, wl, mounts);
        let tan = Tangential::new(kt.norm(), 0.0)?;
        let Ok(iface) = Interface::new(&rotated(&m1.medium, &rot), &rotated(&m2.medium, &rot), &tan) else { return Ok(None) };
        // The wave's rows in the incident modes (least squares on the tangential fields).
        let rc = rot.map(C::from);
        let kr = (rot * w.k).map(C::from);
        let f = [tangential(&iface.incident[0]), tangential(&iface.incident[1])];
        let mut g = Matrix2::<C>::zeros();
        for a in 0..2 {
            for b in 0..2 {
                g[(a, b)] = (0..4).map(|i| f[a][i].conj() * f[b][i]).sum();
            }
        }
        let Some(g_inv) = g.try_inverse() else { return Ok(None) };
        let mut proj = Matrix2::<C>::zeros(); // [incident mode][row]
        for (row, field) in w.fields.iter().enumerate() {
            if field.iter().all(|z| z.norm_sqr() == 0.0) {
                continue;
            }
            let e = rc * field;
            let h = cross_c(&kr, &e);
            let v = [e.x, e.y, h.x, h.y];
            let b =
                nalgebra::Vector2::new((0..4).map(|i| f[0][i].conj() * v[i]).sum::<C>(), (0..4).map(|i| f[1][i].conj() * v[i]).sum::<C>());
            let c = g_inv * b;
            proj[(0, row)] = c[0];
            proj[(1, row)] = c[1];
        }
        let scale = C::from(1.0 / w.ray.dot(&n).abs().max(1e-300).sqrt());
        let alpha = proj * w.amp;
        let t_amp = iface.t * alpha * scale;
        let r_amp = iface.r * alpha * scale;
        let back = rot.transpose();
        let build = |modes: &[Mode; 2], amps: &Matrix2<C>, place: Place, med: &Med, normal: V3, reflected: bool| -> Vec<(usize, Wave)> {
            let mut out: Vec<(usize, Wave)> = Vec::with_capacity(2);
            for (j, m) in modes.iter().enumerate() {
                if !m.propagating {
                    continue;
                }
                let sdir = m.ray_direction();
                let field = (back.map(C::from) * m.e) * C::from(sdir.z.abs().sqrt());
                let k = back * m.k_real();
                let ray = back * sdir;
                let decay = match med.absorption {
                    None => 0.0,
                    Some(kap) => {
                        let d = med.medium.dielectric_tensor() * field.map(|z| z.re);
                        let nd = d.norm_squared();
                        if nd > 0.0 {
                            k0 * (d.dot(&(kap * d)) / nd) * m.index() / m.q.re.abs()
                        } else {
                            0.0
                        }
                    }
                };
                let row_amp = [amps[(j, 0)], amps[(j, 1)]];
                // Modes of one wave vector (isotropic media, an optic axis: the crystal gives
                // them the same one) make one wave; nearly equal ones stay apart, so that a
                // replay at another wavelength finds the same children.
                if let Some((_, prev)) = out.iter_mut().find(|o| o.1.k == k) {
                    prev.fields[1] = field;
                    prev.amp[(1, 0)] = row_amp[0];
                    prev.amp[(1, 1)] = row_amp[1];
                    prev.decay[1] = decay;
                    continue;
                }
                let mut amp = Matrix2::zeros();
                amp[(0, 0)] = row_amp[0];
                amp[(0, 1)] = row_amp[1];
                out.push((
                    j,
                    Wave {
                        at: w.at,
                        k,
                        ray,
                        fields: [field, CVec3::zeros()],
                        amp,
                        decay: [decay, 0.0],
                        decay_normal: normal,
                        phase: w.phase,
                        place,
                        reflections: w.reflections + u16::from(reflected),
                        depth: w.depth + 1,
                        node: u32::MAX,
                    },
                ));
            }
            out
        };
        let transmitted = build(&iface.transmitted, &t_amp, next, &m2, n, false);
        let reflected = build(&iface.reflected, &r_amp, w.place, &m1, -n, true);
        Ok(Some((transmitted, reflected)))
    }

    /// [`Scene::children`] of a wave as the tree keeps them: transmitted children, the
    /// reflected ones through the Russian roulette; inside children are queued, those
    /// leaving the section become leaves; each kept child a node of the tree.
    #[allow(clippy::too_many_arguments)]
    fn cross(
        &self,
        w: &Wave,
        n: &V3,
        next: Place,
        k0: f64,
        wl: usize,
        mounts: (f64, f64),
        limits: &TreeLimits,
        r: &mut Pcg64,
        st: &mut SectionTracer,
    ) -> Result<()> {
        let Some((transmitted, reflected)) = self.children(w, n, next, k0, wl, mounts)? else {
            st.leaves.lost += w.power();
            return Ok(());
        };
        let absorbed = self.opaque(next);
        for (j, child) in transmitted {
            if absorbed {
                st.leaves.absorbed += child.power();
                continue;
            }
            self.keep(child, w.node, false, j, 1.0, limits.min_power, st);
        }
        for (j, mut child) in reflected {
            let p = child.power();
            if !limits.reflections {
                st.leaves.lost += p;
                continue;
            }
            let mut scale = 1.0;
            if limits.roulette > 0.0 && p < limits.roulette {
                // (the survivors carry the expected power of those dropped)
                if p == 0.0 || uniform(r) * limits.roulette >= p {
                    continue;
                }
                scale = (limits.roulette / p).sqrt();
                child.amp *= C::from(scale);
            }
            self.keep(child, w.node, true, j, scale, limits.min_power, st);
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn keep(&self, mut w: Wave, parent: u32, reflected: bool, mode: usize, scale: f64, min_power: f64, st: &mut SectionTracer) {
        let p = w.power();
        if p < min_power {
            st.leaves.lost += p;
            return;
        }
        let id = st.nodes.len() as u32;
        let leaf = match w.place {
            Place::Grain(_) => 0,
            Place::Above => 1,
            Place::Below => 2,
        };
        st.nodes.push(Node { reflected, mode, scale, step: None, leaf, children: Vec::new() });
        st.node_leaf.push(None);
        if parent != NO_PARENT {
            st.nodes[parent as usize].children.push(id);
        }
        w.node = id;
        match w.place {
            Place::Grain(_) => {
                st.made += 1;
                st.queue.push(Queued(p, st.made, Box::new(w)));
            }
            Place::Above | Place::Below => {
                let l = leaf_of(&w);
                if w.place == Place::Above {
                    st.leaves.top_power += p;
                    st.leaves.top.push(l);
                    st.node_leaf[id as usize] = Some(l);
                } else {
                    st.leaves.bottom_power += p;
                    st.leaves.bottom.push(l);
                }
            }
        }
    }

    /// Replays the last traced tree (`st`) at wavelength sample `wl` on its paths: every
    /// boundary solved again at `wl` where the tree crossed it (the same children, the
    /// roulette's same choices), the phases k₀ k·Δr with the wave vectors at `wl` over
    /// the traced displacements. The ray's geometry — where each child crosses each
    /// boundary, where it leaves — is the traced wavelength's: the lateral dispersion of
    /// refracted paths (Δn between wavelengths times the deflection, about 1 % of it
    /// across the visible) is neglected. The top leaves are left in `st.node_leaf`.
    pub fn replay_section(&self, ray: &SectionRay, wl: usize, st: &mut SectionTracer) -> Result<()> {
        let k0 = 2.0 * std::f64::consts::PI / (self.wavelengths_nm[wl] * 1e-3);
        let mounts = self.mount_indices(wl)?;
        st.node_leaf.iter_mut().for_each(|l| *l = None);
        st.replayed.clear();
        st.replayed.resize(st.nodes.len(), None);
        if st.nodes.is_empty() {
            return Ok(());
        }
        let Some(mut incident) = self.incident_wave(ray, wl, mounts)? else { return Ok(()) };
        incident.at = st.entry;
        st.replayed[0] = Some(incident);
        for i in 0..st.nodes.len() {
            let Some(mut w) = st.replayed[i].take() else { continue };
            if st.nodes[i].leaf == 1 {
                st.node_leaf[i] = Some(leaf_of(&w));
                continue;
            }
            let Some((step, normal, next)) = st.nodes[i].step else { continue };
            w.phase += k0 * w.k.dot(&step);
            let along = step.dot(&w.decay_normal);
            for (row, rate) in w.decay.iter().enumerate() {
                if *rate != 0.0 {
                    let f = C::from((-rate * along).exp());
                    w.amp[(row, 0)] *= f;
                    w.amp[(row, 1)] *= f;
                }
            }
            w.at += step;
            let Some((transmitted, reflected)) = self.children(&w, &normal, next, k0, wl, mounts)? else { continue };
            for k in 0..st.nodes[i].children.len() {
                let c = st.nodes[i].children[k] as usize;
                let (refl, mode, scale) = (st.nodes[c].reflected, st.nodes[c].mode, st.nodes[c].scale);
                let list = if refl { &reflected } else { &transmitted };
                if let Some((_, child)) = list.iter().find(|(j, _)| *j == mode) {
                    let mut child = *child;
                    child.amp *= C::from(scale);
                    st.replayed[c] = Some(child);
                }
            }
        }
        Ok(())
    }

    /// The illumination's wave in the mount below at `wl` (its point of entry not yet set),
    /// `None` when the plane layers below trap it.
    fn incident_wave(&self, ray: &SectionRay, wl: usize, mounts: (f64, f64)) -> Result<Option<Wave>> {
        let (below, _) = self.section_stack();
        let (s_st, c_st) = self.stage_sin_cos;
        let Some((tp, ts)) = self.plane_transmission(&below, wl, ray.sin_theta)? else { return Ok(None) };
        let az_s = ray.azimuth - s_st.atan2(c_st);
        let n_m = mounts.0;
        let q = (n_m * n_m - ray.sin_theta * ray.sin_theta).sqrt();
        let k = V3::new(ray.sin_theta * az_s.cos(), ray.sin_theta * az_s.sin(), q);
        let s_hat = V3::new(-az_s.sin(), az_s.cos(), 0.0);
        let p_hat = s_hat.cross(&k.normalize());
        let (ca, sa) = (ray.azimuth.cos(), ray.azimuth.sin());
        // Lab Jones input (x, y) → (p, s) in air (the condenser's lens mapping) → mount.
        let amp = Matrix2::new(C::from(tp * ca), C::from(tp * sa), C::from(-ts * sa), C::from(ts * ca));
        let scale = 1.0 / n_m.sqrt();
        let fields = [p_hat.map(C::from) * C::from(scale), s_hat.map(C::from) * C::from(scale)];
        Ok(Some(Wave {
            at: V3::zeros(),
            k,
            ray: k.normalize(),
            fields,
            amp,
            decay: [0.0; 2],
            decay_normal: V3::z(),
            phase: 0.0,
            place: Place::Below,
            reflections: 0,
            depth: 0,
            node: 0,
        }))
    }

    /// The top leaves of the last trace or replay, in the tree's order (`None`: the leaf
    /// is not there at that wavelength).
    pub fn section_leaves(st: &SectionTracer) -> impl Iterator<Item = Option<Leaf>> + '_ {
        st.nodes.iter().zip(&st.node_leaf).filter(|(n, _)| n.leaf == 1).map(|(_, l)| *l)
    }
}

/// A wave in an isotropic mount as a leaf: its power amplitudes along p̂ and ŝ of its
/// plane of incidence on z (azimuth of its tangential wave vector; 0 at normal incidence
/// in the frame the caller turns it to).
fn leaf_of(w: &Wave) -> Leaf {
    let (p_hat, s_hat) = ps_basis(&w.k);
    let n = w.k.norm();
    let mut ps = Matrix2::zeros();
    for (row, field) in w.fields.iter().enumerate() {
        let (a, b) = (dot_real(field, &p_hat) * n.sqrt(), dot_real(field, &s_hat) * n.sqrt());
        for i in 0..2 {
            ps[(0, i)] += w.amp[(row, i)] * a;
            ps[(1, i)] += w.amp[(row, i)] * b;
        }
    }
    Leaf { at: w.at.into(), k: w.k.into(), ps, phase: w.phase, reflections: w.reflections }
}

fn dot_real(a: &CVec3, b: &V3) -> C {
    a.x * b.x + a.y * b.y + a.z * b.z
}

/// p̂ and ŝ of a wave vector's plane of incidence on z (ŝ = ẑ × ρ̂, p̂ = ŝ × k̂; at
/// normal incidence ρ̂ = x̂).
pub fn ps_basis(k: &V3) -> (V3, V3) {
    let az = if k.x == 0.0 && k.y == 0.0 { 0.0 } else { k.y.atan2(k.x) };
    let s_hat = V3::new(-az.sin(), az.cos(), 0.0);
    (s_hat.cross(&k.normalize()), s_hat)
}

impl Scene {
    /// The light of the last traced ray's top leaves as it reaches the film, at
    /// wavelength sample `wl`: (where, intensity) pairs, intensities relative to the unit
    /// unpolarized source through the polars and the tube's plates.
    ///
    /// Unreflected children add coherently with those whose tangential wave vector lies
    /// within λ/(8p) of theirs (p the pixel, or the field stop in conoscopy: their
    /// relative phase changes by less than π/4 across it), and such a group lands at the
    /// power-weighted mean of its children's landing points (orthoscopy) or directions
    /// (conoscopy). A child that left parallel to the ray's own direction (within 1e-9 in
    /// the tangential wave vector, as a plate's faces give) lands at the ray's own film
    /// point, the undisturbed line's: a plane wave's children overlap wherever they left,
    /// which is what makes a plate, and the prism mosaic, uniform. A group landing within
    /// a thousandth of a pixel of its own point lands there. Reflected children each add
    /// as an intensity (the fringes of multiple reflections averaged: docs/optics.md's
    /// incoherent sum). Children outside the objective's aperture, or trapped in the plane
    /// layers above by total reflection, are lost.
    pub fn image_leaves(&self, ray: &SectionRay, wl: usize, st: &SectionTracer, out: &mut Vec<(Landing, f64)>) -> Result<()> {
        out.clear();
        let Some(sec) = self.section() else { return Ok(()) };
        let imaging = &sec.imaging;
        let conoscopic = self.spec.optics.is_conoscopic();
        let na = match self.spec.optics {
            crate::camera::Optics::Conoscopic { na, .. } => na,
            crate::camera::Optics::Orthoscopic => imaging.objective_na,
        };
        let (_, above) = self.section_stack();
        let (s_st, c_st) = self.stage_sin_cos;
        let stage = s_st.atan2(c_st);
        let az_in = ray.azimuth - stage;
        let kt_in = [ray.sin_theta * az_in.cos(), ray.sin_theta * az_in.sin()];
        let lambda_um = self.wavelengths_nm[wl] * 1e-3;
        let k0 = 2.0 * std::f64::consts::PI / lambda_um;
        let pixel = self.spec.film.pixel_um();
        let width = if conoscopic { imaging.field_stop_um.max(1.0) } else { pixel };
        let tol = lambda_um / (8.0 * width);
        let near = |a: [f64; 2], b: [f64; 2], t: f64| (a[0] - b[0]).hypot(a[1] - b[1]) <= t;
        let (x, y) = (ray.x_um + self.specimen_offset_um.0, ray.y_um + self.specimen_offset_um.1);
        let origin = V3::new(c_st * x + s_st * y, -s_st * x + c_st * y, ray.z_um);
        // Groups: (first member's tangential k, coherent, members (leaf, lab Jones)).
        let mut groups: Vec<Group> = Vec::new();
        for (i, leaf) in st.leaves.top.iter().enumerate() {
            let kt = [leaf.k[0], leaf.k[1]];
            let tau = kt[0].hypot(kt[1]);
            if tau > na {
                continue;
            }
            let Some((tp, ts)) = self.plane_transmission(&above, wl, tau)? else { continue };
            let az_s = if kt[0] == 0.0 && kt[1] == 0.0 { 0.0 } else { kt[1].atan2(kt[0]) };
            let (c, s) = ((az_s + stage).cos(), (az_s + stage).sin());
            let rotation = Matrix2::new(C::from(c), C::from(-s), C::from(s), C::from(c));
            let fresnel = Matrix2::new(C::from(tp), C::from(0.0), C::from(0.0), C::from(ts));
            let jones = rotation * fresnel * leaf.ps;
            let coherent = leaf.reflections == 0;
            match groups.iter_mut().find(|g| coherent && g.1 && near(g.0, kt, tol)) {
                Some(g) => g.2.push((i, jones)),
                None => groups.push((kt, coherent, vec![(i, jones)])),
            }
        }
        for (_, _, members) in &groups {
            let power = |i: usize| 0.5 * st.leaves.top[i].ps.iter().map(|z| z.norm_sqr()).sum::<f64>();
            let parallel = |i: usize| near([st.leaves.top[i].k[0], st.leaves.top[i].k[1]], kt_in, 1e-9);
            // The point the group's phases are referred to, and where it lands.
            let (point, landing) = if members.iter().all(|&(i, _)| parallel(i)) {
                (origin, Landing::Own)
            } else if conoscopic {
                let (mut kx, mut ky, mut wsum) = (0.0, 0.0, 0.0);
                for &(i, _) in members {
                    let (l, w) = (&st.leaves.top[i], power(i));
                    kx += l.k[0] * w;
                    ky += l.k[1] * w;
                    wsum += w;
                }
                if wsum <= 0.0 {
                    continue;
                }
                let (kx, ky) = (kx / wsum, ky / wsum);
                let tau = kx.hypot(ky);
                let l = &st.leaves.top[members[0].0];
                if near([kx, ky], kt_in, 1e-9) {
                    (V3::from(l.at), Landing::Own)
                } else {
                    let az = if tau == 0.0 { 0.0 } else { ky.atan2(kx) };
                    (V3::from(l.at), Landing::Direction(tau, az + stage))
                }
            } else {
                let (mut sum, mut wsum) = (V3::zeros(), 0.0);
                for &(i, _) in members {
                    let (l, w) = (&st.leaves.top[i], power(i));
                    let at = if parallel(i) { Some([origin.x, origin.y]) } else { imaging.landing(l.at, l.k) };
                    if let Some(p) = at {
                        sum += V3::new(p[0], p[1], imaging.focus_um) * w;
                        wsum += w;
                    }
                }
                if wsum <= 0.0 {
                    continue;
                }
                let p = sum / wsum;
                if (p.x - origin.x).hypot(p.y - origin.y) <= 1e-3 * pixel {
                    (origin, Landing::Own)
                } else {
                    // Specimen frame → lab.
                    let lab = [c_st * p.x - s_st * p.y - self.specimen_offset_um.0, s_st * p.x + c_st * p.y - self.specimen_offset_um.1];
                    (p, Landing::Point(lab))
                }
            };
            let mut j = Matrix2::<C>::zeros();
            for (i, jones) in members {
                let l = &st.leaves.top[*i];
                let k = V3::from(l.k);
                // Parallel children are referred to their own point along their plane wave.
                let phase = l.phase + k0 * k.dot(&(point - V3::from(l.at)));
                j += jones * crate::phase::phasor(phase);
            }
            let mut ch = super::trace::stack::Children::default();
            ch.push(super::trace::stack::Child {
                jones: j,
                phase: 0.0,
                offset_um: nalgebra::Vector2::zeros(),
                specimen_rate: 0.0,
                specimen_slope: nalgebra::Vector2::zeros(),
                specimen_decay: 0.0,
            });
            self.through_tube(wl, &mut ch)?;
            out.push((landing, self.polars.intensity(&ch.total_jones())));
        }
        Ok(())
    }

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
