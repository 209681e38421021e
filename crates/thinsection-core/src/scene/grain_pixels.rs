//! The normal-incidence grain path of a rock. At normal incidence every grain is a
//! uniform plate, and the stage only turns it:
//!
//! - **Stage angles share the grains' optics.** With every layer on the stage but the
//!   rock isotropic, the stage's stack for grain g at wavelength λ is one lab Jones
//!   matrix, M_θ = R(θ) M₀ R(θ)ᵀ (R the stage rotation: the crystal, and so its
//!   eigenmodes, turn about the normal, and isotropic interfaces at normal incidence do
//!   not see the turn). M₀ (the stage at 0) is traced once per grain and wavelength
//!   sample and kept across the scenes of a stage series ([`shared_grain_jones`]); a
//!   scene's grain spectrum is then |ô · T R M₀ Rᵀ · î|² summed over the polars'
//!   channels, T the tube's plates (Σ_children J e^{iφ}, a global phase dropped).
//! - **A pixel adds each grain under it once**: Σ_g n_g·w·S_g, n_g its quadrature
//!   points in grain g ([`Scene::add_pixel_spectra`]).
//!
//! Both equal the ray-by-ray trace up to rounding (the phases are taken at the rock's
//! thickness directly, not from a 1 µm reference entry: differences ~1e-13).

use super::specimen::LocalCrystal;
use super::tracing::SceneTracer;
use super::{Layer, RockGrains, Scene, SceneSpec};
use crate::camera::FilmRay;
use crate::crystal::{Tangential, C};
use crate::error::{Error, Result};
use crate::rock::GrainMap;
use nalgebra::Matrix2;
use std::sync::{Arc, Mutex, OnceLock};

/// Most distinct grains grouped per pixel; a pixel meeting more (never at a sensible
/// supersampling) adds its remaining points one by one.
const MAX_GROUPS: usize = 16;

/// Per grain of a rock, M₀ at every wavelength sample (see the module doc), filled on
/// first use by whichever thread meets the grain (the values do not depend on which).
#[derive(Debug)]
pub(super) struct GrainJones {
    /// The scene's spec with the stage angle and the polars cleared (M₀ depends on
    /// neither); `None` when not memoised.
    key: Option<SceneSpec>,
    cells: Vec<OnceLock<Box<[Matrix2<C>]>>>,
}

/// The M₀ table for `spec` (a rock of `grains` table entries): shared with the other
/// scenes of the same rock that differ only in stage angle and polars (the last two
/// kept; generated rocks only, whose spec is small), else a fresh one.
pub(super) fn shared_grain_jones(spec: &SceneSpec, grains: usize) -> Arc<GrainJones> {
    let fresh = |key| Arc::new(GrainJones { key, cells: (0..grains).map(|_| OnceLock::new()).collect() });
    let generated = spec.layers.iter().any(|l| matches!(l, super::LayerSpec::Rock { grains: RockGrains::Generated(_), .. }));
    if !generated {
        return fresh(None);
    }
    let mut key = SceneSpec { stage_deg: 0.0, polarizer_deg: None, analyzer_deg: None, ..spec.clone() };
    for l in &mut key.layers {
        if let super::LayerSpec::Rock { grains: RockGrains::Generated(p), .. } = l {
            p.minerals.sort_by(|a, b| a.name.cmp(&b.name)); // taken by name, in any order
        }
    }
    static MEMO: Mutex<Vec<Arc<GrainJones>>> = Mutex::new(Vec::new());
    const KEEP: usize = 2;
    let mut memo = MEMO.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(hit) = memo.iter().find(|j| j.key.as_ref() == Some(&key) && j.cells.len() == grains) {
        return Arc::clone(hit);
    }
    let j = fresh(Some(key));
    memo.push(Arc::clone(&j));
    if memo.len() > KEEP {
        memo.remove(0);
    }
    j
}

/// Whether stage angles may share M₀: every layer on the stage but the specimen is
/// isotropic (the tube's plates are not in `layers`).
pub(super) fn stage_shares_grains(layers: &[Layer]) -> bool {
    layers.iter().all(|l| !matches!(l, Layer::Uniform { frame: Some(_), .. }))
}

impl Scene {
    /// Adds `weight ×` the spectrum of every ray of `rays` (one pixel's points) to `out`
    /// (one value per wavelength sample), as [`Scene::add_spectrum`] ray by ray; rays at
    /// normal incidence through a rock's grain are grouped by grain.
    pub fn add_pixel_spectra(&self, rays: &[FilmRay], st: &mut SceneTracer, weight: f64, out: &mut [f64]) -> Result<()> {
        let Some(map) = self.grain_map() else {
            return rays.iter().try_for_each(|r| self.add_spectrum(r, st, weight, out));
        };
        let (s, c) = self.stage_sin_cos;
        let (dx, dy) = self.specimen_offset_um;
        // (grain, points, first ray) in order of first appearance: deterministic.
        let mut groups: [(u32, u32, usize); MAX_GROUPS] = [(0, 0, 0); MAX_GROUPS];
        let mut n = 0;
        for (i, ray) in rays.iter().enumerate() {
            let (x, y) = (ray.x_um + dx, ray.y_um + dy); // as `specimen_at`
            let id = if ray.tangential.tau() == 0.0 { map.grain_at(c * x + s * y, -s * x + c * y) } else { None };
            match id.map(|id| (id, groups[..n].iter().position(|g| g.0 == id))) {
                Some((_, Some(k))) => groups[k].1 += 1,
                Some((id, None)) if n < MAX_GROUPS => {
                    groups[n] = (id, 1, i);
                    n += 1;
                }
                _ => self.add_spectrum(ray, st, weight, out)?,
            }
        }
        for &(_, count, first) in &groups[..n] {
            let ray = &rays[first];
            let local = self.specimen_at(ray.x_um, ray.y_um);
            // `specimen_at` finds the same grain (the same rotation of the same point).
            let spectrum = self.grain_spectrum(ray, local, st)?.ok_or_else(|| Error::Scene("rock: grain lookup disagrees".into()))?;
            let w = count as f64 * weight;
            for (o, x) in out.iter_mut().zip(spectrum) {
                *o += w * x;
            }
        }
        Ok(())
    }

    /// Grain `id`'s spectrum at normal incidence from the shared M₀ table (see the
    /// module doc); `None` when this scene does not share one.
    pub(super) fn grain_spectrum_shared(&self, map: &GrainMap, id: u32, st: &mut SceneTracer) -> Result<Option<Box<[f64]>>> {
        let Some(table) = &self.grain_jones else { return Ok(None) };
        let Some(cell) = table.cells.get(id as usize) else { return Ok(None) };
        let m0 = match cell.get() {
            Some(m) => m,
            None => {
                let (material, frame) = map.crystal(id);
                let local = LocalCrystal { material, frame, thickness_um: map.thickness_um(), grain: Some(id) };
                let tracer = st.stack_tracer();
                let mut m = Vec::with_capacity(self.wavelengths_nm.len());
                for (wl, &lambda) in self.wavelengths_nm.iter().enumerate() {
                    self.media_at(Some(local), wl, &mut tracer.media);
                    tracer.trace(&Tangential::NORMAL, lambda)?;
                    m.push(tracer.children.total_jones());
                }
                // Two threads may both trace it: the same values, one is kept.
                cell.get_or_init(|| m.into_boxed_slice())
            }
        };
        let (s, c) = self.stage_sin_cos;
        let r = Matrix2::new(C::from(c), C::from(-s), C::from(s), C::from(c));
        let rt = r.transpose();
        let spectrum = m0
            .iter()
            .enumerate()
            .map(|(wl, m)| {
                let lab = r * m * rt;
                let total = match self.tube_children.get(wl) {
                    Some(tube) => tube.total_jones() * lab,
                    None => lab,
                };
                self.polars.intensity(&total)
            })
            .collect();
        Ok(Some(spectrum))
    }
}
