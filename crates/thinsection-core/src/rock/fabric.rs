//! What the rock library ([`super::presets`]) needs of the generator beyond one size
//! distribution and random lath orientations:
//!
//! - **Per-mineral grain sizes** (`rock.sizes`, a factor sᵢ per mineral, default 1): the
//!   grains of mineral i have equivalent-circle diameters D = sᵢ·G·exp(σz), so that a
//!   mineral with a large factor forms phenocrysts or porphyroblasts in a fine groundmass
//!   (a bimodal distribution) and one with a small factor fine interstitial grains. A
//!   rock with any factor other than 1 gives its seeds their minerals before the
//!   tessellation: equant mineral i gets Nᵢ = max(1, round(Eᵢ)) seeds, Eᵢ = (fᵢ/F)·L²/E[Aᵢ]
//!   (fᵢ its mode, F the equant minerals' total, E[Aᵢ] = (π/4)(sᵢG)²·e^{2σ²}), their target
//!   areas scaled to add up to (fᵢ/F)·L², so the weight fit gives each mineral its mode
//!   whatever the few large grains drew. Laths of a lath mineral take its factor too, and
//!   are placed largest factor first (phenocryst laths before the groundmass's microlites,
//!   which then fill between them). The cells of an equant mineral of factor > 1 (a
//!   phenocryst, a porphyroblast) are not crossed by laths: their targets are their modes
//!   (fᵢ·L²), the other equant minerals sharing the rest, (fᵢ/F_u)(1 − F_p)·L², so that
//!   the laths, covering F_l/(1 − F_p) of the rest, leave each its mode (F_p, F_u: the
//!   total modes of the protected and the other equant minerals). A rock whose factors
//!   are all 1 is generated as before (its minerals by visible area).
//! - **Sheet silicates as laths** (micas and chlorites with `aspect` > 1): a flake seen
//!   edge-on in a section cut across the foliation, its sheet normal in the section plane
//!   and normal to the lath's length, so that the basal cleavage and the lath's length run
//!   together, as in a schist cut normal to its foliation (with `lineation_deg`: every
//!   flake along the foliation's trace); within the sheet, a and b take a uniform random
//!   direction (a turn about the sheet normal), so that a flake's birefringence lies
//!   between n_β − n_α and n_γ − n_α and the flakes differ in colour. The sheet
//!   normal c* is taken as the frame's z (∥ c), which it is within 5° in micas (β ≈ 95°:
//!   Deer, Howie & Zussman, An Introduction to the Rock-Forming Minerals, 2013).

use super::generate::{normal, Diagram, MineralMode, RockParams, MIN_FEATURE_PX};
use crate::control::Part;
use crate::error::{Error, Result};
use crate::sampler::uniform;
use nalgebra::{Matrix3, Vector3};
use rand_pcg::Pcg64;

/// Smallest and largest per-mineral size factor.
pub const MIN_SIZE: f64 = 0.05;
pub const MAX_SIZE: f64 = 20.0;

/// The sheet silicates (canonical names) whose laths are flakes (see the module doc).
const SHEETS: &[&str] = &["muscovite", "biotite", "phlogopite", "clinochlore", "penninite"];

/// Whether any mineral of `p` has a size factor other than 1.
pub fn is_sized(p: &RockParams) -> bool {
    p.minerals.iter().any(|m| m.size != 1.0)
}

/// E[A] of a grain of size factor `s`: (π/4)(sG)²·e^{2σ²}, µm².
fn mean_area(p: &RockParams, s: f64) -> f64 {
    std::f64::consts::FRAC_PI_4 * (s * p.grain_size_um).powi(2) * (2.0 * p.size_sigma * p.size_sigma).exp()
}

/// Per mineral, whether its cells are protected from laths (see the module doc): equant
/// minerals of factor > 1 in a rock with laths and other equant minerals.
pub fn protected(p: &RockParams) -> Vec<bool> {
    let laths = p.minerals.iter().any(|m| m.aspect > 1.0);
    let big = |m: &MineralMode| m.aspect == 1.0 && m.size > 1.0;
    let others = p.minerals.iter().any(|m| m.aspect == 1.0 && !big(m));
    p.minerals.iter().map(|m| laths && others && big(m)).collect()
}

/// Per mineral, the share of the map (µm² / l²) its cells are fitted to (0 for a lath mineral).
fn shares(p: &RockParams) -> Vec<f64> {
    let prot = protected(p);
    let fp: f64 = p.minerals.iter().zip(&prot).filter(|(_, &q)| q).map(|(m, _)| m.mode).sum();
    let fu: f64 = p.minerals.iter().zip(&prot).filter(|(m, &q)| m.aspect == 1.0 && !q).map(|(m, _)| m.mode).sum();
    p.minerals
        .iter()
        .zip(&prot)
        .map(|(m, &q)| {
            if m.aspect > 1.0 {
                0.0
            } else if q {
                m.mode
            } else {
                m.mode / fu * (1.0 - fp)
            }
        })
        .collect()
}

/// The fraction of the map laths may cover: all but the protected cells.
pub fn open_fraction(p: &RockParams) -> f64 {
    1.0 - p.minerals.iter().zip(protected(p)).filter(|(_, q)| *q).map(|(m, _)| m.mode).sum::<f64>()
}

/// Eᵢ per mineral (0 for a lath mineral) on a map of side `l` µm.
fn expected_per_mineral(p: &RockParams, l: f64) -> Vec<f64> {
    p.minerals.iter().zip(shares(p)).map(|(m, f)| f * l * l / mean_area(p, m.size)).collect()
}

/// The number of cells of a sized rock on a map of side `l` µm.
pub fn cells(p: &RockParams, l: f64) -> f64 {
    expected_per_mineral(p, l).iter().map(|e| if *e > 0.0 { e.round().max(1.0) } else { 0.0 }).sum()
}

/// About how many laths a sized rock places: laths at random covering a fraction F_l of
/// the map take −ln(1 − F_l) × (map area / lath area) of them, shared by mode.
pub fn laths(p: &RockParams, l: f64) -> f64 {
    let lath_mode: f64 = p.minerals.iter().filter(|m| m.aspect > 1.0).map(|m| m.mode).sum();
    if lath_mode <= 0.0 {
        return 0.0;
    }
    let per: f64 = p.minerals.iter().filter(|m| m.aspect > 1.0).map(|m| m.mode / lath_mode * l * l / mean_area(p, m.size)).sum();
    -(1.0 - (lath_mode / open_fraction(p)).min(0.99)).ln() * per
}

/// The seeds of a sized rock on the square of side `l` µm: positions, target areas (µm²,
/// adding up to l²) and each seed's mineral (index into `p.minerals`), mineral by mineral
/// in the order of `p.minerals` (see the module doc).
pub fn seeds(p: &RockParams, l: f64, r: &mut Pcg64) -> (Vec<[f64; 2]>, Vec<f64>, Vec<usize>) {
    let share = shares(p);
    let (mut seeds, mut targets, mut minerals) = (Vec::new(), Vec::new(), Vec::new());
    for (i, (m, e)) in p.minerals.iter().zip(expected_per_mineral(p, l)).enumerate() {
        if e <= 0.0 {
            continue;
        }
        let first = targets.len();
        for _ in 0..e.round().max(1.0) as usize {
            seeds.push([(uniform(r) - 0.5) * l, (uniform(r) - 0.5) * l]);
            let d = m.size * p.grain_size_um * (p.size_sigma * normal(r)).exp();
            targets.push(std::f64::consts::FRAC_PI_4 * d * d);
            minerals.push(i);
        }
        let sum: f64 = targets[first..].iter().sum();
        let want = share[i] * l * l;
        targets[first..].iter_mut().for_each(|a| *a *= want / sum);
    }
    (seeds, targets, minerals)
}

/// Whether laths of `mineral` are sheet-silicate flakes.
pub fn is_sheet(mineral: &str) -> bool {
    SHEETS.contains(&mineral)
}

/// A flake's spin about its b axis (crystal y, along the lath): the angle that puts its
/// sheet normal (crystal z) in the section plane, given `align` (the rotation taking y
/// to the lath's horizontal direction); `drawn` (uniform in [0, 2π)) picks one of the
/// two such spins, half a turn apart.
pub fn sheet_spin(align: &Matrix3<f64>, drawn: f64) -> f64 {
    // The normal after spinning by t about y is cos t·z + sin t·(y × z) = cos t·z + sin t·x;
    // its specimen z component is w·(that), w = alignᵀ e_z (normal to y).
    let w = align.transpose() * Vector3::z();
    let t = (-w.z).atan2(w.x);
    if drawn < std::f64::consts::PI {
        t
    } else {
        t + std::f64::consts::PI
    }
}

/// Checks mineral `m`'s size factor: in [[`MIN_SIZE`], [`MAX_SIZE`]], and an equant
/// mineral's grains at least `min_um` across; `key` names the `sizes` table.
pub(super) fn validate_size(m: &MineralMode, grain_size_um: f64, min_um: f64, key: &str) -> Result<()> {
    if !(m.size.is_finite() && (MIN_SIZE..=MAX_SIZE).contains(&m.size)) {
        return Err(Error::param(
            format!("{key}.{}", m.name),
            m.size,
            format!("a size factor (× grain_size_um) must be in [{MIN_SIZE}, {MAX_SIZE}]"),
        ));
    }
    if m.size < 1.0 && m.aspect == 1.0 && m.size * grain_size_um < min_um {
        return Err(Error::param(
            format!("{key}.{}", m.name),
            m.size,
            format!("its grains ({} µm) would span fewer than {MIN_FEATURE_PX} map pixels ({min_um} µm)", m.size * grain_size_um),
        ));
    }
    Ok(())
}

/// Checks that the laths of a sized rock fit outside the grains they do not cross (at most
/// `max` of the rest).
pub(super) fn validate_cover(p: &RockParams, max: f64, key: &str) -> Result<()> {
    let lath_mode: f64 = p.minerals.iter().filter(|m| m.aspect > 1.0).map(|m| m.mode).sum();
    if is_sized(p) && lath_mode / open_fraction(p) > max {
        return Err(Error::param(
            key,
            lath_mode / open_fraction(p),
            format!("the laths would cover this fraction of the map outside the grains of size factor > 1 that they do not cross: at most {max}"),
        ));
    }
    Ok(())
}

/// Per-mineral sizes: the fit meets each cell's target within its tolerance overall, but a
/// few large cells may stay short of theirs together. Up to [`CLASS_PASSES`] passes shift
/// the weights of each mineral's cells by one amount, δ = (its target − its area) /
/// (its cells × π) (dA/dw of a large round cell among small ones: its whole boundary,
/// 2πR, at a seed distance of about R; an undershoot elsewhere), until every mineral's area on
/// the coarse raster is within [`CLASS_TOLERANCE`] of the map of its target. (Its coarse
/// labellings, a few per rock, are within the fit's work per seed.)
pub(super) fn correct_classes(
    seeds: &[[f64; 2]],
    w: &mut [f64],
    targets: &[f64],
    class: &[usize],
    l: f64,
    fit_side: u32,
    ctl: &Part,
) -> Result<()> {
    let k = class.iter().copied().max().map_or(0, |m| m + 1);
    let (mut want, mut count) = (vec![0.0; k], vec![0.0; k]);
    for (i, &c) in class.iter().enumerate() {
        want[c] += targets[i];
        count[c] += 1.0;
    }
    let h2 = (l / fit_side as f64).powi(2);
    for _ in 0..CLASS_PASSES {
        let ids = Diagram::new(seeds, w, l).label(fit_side, ctl, 0.0)?;
        let mut got = vec![0.0; k];
        for &id in &ids {
            got[class[id as usize]] += h2;
        }
        if (0..k).all(|c| (want[c] - got[c]).abs() <= CLASS_TOLERANCE * l * l) {
            break;
        }
        let shift: Vec<f64> =
            (0..k).map(|c| if count[c] > 0.0 { (want[c] - got[c]) / (count[c] * std::f64::consts::PI) } else { 0.0 }).collect();
        w.iter_mut().zip(class).for_each(|(w, &c)| *w += shift[c]);
    }
    Ok(())
}

const CLASS_PASSES: usize = 12;
const CLASS_TOLERANCE: f64 = 0.003;
