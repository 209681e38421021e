//! Rocks: thin sections of many grains. A [`GrainMap`] is a label raster (which grain
//! each point of the section belongs to) and a grain table (each grain's mineral and
//! Bunge Euler angles, resolved to a material index and a principal frame). Grains are
//! generated ([`generate`]: a Laguerre tessellation with modal proportions and a texture)
//! or given (a label image and a table, or an EBSD map: [`import`]); [`twins`] splits
//! grains into twin members.
//!
//! **Raster.** `width × height` pixels of `pixel_um` µm, row 0 at the **top** (as the
//! film), the map centred on the specimen origin: pixel (col, row) covers
//! x ∈ [(col − w/2) p, (col + 1 − w/2) p], y ∈ [(h/2 − row − 1) p, (h/2 − row) p] in the
//! specimen frame (x right, y up, before the stage turns it). Labels are u32 indices into
//! the grain table. Outside the map there is no crystal: the ray crosses the mounting
//! medium only (a generated map covers the field at every stage angle, so this is seen
//! only with imported maps smaller than the field).
//!
//! **Orientations.** Bunge (φ1, Φ, φ2), g = R_z(φ2) R_x(Φ) R_z(φ1) takes specimen-frame
//! coordinates to crystal-frame coordinates (x ∥ a*, z ∥ c, y = z × x), as EBSD data,
//! orix and MTEX. A grain's principal frame in the specimen frame is gᵀ (uniaxial: the
//! crystal axes, c third) or gᵀ·F (biaxial, F the mineral's optic frame), as a
//! single-crystal specimen's `euler_deg`.
//!
//! **Optics of grain boundaries.** Boundaries are vertical (normal to the section), and a
//! ray sees the grain at its entry point, through the full thickness, as a plate of that
//! grain. Neglected: the walk-off of a ray across a boundary within the section (at most
//! d·tan θ, ≈ 2 µm for 30 µm of calcite at normal incidence, more in conoscopy), inclined
//! boundaries and twin composition planes (their traces are taken in the section plane),
//! grains overlapping within the thickness, and diffraction at boundaries. Because each
//! ray sees one grain, the `map`, `coherent` and `analytic` estimators agree at
//! boundaries to within their pixel sampling.

pub mod fabric;
pub mod features;
pub mod generate;
pub mod import;
pub mod presets;
pub mod twins;
pub mod volume;

use crate::error::{Error, Result};
use crate::film::{MAX_FILM_PIXELS, MAX_FILM_SIDE};
use crate::material::biaxial::bunge;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
pub use twins::TwinLaw;

/// Largest grain-map side in pixels: twice the film's, so that a map at film resolution
/// covers the largest film's field at every stage angle (its diagonal, √2 × the side).
pub const MAX_MAP_SIDE: u32 = 2 * MAX_FILM_SIDE;
/// Largest number of grain-map pixels (4 × the film's: 256 MiB of u32 labels).
pub const MAX_MAP_PIXELS: u64 = 4 * MAX_FILM_PIXELS;
/// Largest grain table (twin members included).
pub const MAX_GRAINS: usize = 1 << 20;

/// One entry of the grain table: a grain, or one member of a twinned grain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grain {
    pub mineral: String,
    /// Bunge Euler angles [φ1, Φ, φ2], degrees.
    pub euler_deg: [f64; 3],
    /// The grain this entry belongs to: its own id for an untwinned grain or a twin's
    /// host, the host's id for a twin member.
    pub parent: u32,
    /// The twin law relating this member to its parent (`None` for the parent itself).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twin: Option<TwinLaw>,
    /// An imported grain's id in its input: the label image's value (and the table's
    /// `id`); `None` for generated and EBSD grains.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_id: Option<u32>,
    /// An EBSD grain's phase as its file names it (the key of `rock.phases`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_phase: Option<String>,
}

/// A label raster (see the module doc for its geometry).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Labels {
    pub width: u32,
    pub height: u32,
    pub pixel_um: f64,
    /// Row-major, row 0 at the top; `width × height` grain ids.
    pub ids: Vec<u32>,
}

impl Labels {
    /// Checks the raster's size against the limits; `key` names it in messages.
    pub fn validate(&self, key: &str) -> Result<()> {
        check_size(key, self.width, self.height, self.pixel_um)?;
        let n = self.width as u64 * self.height as u64;
        if self.ids.len() as u64 != n {
            return Err(Error::param(format!("{key}.ids"), self.ids.len(), format!("must hold width × height = {n} labels")));
        }
        Ok(())
    }
}

/// Checks a map of `width × height` pixels of `pixel_um` µm against [`MAX_MAP_SIDE`] and
/// [`MAX_MAP_PIXELS`].
pub fn check_size(key: &str, width: u32, height: u32, pixel_um: f64) -> Result<()> {
    if !(pixel_um.is_finite() && pixel_um > 0.0) {
        return Err(Error::param(format!("{key}.pixel_um"), pixel_um, "must be a positive number of µm"));
    }
    for (name, v) in [("width", width), ("height", height)] {
        if v == 0 || v > MAX_MAP_SIDE {
            return Err(Error::param(format!("{key}.{name}"), v, format!("a grain map side must be 1-{MAX_MAP_SIDE} pixels")));
        }
    }
    let n = width as u64 * height as u64;
    if n > MAX_MAP_PIXELS {
        return Err(Error::param(
            format!("{key}.size"),
            format!("{width}x{height}"),
            format!("a grain map has at most {MAX_MAP_PIXELS} pixels"),
        ));
    }
    Ok(())
}

/// The largest label of a raster, remembered for the rasters alive in this process (a
/// `Weak` that still upgrades to the same allocation is the same raster: its ids are
/// immutable behind the `Arc`).
fn largest_id(labels: &Arc<Labels>) -> u32 {
    use std::sync::{Mutex, Weak};
    static SEEN: Mutex<Vec<(Weak<Labels>, u32)>> = Mutex::new(Vec::new());
    let mut seen = SEEN.lock().unwrap_or_else(|e| e.into_inner());
    seen.retain(|(w, _)| w.strong_count() > 0);
    if let Some((_, m)) = seen.iter().find(|(w, _)| w.upgrade().is_some_and(|l| Arc::ptr_eq(&l, labels))) {
        return *m;
    }
    let m = labels.ids.iter().copied().max().unwrap_or(0);
    seen.push((Arc::downgrade(labels), m));
    m
}

/// A rock's grains, resolved: the raster, the grain table, and per grain its material
/// index (into the scene's material table) and principal frame in the specimen frame.
/// Held once by the scene and read by every thread.
#[derive(Debug, Clone)]
pub struct GrainMap {
    labels: Arc<Labels>,
    grains: Arc<Vec<Grain>>,
    /// Per grain: material index, principal axes (columns) in the specimen frame.
    crystals: Vec<(usize, Matrix3<f64>)>,
    thickness_um: f64,
    /// A featured rock's ground truth per entry ([`features::domains_of`]).
    domains: Option<Arc<Vec<features::Domain>>>,
}

impl GrainMap {
    /// A grain map from a raster and its table. `material(name)` gives a mineral's index
    /// in the scene's material table and its principal axes (columns) in the crystal
    /// frame: the identity for a uniaxial mineral, the optic frame for a biaxial one.
    /// `key` names the map in messages.
    /// The raster and table are shared, not copied (a generated rock's with the memo of
    /// [`generate::shared`], an imported map's with its scene file).
    pub fn new(
        labels: Arc<Labels>,
        grains: Arc<Vec<Grain>>,
        thickness_um: f64,
        key: &str,
        mut material: impl FnMut(&str) -> Result<(usize, Matrix3<f64>)>,
    ) -> Result<GrainMap> {
        labels.validate(&format!("{key}.labels"))?;
        if grains.is_empty() || grains.len() > MAX_GRAINS {
            return Err(Error::param(format!("{key}.grains"), grains.len(), format!("a grain table holds 1-{MAX_GRAINS} grains")));
        }
        // The largest id first (a vectorised scan, once per raster: the tiles and angles of a
        // slide share one), the offending pixel only if it is bad.
        let largest = largest_id(&labels);
        if let Some((i, id)) =
            (largest as usize >= grains.len()).then(|| labels.ids.iter().enumerate().find(|(_, &id)| id as usize >= grains.len())).flatten()
        {
            let (col, row) = (i % labels.width as usize, i / labels.width as usize);
            return Err(Error::param(
                format!("{key}.labels"),
                id,
                format!("grain id at pixel (col {col}, row {row}) is missing from the grain table (ids 0-{})", grains.len() - 1),
            ));
        }
        let mut known: Vec<(String, (usize, Matrix3<f64>))> = Vec::new();
        let mut crystals = Vec::with_capacity(grains.len());
        for (i, g) in grains.iter().enumerate() {
            let k = format!("{key}.grains[{i}]");
            if g.euler_deg.iter().any(|a| !a.is_finite()) {
                return Err(Error::param(format!("{k}.euler_deg"), format!("{:?}", g.euler_deg), "must be three finite angles in degrees"));
            }
            let parent = g.parent as usize;
            let own = parent == i;
            if parent >= grains.len() || grains[parent].parent as usize != parent || (own && g.twin.is_some()) {
                return Err(Error::param(
                    format!("{k}.parent"),
                    g.parent,
                    "must be the grain's own id (no twin law) or the id of its host grain (a twin member with its law, or a domain of the grain)",
                ));
            }
            let resolved = match known.iter().find(|(n, _)| *n == g.mineral) {
                Some((_, r)) => *r,
                None => {
                    let r = material(&g.mineral)?;
                    known.push((g.mineral.clone(), r));
                    r
                }
            };
            crystals.push((resolved.0, bunge(g.euler_deg).transpose() * resolved.1));
        }
        let domains = features::domains_of(&grains).filter(|d| d.len() == grains.len());
        Ok(GrainMap { labels, grains, crystals, thickness_um, domains })
    }

    pub fn labels(&self) -> &Labels {
        &self.labels
    }

    pub fn grains(&self) -> &[Grain] {
        &self.grains
    }

    /// Each entry's ground truth for a rock with grain features ([`features`]); `None`
    /// for other rocks (their entries are grains and twin members).
    pub fn domains(&self) -> Option<&[features::Domain]> {
        self.domains.as_deref().map(Vec::as_slice)
    }

    pub fn thickness_um(&self) -> f64 {
        self.thickness_um
    }

    /// The grain at specimen-frame point (x, y), µm; `None` outside the map.
    #[inline]
    pub fn grain_at(&self, x_um: f64, y_um: f64) -> Option<u32> {
        let l = &self.labels;
        let (col, row) = self.cell(x_um, y_um);
        // On [0, side) truncation is the floor (and needs no call to libm's floor).
        if col >= 0.0 && row >= 0.0 && col < l.width as f64 && row < l.height as f64 {
            Some(l.ids[row as usize * l.width as usize + col as usize])
        } else {
            None
        }
    }

    /// Fractional (column, row) of the label raster at specimen-frame point (x, y), µm.
    #[inline(always)]
    fn cell(&self, x_um: f64, y_um: f64) -> (f64, f64) {
        let l = &self.labels;
        (x_um / l.pixel_um + 0.5 * l.width as f64, 0.5 * l.height as f64 - y_um / l.pixel_um)
    }

    /// The grain [`GrainMap::grain_at`] gives at every point whose coordinates lie within
    /// those of `corners` (each coordinate between the corners' least and greatest), if
    /// all those cells of the raster, at most 4 × 4, hold one grain; else `None`. The
    /// lookup is monotone in each coordinate, so the bound holds in floating point.
    pub fn grain_within(&self, corners: &[(f64, f64)]) -> Option<u32> {
        let l = &self.labels;
        let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
        for &(x, y) in corners {
            let (c, r) = self.cell(x, y);
            lo = (lo.0.min(c), lo.1.min(r));
            hi = (hi.0.max(c), hi.1.max(r));
        }
        let inside = lo.0 >= 0.0 && lo.1 >= 0.0 && hi.0 < l.width as f64 && hi.1 < l.height as f64;
        let (c0, r0, c1, r1) = (lo.0 as usize, lo.1 as usize, hi.0 as usize, hi.1 as usize);
        if !inside || c1 - c0 >= 4 || r1 - r0 >= 4 {
            return None;
        }
        let w = l.width as usize;
        let id = l.ids[r0 * w + c0];
        (r0..=r1).all(|r| l.ids[r * w + c0..=r * w + c1].iter().all(|&g| g == id)).then_some(id)
    }

    /// Grain `id`'s material index and principal axes (columns) in the specimen frame.
    #[inline]
    pub fn crystal(&self, id: u32) -> (usize, Matrix3<f64>) {
        self.crystals[id as usize]
    }

    /// Grain `id`'s c axis (crystal z) in the specimen frame: the third row of g.
    pub fn c_axis(&self, id: u32) -> Vector3<f64> {
        bunge(self.grains[id as usize].euler_deg).row(2).transpose()
    }

    /// Pixels per grain id (twin members counted apart; add them up by `parent`).
    pub fn areas_px(&self) -> Vec<u64> {
        let mut a = vec![0u64; self.grains.len()];
        for &id in &self.labels.ids {
            a[id as usize] += 1;
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(mineral: &str) -> Vec<Grain> {
        vec![Grain { mineral: mineral.into(), euler_deg: [10.0, 20.0, 30.0], parent: 0, twin: None, input_id: None, input_phase: None }]
    }

    #[test]
    fn raster_geometry_row_zero_at_the_top() {
        let labels = Labels { width: 2, height: 2, pixel_um: 10.0, ids: vec![0, 1, 2, 3] };
        let grains: Vec<Grain> = (0..4).map(|i| Grain { parent: i, ..one("quartz")[0].clone() }).collect();
        let m = GrainMap::new(labels.into(), grains.into(), 30.0, "rock", |_| Ok((0, Matrix3::identity()))).unwrap();
        assert_eq!(m.grain_at(-5.0, 5.0), Some(0));
        assert_eq!(m.grain_at(5.0, 5.0), Some(1));
        assert_eq!(m.grain_at(-5.0, -5.0), Some(2));
        assert_eq!(m.grain_at(5.0, -5.0), Some(3));
        assert_eq!(m.grain_at(20.5, 0.0), None);
    }

    #[test]
    fn bad_tables_name_the_key() {
        let labels = Labels { width: 1, height: 2, pixel_um: 1.0, ids: vec![0, 3] };
        let e = GrainMap::new(labels.clone().into(), one("quartz").into(), 30.0, "rock", |_| Ok((0, Matrix3::identity())))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("rock.labels = 3: grain id at pixel (col 0, row 1) is missing"), "{e}");
        let mut g = one("quartz");
        g[0].euler_deg[1] = f64::NAN;
        let ok = Labels { ids: vec![0, 0], ..labels };
        let e = GrainMap::new(ok.into(), g.into(), 30.0, "rock", |_| Ok((0, Matrix3::identity()))).unwrap_err().to_string();
        assert!(e.starts_with("rock.grains[0].euler_deg"), "{e}");
        assert!(check_size("rock", MAX_MAP_SIDE + 1, 1, 1.0).is_err());
        assert!(check_size("rock", MAX_MAP_SIDE, MAX_MAP_SIDE, 1.0).unwrap_err().to_string().contains("at most"));
    }
}
