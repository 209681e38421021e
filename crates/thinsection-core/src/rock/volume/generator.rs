//! The generator of a volume rock: seeds, log-normal volumes and fitted weights, laths,
//! minerals by area on three planes, orientations and twins (see the parent module's doc
//! and docs/rocks.md).

use super::cells::{fit_weights, Cells, FIT_MAX_ITERATIONS, FIT_VOXELS_PER_CELL};
use super::laths::{place_laths, LathGrid, Twin};
use super::surface::SurfaceSpec;
use super::{Volume, V3};
use crate::control::Control;
use crate::error::{Error, Result};
use crate::material::biaxial::{bunge, uniform_orientations};
use crate::rock::generate::{assign_minerals, normal, poisson, RockParams, Texture};
use crate::rock::twins::{twin_orientation, TwinGeometry};
use crate::rock::{check_size, Grain, Labels, MAX_GRAINS};
use crate::sampler::{rng, uniform};

/// Shape factor of the fitted Laguerre cells: their mean breadth over their
/// equivalent-sphere diameter (1 for spheres; measured for these cells by
/// `tests/section3d.rs`, the mean profile area of the mid-plane against its target).
pub const BREADTH_FACTOR: f64 = 1.05;
/// Stream purposes of the 3-D generator's random numbers (the 2-D generator's are
/// others: the same seed gives unrelated rocks in the two geometries).
const SEEDS3: u64 = 0x726f_636b_3353; // "rock3S"
const MINERALS3: u64 = 0x726f_636b_334d;
const TEXTURE3: u64 = 0x726f_636b_3354;
const TWINS3: u64 = 0x726f_636b_3357;
pub(super) const LATHS3: u64 = 0x726f_636b_334c;

/// Median equivalent-sphere diameter of the cells for a section of apparent grain size
/// G (the 2-D generator's `grain_size_um`) and spread σ: the mean profile area of a
/// plane section is E[V]/b̄ (DeHoff & Rhines, *Quantitative Microscopy*, 1968: N_A =
/// N_V b̄), for log-normal diameters D = D₀e^{σz} and breadth b = c·D
/// (c = [`BREADTH_FACTOR`]) (π/6)D₀²e^{4σ²}/c; equal to the 2-D target (π/4)G²e^{2σ²}
/// when D₀ = G √(3c/2) e^{−σ²}.
pub fn median_diameter_um(grain_size_um: f64, size_sigma: f64) -> f64 {
    grain_size_um * (1.5 * BREADTH_FACTOR).sqrt() * (-size_sigma * size_sigma).exp()
}

/// The seed box's half height: the section's half thickness and a margin of one large
/// grain (D₀e^σ) above and below.
fn box_half_height(p: &RockParams, thickness_um: f64) -> f64 {
    0.5 * thickness_um + median_diameter_um(p.grain_size_um, p.size_sigma) * p.size_sigma.exp()
}

/// Expected number of cells in the seed box of a `side`² map of `pixel_um` pixels.
pub fn expected_cells(p: &RockParams, side: u32, pixel_um: f64, thickness_um: f64) -> f64 {
    let l = side as f64 * pixel_um;
    let d0 = median_diameter_um(p.grain_size_um, p.size_sigma);
    let mean_v = std::f64::consts::PI / 6.0 * d0.powi(3) * (4.5 * p.size_sigma * p.size_sigma).exp();
    l * l * 2.0 * box_half_height(p, thickness_um) / mean_v
}

/// Work units (map-pixel labellings, as [`crate::rock::generate::work`]) of a volume rock.
pub fn work(p: &RockParams, side: u32, pixel_um: f64, thickness_um: f64) -> u64 {
    let n = expected_cells(p, side, pixel_um, thickness_um).max(1.0);
    let px = side as f64 * side as f64;
    let planes = if px <= PLANES_MAX_PIXELS { 3.0 } else { 1.0 };
    (px * planes * 2.0 + n * FIT_VOXELS_PER_CELL * FIT_MAX_ITERATIONS as f64 * 0.5).ceil() as u64
}

/// Maps up to this many pixels are measured on three planes (−d/3, 0, d/3), larger ones
/// on the mid-plane alone.
const PLANES_MAX_PIXELS: f64 = (1u64 << 22) as f64;

/// Checks a volume rock's parameters (beyond the 2-D generator's own checks).
pub fn validate(p: &RockParams, side: u32, pixel_um: f64, thickness_um: f64, key: &str) -> Result<()> {
    crate::rock::generate::validate(p, side, pixel_um, key)?;
    let n = expected_cells(p, side, pixel_um, thickness_um);
    if n > (MAX_GRAINS / 2) as f64 {
        return Err(Error::param(
            format!("{key}.grain_size_um"),
            p.grain_size_um,
            format!("gives ≈ {n:.0} cells in the section's volume, at most {}", MAX_GRAINS / 2),
        ));
    }
    Ok(())
}

/// A generated volume rock: its geometry, the mid-plane's labels and the grain table.
pub type VolumeRock = (Volume, Labels, Vec<Grain>);

/// Generates the rock of `p` in three dimensions for a `side`² map of `pixel_um` pixels
/// and a section `thickness_um` thick (see the module doc and docs/rocks.md): seeds of a
/// Poisson process in the box, log-normal volumes by [`median_diameter_um`], weights fitted
/// on a coarse voxel raster, laths as boxes, minerals by the area of the cells on three
/// planes of the section (−d/3, 0, d/3) against the modes, orientations and twins as the
/// 2-D generator draws them.
pub fn generate(
    p: &RockParams,
    side: u32,
    pixel_um: f64,
    thickness_um: f64,
    surfaces: &SurfaceSpec,
    key: &str,
    ctl: &Control,
) -> Result<VolumeRock> {
    let mut sorted = p.clone();
    sorted.minerals.sort_by(|a, b| a.name.cmp(&b.name));
    let p = &sorted;
    check_size(key, side, side, pixel_um)?;
    validate(p, side, pixel_um, thickness_um, key)?;
    let part = ctl.part(work(p, side, pixel_um, thickness_um));
    let ctl = &part;
    ctl.check()?;
    let l = side as f64 * pixel_um;
    let half = 0.5 * l;
    let hz = box_half_height(p, thickness_um);

    // Seeds and target volumes.
    let mut r = rng(p.seed, 0, SEEDS3);
    let n = poisson(&mut r, expected_cells(p, side, pixel_um, thickness_um)).max(1) as usize;
    let d0 = median_diameter_um(p.grain_size_um, p.size_sigma);
    let mut seeds = Vec::with_capacity(n);
    let mut targets = Vec::with_capacity(n);
    for _ in 0..n {
        seeds.push(V3::new((uniform(&mut r) - 0.5) * l, (uniform(&mut r) - 0.5) * l, (2.0 * uniform(&mut r) - 1.0) * hz));
        let d = d0 * (p.size_sigma * normal(&mut r)).exp();
        targets.push(std::f64::consts::PI / 6.0 * d * d * d);
    }
    let total: f64 = targets.iter().sum();
    let box_volume = l * l * 2.0 * hz;
    targets.iter_mut().for_each(|v| *v *= box_volume / total);
    let weights = fit_weights(&seeds, &targets, half, hz, ctl)?;
    let cells = Cells::new(seeds.clone(), &weights, half);

    let (top, bottom) = super::surface::surfaces(0.5 * thickness_um, surfaces);
    let mut volume = Volume {
        half_side: half,
        reach: half + 4.0 * thickness_um + 50.0,
        half_thickness: 0.5 * thickness_um,
        cells,
        cell_grain: (0..n as u32).collect(),
        laths: Vec::new(),
        lath_grain: Vec::new(),
        lath_grid: LathGrid::default(),
        twins: Vec::new(),
        top,
        bottom,
    };
    volume.twins = vec![None; n];

    // The planes the modes are measured on.
    let planes: Vec<f64> =
        if (side as f64).powi(2) <= PLANES_MAX_PIXELS { vec![-thickness_um / 3.0, 0.0, thickness_um / 3.0] } else { vec![0.0] };
    let mut area = vec![0u64; n];
    let mut plane_ids: Vec<Labels> = Vec::with_capacity(planes.len());
    for &z in &planes {
        ctl.check()?;
        let lab = volume.plane_labels(side, pixel_um, z);
        ctl.advance(side as u64 * side as u64);
        for &id in &lab.ids {
            area[id as usize] += 1;
        }
        plane_ids.push(lab);
    }

    // Laths: boxes on top of the cells, placed until every lath mineral's deficit of
    // area (over the planes) is met.
    let (laths, covered) = place_laths(p, &mut volume, &plane_ids, pixel_um, thickness_um, n, ctl)?;
    let parents = n + laths.len();
    // Visible areas: the cells' less what the laths cover of them.
    let mut area_all: Vec<u64> = area.iter().zip(&covered).map(|(a, c)| a - c).collect();
    area_all.extend(laths.iter().map(|t| t.shown));

    // Minerals of the cells by their visible area on the planes.
    let total_px = (side as f64).powi(2) * planes.len() as f64;
    let deficit: Vec<f64> = p.minerals.iter().map(|m| if m.aspect > 1.0 { f64::NEG_INFINITY } else { m.mode * total_px }).collect();
    let mut minerals = assign_minerals(deficit, &area_all[..n], p.seed ^ MINERALS3);
    minerals.extend(laths.iter().map(|t| t.mineral));

    // Orientations.
    let mut euler: Vec<[f64; 3]> = match p.texture {
        Texture::Uniform => uniform_orientations(p.seed ^ TEXTURE3, n),
        Texture::Fibre { axis, crystal_axis, kappa } => {
            let mut r = rng(p.seed, 0, TEXTURE3);
            (0..n)
                .map(|_| {
                    crate::rock::generate::fibre_orientation(
                        &mut r,
                        &V3::from(axis).normalize(),
                        &V3::from(crystal_axis).normalize(),
                        kappa,
                    )
                })
                .collect()
        }
    };
    euler.extend(laths.iter().map(|t| t.euler_deg));
    let mut grains: Vec<Grain> = (0..parents)
        .map(|i| Grain {
            mineral: p.minerals[minerals[i]].name.clone(),
            euler_deg: euler[i],
            parent: i as u32,
            twin: None,
            input_id: None,
            input_phase: None,
        })
        .collect();
    volume.twins = vec![None; parents];

    // Twins: composition planes in three dimensions through the grain's seed (a lath's
    // centre).
    let origins: Vec<V3> = seeds.iter().copied().chain(laths.iter().map(|t| t.centre)).collect();
    let mut r = rng(p.seed, 0, TWINS3);
    for i in 0..parents {
        let Some(law) = p.minerals[minerals[i]].twin else { continue };
        let (xi, phase) = (uniform(&mut r), uniform(&mut r));
        if xi >= p.twin_fraction || area_all[i] == 0 {
            continue;
        }
        let geo: TwinGeometry = law.geometry(&grains[i].mineral, key)?;
        let member = grains.len() as u32;
        grains.push(Grain {
            mineral: grains[i].mineral.clone(),
            euler_deg: twin_orientation(grains[i].euler_deg, &geo.axis),
            parent: i as u32,
            twin: Some(law),
            input_id: None,
            input_phase: None,
        });
        let normal = (bunge(grains[i].euler_deg).transpose() * geo.plane_normal).normalize();
        volume.twins[i] = Some(Twin {
            normal,
            origin: origins[i],
            lamellae: geo.polysynthetic.then_some((phase * p.twin_spacing_um, p.twin_spacing_um)),
            member,
        });
    }
    volume.twins.resize(grains.len(), None);
    ctl.check()?;
    let labels = volume.plane_labels(side, pixel_um, 0.0);
    part.finish();
    Ok((volume, labels, grains))
}
