//! Optical materials: dispersion formulas ([`dispersion`]), the named registry of
//! minerals, rock phases and mounting media ([`registry`], [`phases`]), and the material
//! kinds a thin section is made of: [`Isotropic`] (air, glass, balsam, and the isotropic
//! rock phases: garnet, glass, opaque minerals, dyed epoxy), [`Uniaxial`] and [`Biaxial`]
//! (the minerals).
//!
//! Wavelengths are in nm. Every index is checked against the material's valid range:
//! outside it the answer is [`Error::OutOfRange`], never an extrapolation, and a NaN or
//! non-positive wavelength is [`Error::BadWavelength`].
//!
//! ```
//! use thinsection_core::material::{lookup, OpticSign};
//! let calcite = lookup("Calcite").unwrap();
//! let (n_o, n_e) = calcite.indices(589.3).unwrap();
//! assert!((n_o - 1.65834).abs() < 1e-4 && (n_e - 1.48613).abs() < 1e-4);
//! assert_eq!(calcite.sign(), Some(OpticSign::Negative));
//! ```

pub mod biaxial;
pub mod biaxial_data;
pub mod dispersion;
pub mod phases;
pub mod plagioclase;
pub mod registry;
pub mod rotatory;

pub use biaxial::Biaxial;
pub use dispersion::Dispersion;
pub use phases::{Extinction, IsotropicKind};
pub use registry::{isotropic_names, lookup, mineral_names, phase_names};
pub use rotatory::Rotatory;

use crate::error::{check_wavelength, Error, Result};

/// The sodium D line, nm: the reference wavelength of n_D and of the optic sign.
pub const SODIUM_D_NM: f64 = 589.3;

/// Optic sign of a uniaxial crystal: positive if n_e > n_o.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum OpticSign {
    Positive,
    Negative,
}

impl OpticSign {
    /// "+" or "-".
    pub fn symbol(self) -> &'static str {
        match self {
            OpticSign::Positive => "+",
            OpticSign::Negative => "-",
        }
    }
}

impl std::fmt::Display for OpticSign {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.symbol())
    }
}

/// An isotropic medium (one index): air, glass, mounting resin, or an isotropic rock
/// phase (cubic mineral, volcanic glass, opaque mineral, dyed pore filling).
#[derive(Debug, Clone)]
pub struct Isotropic {
    pub name: String,
    pub dispersion: Dispersion,
    /// Wavelengths (nm, inclusive) where `dispersion` is valid.
    pub range_nm: (f64, f64),
    /// Citation of the data, and what is assumed.
    pub source: String,
    /// A mounting medium, or which kind of rock phase.
    pub kind: IsotropicKind,
    /// The extinction coefficient κ(λ) (imaginary part of the index); `None`: colourless.
    pub absorption: Option<Extinction>,
}

/// A uniaxial crystal: ordinary and extraordinary principal indices.
#[derive(Debug, Clone)]
pub struct Uniaxial {
    pub name: String,
    pub ordinary: Dispersion,
    pub extraordinary: Dispersion,
    /// Wavelengths (nm, inclusive) where both formulas are valid.
    pub range_nm: (f64, f64),
    /// Citation of the data, and what is assumed.
    pub source: String,
    /// A coloured mineral's band model: bands on X (or Y) act on the ordinary vibration,
    /// bands on Z on the extraordinary one. `None`: colourless.
    pub absorption: Option<biaxial::Absorption>,
    /// Optical activity along the optic axis; `None`: inactive.
    pub rotatory: Option<Rotatory>,
}

/// Checks the wavelength, then the range; evaluates; checks the result is an index.
fn index_in_range(name: &str, range_nm: (f64, f64), d: &Dispersion, wavelength_nm: f64) -> Result<f64> {
    check_wavelength(wavelength_nm)?;
    let (min_nm, max_nm) = range_nm;
    if !(min_nm..=max_nm).contains(&wavelength_nm) {
        return Err(Error::OutOfRange { material: name.to_string(), wavelength_nm, min_nm, max_nm });
    }
    let n = d.n(wavelength_nm);
    if n.is_finite() && n > 0.0 {
        Ok(n)
    } else {
        Err(Error::param(
            format!("refractive index of {name} at {wavelength_nm} nm"),
            n,
            "the dispersion formula gives no real positive index there",
        ))
    }
}

/// Checks name, range and formulas of a user-built material: the formulas must be
/// well formed and give a finite positive index at 65 points across the range.
fn check_material(name: &str, range_nm: (f64, f64), formulas: &[&Dispersion]) -> Result<()> {
    if name.trim().is_empty() {
        return Err(Error::param("material name", "''", "must not be empty"));
    }
    let (lo, hi) = range_nm;
    check_wavelength(lo)?;
    if hi.is_nan() || hi <= lo {
        return Err(Error::param("valid range end (nm)", hi, format!("must exceed the start, {lo} nm")));
    }
    for d in formulas {
        d.validate()?;
        if let Some((t0, t1)) = d.table_span_nm() {
            if lo < t0 || hi > t1 {
                return Err(Error::param(
                    "valid range (nm)",
                    format!("{lo}-{hi}"),
                    format!("must lie inside the table, {t0}-{t1} nm (tables are never extrapolated)"),
                ));
            }
        }
        // Sample the range; an infinite end (constant media) is not sampled.
        let top = if hi.is_finite() { hi } else { lo.max(1.0) * 1e3 };
        for i in 0..=64 {
            let wl = lo + (top - lo) * i as f64 / 64.0;
            index_in_range(name, (lo, hi), d, wl)?;
        }
    }
    Ok(())
}

impl Isotropic {
    /// A user-defined medium; checked as described in [`Uniaxial::new`].
    pub fn new(name: impl Into<String>, dispersion: Dispersion, range_nm: (f64, f64), source: impl Into<String>) -> Result<Self> {
        let name = name.into();
        check_material(&name, range_nm, &[&dispersion])?;
        Ok(Isotropic { name, dispersion, range_nm, source: source.into(), kind: IsotropicKind::Mount, absorption: None })
    }

    /// A medium from measured indices (nm, strictly increasing), linearly interpolated;
    /// the valid range is the table's span.
    pub fn from_table(name: impl Into<String>, wavelengths_nm: &[f64], n: &[f64], source: impl Into<String>) -> Result<Self> {
        let d = Dispersion::tabulated(wavelengths_nm.to_vec(), n.to_vec())?;
        let span = d.table_span_nm().expect("a table has a span");
        Self::new(name, d, span, source)
    }

    /// Refractive index at `wavelength_nm`.
    pub fn n(&self, wavelength_nm: f64) -> Result<f64> {
        index_in_range(&self.name, self.range_nm, &self.dispersion, wavelength_nm)
    }

    /// Extinction coefficient κ at `wavelength_nm` (0 if colourless; no range check, as
    /// [`Uniaxial::kappa`]: the index's range is checked where the index is taken).
    pub fn kappa(&self, wavelength_nm: f64) -> f64 {
        self.absorption.as_ref().map_or(0.0, |a| a.kappa(wavelength_nm))
    }
}

impl Uniaxial {
    /// A user-defined mineral from two formulas. Checks that the name is not empty, the
    /// range is positive and increasing (and inside any table), the formulas are well
    /// formed and give finite positive indices across the range.
    pub fn new(
        name: impl Into<String>,
        ordinary: Dispersion,
        extraordinary: Dispersion,
        range_nm: (f64, f64),
        source: impl Into<String>,
    ) -> Result<Self> {
        let name = name.into();
        check_material(&name, range_nm, &[&ordinary, &extraordinary])?;
        Ok(Uniaxial { name, ordinary, extraordinary, range_nm, source: source.into(), absorption: None, rotatory: None })
    }

    /// A mineral from measured principal indices at common wavelengths (nm, strictly
    /// increasing, at least two), linearly interpolated; the valid range is the table's
    /// span (never extrapolated).
    ///
    /// ```
    /// use thinsection_core::material::Uniaxial;
    /// let m = Uniaxial::from_table("my mineral", &[400.0, 700.0], &[1.60, 1.58], &[1.50, 1.48], "my lab").unwrap();
    /// assert!((m.birefringence(550.0).unwrap() + 0.10).abs() < 1e-12);
    /// assert!(m.n_o(750.0).is_err());
    /// ```
    pub fn from_table(
        name: impl Into<String>,
        wavelengths_nm: &[f64],
        n_o: &[f64],
        n_e: &[f64],
        source: impl Into<String>,
    ) -> Result<Self> {
        let o = Dispersion::tabulated(wavelengths_nm.to_vec(), n_o.to_vec())?;
        let e = Dispersion::tabulated(wavelengths_nm.to_vec(), n_e.to_vec())?;
        let span = o.table_span_nm().expect("a table has a span");
        Self::new(name, o, e, span, source)
    }

    /// Ordinary index at `wavelength_nm`.
    pub fn n_o(&self, wavelength_nm: f64) -> Result<f64> {
        index_in_range(&self.name, self.range_nm, &self.ordinary, wavelength_nm)
    }

    /// Extraordinary (principal) index at `wavelength_nm`.
    pub fn n_e(&self, wavelength_nm: f64) -> Result<f64> {
        index_in_range(&self.name, self.range_nm, &self.extraordinary, wavelength_nm)
    }

    /// n_e − n_o (signed: positive for optically positive crystals).
    pub fn birefringence(&self, wavelength_nm: f64) -> Result<f64> {
        Ok(self.n_e(wavelength_nm)? - self.n_o(wavelength_nm)?)
    }

    /// Extinction coefficients (n_o's, n_o's, n_e's imaginary parts) at `wavelength_nm`:
    /// the sum of the band model's Gaussians; 0 if colourless.
    pub fn kappa(&self, wavelength_nm: f64) -> [f64; 3] {
        let Some(a) = &self.absorption else { return [0.0; 3] };
        let (o, e) = a.bands.iter().fold((0.0, 0.0), |(o, e), b| {
            let k = b.at(wavelength_nm);
            if b.principal == biaxial::Principal::Z {
                (o, e + k)
            } else {
                (o + k, e)
            }
        });
        [o, o, e]
    }

    /// Optic sign from n_e − n_o at 589.3 nm (at the middle of the valid range if
    /// 589.3 nm lies outside it). Zero birefringence counts as negative.
    pub fn sign(&self) -> OpticSign {
        let (lo, hi) = self.range_nm;
        let wl = if (lo..=hi).contains(&SODIUM_D_NM) || !hi.is_finite() { SODIUM_D_NM } else { 0.5 * (lo + hi) };
        if self.extraordinary.n(wl) > self.ordinary.n(wl) {
            OpticSign::Positive
        } else {
            OpticSign::Negative
        }
    }
}

/// Any material of a scene.
#[derive(Debug, Clone)]
pub enum Material {
    Isotropic(Isotropic),
    Uniaxial(Uniaxial),
    Biaxial(Biaxial),
}

impl From<Biaxial> for Material {
    fn from(m: Biaxial) -> Self {
        Material::Biaxial(m)
    }
}

impl From<Isotropic> for Material {
    fn from(m: Isotropic) -> Self {
        Material::Isotropic(m)
    }
}

impl From<Uniaxial> for Material {
    fn from(m: Uniaxial) -> Self {
        Material::Uniaxial(m)
    }
}

impl Material {
    pub fn name(&self) -> &str {
        match self {
            Material::Isotropic(m) => &m.name,
            Material::Uniaxial(m) => &m.name,
            Material::Biaxial(m) => &m.name,
        }
    }

    /// Valid wavelengths, nm (inclusive).
    pub fn range_nm(&self) -> (f64, f64) {
        match self {
            Material::Isotropic(m) => m.range_nm,
            Material::Uniaxial(m) => m.range_nm,
            Material::Biaxial(m) => m.range_nm,
        }
    }

    pub fn source(&self) -> &str {
        match self {
            Material::Isotropic(m) => &m.source,
            Material::Uniaxial(m) => &m.source,
            Material::Biaxial(m) => &m.source,
        }
    }

    pub fn is_uniaxial(&self) -> bool {
        matches!(self, Material::Uniaxial(_))
    }

    /// A crystal: uniaxial or biaxial.
    pub fn is_birefringent(&self) -> bool {
        !matches!(self, Material::Isotropic(_))
    }

    /// What a rock's grain may be: a crystal, or an isotropic rock phase (not a mounting
    /// medium such as air, balsam or slide glass).
    pub fn is_rock_phase(&self) -> bool {
        match self {
            Material::Isotropic(m) => m.kind != IsotropicKind::Mount,
            _ => true,
        }
    }

    /// The kind of an isotropic medium; `None` for crystals.
    pub fn isotropic_kind(&self) -> Option<IsotropicKind> {
        match self {
            Material::Isotropic(m) => Some(m.kind),
            _ => None,
        }
    }

    /// Optic sign; `None` for isotropic media.
    pub fn sign(&self) -> Option<OpticSign> {
        match self {
            Material::Isotropic(_) => None,
            Material::Uniaxial(m) => Some(m.sign()),
            Material::Biaxial(m) => Some(m.sign()),
        }
    }

    /// Extinction coefficients along the principal axes (see [`Material::principal_indices`]):
    /// the band model of a coloured mineral, κ three times for an absorbing isotropic
    /// medium, else 0.
    pub fn principal_kappa(&self, wavelength_nm: f64) -> [f64; 3] {
        match self {
            Material::Biaxial(m) => m.kappa(wavelength_nm),
            Material::Uniaxial(m) => m.kappa(wavelength_nm),
            Material::Isotropic(m) => [m.kappa(wavelength_nm); 3],
        }
    }

    /// The gyration tensor's principal components (lab sign convention of [`rotatory`])
    /// at `wavelength_nm`: (0, 0, g₃₃) for an optically active uniaxial crystal, else 0.
    pub fn principal_gyration(&self, wavelength_nm: f64) -> Result<[f64; 3]> {
        match self {
            Material::Uniaxial(m) => match &m.rotatory {
                Some(r) => Ok([0.0, 0.0, r.g33(wavelength_nm, m.n_o(wavelength_nm)?)]),
                None => Ok([0.0; 3]),
            },
            _ => Ok([0.0; 3]),
        }
    }

    /// The principal indices along the material's principal axes: (n, n, n) isotropic;
    /// (n_o, n_o, n_e) uniaxial, the optic axis third; (n_α, n_β, n_γ) biaxial.
    pub fn principal_indices(&self, wavelength_nm: f64) -> Result<[f64; 3]> {
        match self {
            Material::Biaxial(m) => m.principal(wavelength_nm),
            other => {
                let (o, e) = other.indices(wavelength_nm)?;
                Ok([o, o, e])
            }
        }
    }

    /// (n_o, n_e) at `wavelength_nm`; (n, n) for an isotropic medium.
    /// Err(BadWavelength) for NaN, infinite or non-positive wavelengths, Err(OutOfRange)
    /// outside [`Material::range_nm`].
    pub fn indices(&self, wavelength_nm: f64) -> Result<(f64, f64)> {
        match self {
            Material::Isotropic(m) => {
                let n = m.n(wavelength_nm)?;
                Ok((n, n))
            }
            Material::Uniaxial(m) => Ok((m.n_o(wavelength_nm)?, m.n_e(wavelength_nm)?)),
            // The extreme indices: n_α and n_γ (their difference is the birefringence).
            Material::Biaxial(m) => {
                let n = m.principal(wavelength_nm)?;
                Ok((n[0], n[2]))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published indices at 589.3 nm (the registry's sources, docs/sources.md), and the
    /// n_D anchors of the fits.
    const REFERENCE_ND: &[(&str, f64, f64)] = &[
        ("calcite", 1.65834, 1.48613),
        ("quartz", 1.54421, 1.55331),
        ("corundum", 1.76808, 1.76000),
        ("rutile", 2.61291, 2.90865),
        ("fluorapatite", 1.63335, 1.63134),
        ("beryl", 1.570, 1.566),
        ("zircon", 1.925, 1.984),
        ("tourmaline", 1.640, 1.620),
        ("nepheline", 1.537, 1.533),
        // Handbook of Mineralogy n_D values the scale factors reproduce.
        ("dolomite", 1.680, 1.500),
        ("magnesite", 1.700, 1.509),
        ("siderite", 1.875, 1.633),
    ];

    #[test]
    fn indices_at_sodium_d_match_published_values() {
        let mut worst = 0.0_f64;
        for &(name, n_o, n_e) in REFERENCE_ND {
            let (o, e) = lookup(name).unwrap().indices(SODIUM_D_NM).unwrap();
            assert!((o - n_o).abs() < 1e-4, "{name}: n_o {o:.6} vs published {n_o}");
            assert!((e - n_e).abs() < 1e-4, "{name}: n_e {e:.6} vs published {n_e}");
            worst = worst.max((o - n_o).abs()).max((e - n_e).abs());
        }
        assert!(worst < 1e-4);
    }

    #[test]
    fn scaled_carbonates_reproduce_handbook_nd() {
        // n = 1 + s (n_calcite − 1) with the registry's scale factors.
        let calcite = registry::calcite();
        let (co, ce) = (calcite.n_o(SODIUM_D_NM).unwrap(), calcite.n_e(SODIUM_D_NM).unwrap());
        for (name, so, se, no, ne) in [
            ("dolomite", 1.032896, 1.028531, 1.680, 1.500),
            ("magnesite", 1.063275, 1.047045, 1.700, 1.509),
            ("siderite", 1.329094, 1.302121, 1.875, 1.633),
        ] {
            assert!((1.0 + so * (co - 1.0) - no).abs() < 1e-6, "{name} n_o");
            assert!((1.0 + se * (ce - 1.0) - ne).abs() < 1e-6, "{name} n_e");
        }
    }

    #[test]
    fn isotropic_media_at_sodium_d() {
        for (name, n) in [("bk7", 1.51673), ("canada balsam", 1.540), ("air", 1.0), ("soda-lime glass", 1.5233)] {
            let (a, b) = lookup(name).unwrap().indices(SODIUM_D_NM).unwrap();
            assert_eq!(a, b);
            assert!((a - n).abs() < 1e-4, "{name}: {a}");
        }
    }

    #[test]
    fn birefringence_at_sodium_d() {
        let calcite = registry::calcite();
        assert!((calcite.birefringence(SODIUM_D_NM).unwrap() + 0.17221).abs() < 1e-4);
        let quartz = registry::quartz();
        assert!((quartz.birefringence(SODIUM_D_NM).unwrap() - 0.00910).abs() < 1e-4);
    }

    #[test]
    fn one_term_fits_reproduce_gem_dispersion() {
        // B-G dispersion: n(430.8 nm) − n(686.7 nm), ordinary ray (the fits' anchors).
        for (name, bg) in [("beryl", 0.014), ("zircon", 0.039), ("tourmaline", 0.017)] {
            let Material::Uniaxial(m) = lookup(name).unwrap() else { panic!("{name} is uniaxial") };
            let d = m.n_o(430.8).unwrap() - m.n_o(686.7).unwrap();
            assert!((d - bg).abs() < 5e-4, "{name}: B-G {d}");
        }
    }

    #[test]
    fn signs_follow_birefringence_and_registry() {
        for entry in registry::MINERALS {
            let m = (entry.build)();
            assert_eq!(m.name, entry.name);
            assert_eq!(m.sign(), entry.sign, "{}", entry.name);
            let positive = m.birefringence(SODIUM_D_NM).unwrap() > 0.0;
            assert_eq!(positive, entry.sign == OpticSign::Positive, "{}", entry.name);
        }
        for (name, sign) in [("calcite", "-"), ("quartz", "+"), ("rutile", "+"), ("zircon", "+"), ("corundum", "-")] {
            assert_eq!(lookup(name).unwrap().sign().unwrap().symbol(), sign);
        }
        assert_eq!(lookup("bk7").unwrap().sign(), None);
    }

    #[test]
    fn out_of_range_is_an_error_not_an_extrapolation() {
        let rutile = lookup("rutile").unwrap();
        assert_eq!(rutile.range_nm(), (430.0, 1530.0));
        match rutile.indices(400.0) {
            Err(Error::OutOfRange { material, wavelength_nm, min_nm, max_nm }) => {
                assert_eq!((material.as_str(), wavelength_nm, min_nm, max_nm), ("rutile", 400.0, 430.0, 1530.0));
            }
            other => panic!("expected OutOfRange, got {other:?}"),
        }
        assert!(rutile.indices(430.0).is_ok());
        assert!(rutile.indices(1530.0).is_ok());
        assert!(matches!(lookup("fluorapatite").unwrap().indices(390.0), Err(Error::OutOfRange { .. })));
        assert!(matches!(lookup("beryl").unwrap().indices(780.5), Err(Error::OutOfRange { .. })));
        assert!(matches!(lookup("bk7").unwrap().indices(250.0), Err(Error::OutOfRange { .. })));
        let msg = rutile.indices(400.0).unwrap_err().to_string();
        assert!(msg.contains("400") && msg.contains("rutile") && msg.contains("430"), "{msg}");
    }

    #[test]
    fn bad_wavelengths_are_errors() {
        for m in [lookup("calcite").unwrap(), lookup("air").unwrap()] {
            for wl in [f64::NAN, -589.3, 0.0, f64::INFINITY, f64::NEG_INFINITY] {
                assert!(matches!(m.indices(wl), Err(Error::BadWavelength(_))), "{} at {wl}", m.name());
            }
        }
        let msg = lookup("quartz").unwrap().indices(-5.0).unwrap_err().to_string();
        assert!(msg.contains("-5"), "{msg}");
    }

    #[test]
    fn every_registry_material_is_well_formed_across_its_range() {
        for name in mineral_names().into_iter().chain(isotropic_names()).chain(phase_names()) {
            let m = lookup(name).unwrap();
            assert_eq!(m.name(), name);
            assert!(!m.source().is_empty());
            let (lo, hi) = m.range_nm();
            let hi = if hi.is_finite() { hi } else { 5000.0 };
            for i in 0..=200 {
                let wl = lo.max(1.0) + (hi - lo.max(1.0)) * i as f64 / 200.0;
                let (o, e) = m.indices(wl).unwrap();
                assert!(o > 1.0 - 1e-12 && e > 1.0 - 1e-12 && o < 3.5 && e < 3.5, "{name} at {wl}: {o} {e}");
            }
            // Normal dispersion in the visible for every registry material but the opaque
            // ones (whose measured n rises towards the red: anomalous, as absorbers' may).
            if lo <= 450.0 && hi >= 650.0 && m.isotropic_kind() != Some(IsotropicKind::Opaque) {
                let (o1, e1) = m.indices(450.0).unwrap();
                let (o2, e2) = m.indices(650.0).unwrap();
                assert!(o1 >= o2 && e1 >= e2, "{name}: anomalous dispersion");
            }
        }
    }

    #[test]
    fn from_table_builds_a_checked_mineral() {
        let m = Uniaxial::from_table("test", &[400.0, 500.0, 700.0], &[1.66, 1.65, 1.64], &[1.49, 1.48, 1.47], "t").unwrap();
        assert_eq!(m.range_nm, (400.0, 700.0));
        assert!((m.n_o(450.0).unwrap() - 1.655).abs() < 1e-12);
        assert_eq!(m.sign(), OpticSign::Negative);
        assert!(matches!(m.n_e(399.0), Err(Error::OutOfRange { .. })));
        assert!(Uniaxial::from_table("test", &[400.0, 500.0], &[1.6, 1.6], &[1.5], "t").is_err());
        assert!(Uniaxial::from_table("", &[400.0, 500.0], &[1.6, 1.6], &[1.5, 1.5], "t").is_err());
        // A table far from 589.3 nm still has a sign (taken mid-range).
        let ir = Uniaxial::from_table("ir", &[1000.0, 2000.0], &[1.5, 1.5], &[1.6, 1.6], "t").unwrap();
        assert_eq!(ir.sign(), OpticSign::Positive);
        // Material built from formulas, range checked against a table and against n² < 0.
        let e = Uniaxial::new(
            "x",
            Dispersion::Constant(1.5),
            Dispersion::tabulated(vec![400.0, 600.0], vec![1.6, 1.6]).unwrap(),
            (400.0, 700.0),
            "t",
        );
        assert!(e.is_err());
        let pole = Uniaxial::new("x", Dispersion::S1 { b: 1.0, c: 0.25 }, Dispersion::Constant(1.5), (400.0, 700.0), "t");
        assert!(pole.is_err(), "a pole at 500 nm inside the range must be rejected");
        let iso = Isotropic::from_table("oil", &[400.0, 700.0], &[1.52, 1.50], "t").unwrap();
        assert!((Material::from(iso).indices(550.0).unwrap().0 - 1.51).abs() < 1e-12);
        assert!(Isotropic::new("x", Dispersion::Constant(1.5), (500.0, 400.0), "t").is_err());
    }

    #[test]
    fn lookup_is_forgiving_about_case_and_separators() {
        for name in ["Calcite", "CALCITE", " calcite "] {
            assert_eq!(lookup(name).unwrap().name(), "calcite");
        }
        for name in ["canada balsam", "Canada-Balsam", "canada_balsam", "CANADA  BALSAM"] {
            assert_eq!(lookup(name).unwrap().name(), "canada_balsam");
        }
        assert_eq!(lookup("sapphire").unwrap().name(), "corundum");
        assert_eq!(lookup("Soda Lime Glass").unwrap().name(), "soda_lime_glass");
    }

    #[test]
    fn unknown_names_list_the_known_ones() {
        match lookup("calcit") {
            Err(Error::UnknownMaterial { name, known }) => {
                assert_eq!(name, "calcit");
                for n in mineral_names().into_iter().chain(isotropic_names()).chain(phase_names()) {
                    assert!(known.contains(n), "{n} missing from {known}");
                }
            }
            other => panic!("expected UnknownMaterial, got {other:?}"),
        }
        assert!(lookup("").is_err());
    }

    #[test]
    fn registry_order_and_contents() {
        assert_eq!(
            mineral_names()[..13],
            [
                "calcite",
                "quartz",
                "quartz_left",
                "corundum",
                "rutile",
                "fluorapatite",
                "beryl",
                "zircon",
                "tourmaline",
                "nepheline",
                "dolomite",
                "magnesite",
                "siderite"
            ]
        );
        assert_eq!(mineral_names()[13], "penninite");
        // Micrite: calcite's optics under the name of the fine calcite of limestones.
        assert_eq!(mineral_names()[14], "micrite");
        assert_eq!(lookup("micrite").unwrap().indices(SODIUM_D_NM).unwrap(), lookup("calcite").unwrap().indices(SODIUM_D_NM).unwrap());
        assert_eq!(isotropic_names(), ["air", "canada_balsam", "bk7", "soda_lime_glass"]);
        // The uniaxial minerals first, then every biaxial one of the registry's data.
        assert_eq!(mineral_names().len(), 15 + biaxial_data::BIAXIAL.len());
        for (i, n) in mineral_names().into_iter().enumerate() {
            let m = lookup(n).unwrap();
            assert_eq!(m.is_uniaxial(), i < 15, "{n}");
            assert!(m.is_birefringent() && m.is_rock_phase());
        }
        for n in isotropic_names() {
            let m = lookup(n).unwrap();
            assert!(!m.is_birefringent() && !m.is_rock_phase(), "{n}");
        }
        // The rock phases: isotropic, each of its kind, none a mounting medium.
        let kinds: Vec<(&str, IsotropicKind)> =
            phase_names().into_iter().map(|n| (n, lookup(n).unwrap().isotropic_kind().unwrap())).collect();
        use IsotropicKind::*;
        assert_eq!(
            kinds,
            [
                ("almandine", Mineral),
                ("pyrope", Mineral),
                ("grossular", Mineral),
                ("spinel", Mineral),
                ("fluorite", Mineral),
                ("halite", Mineral),
                ("sodalite", Mineral),
                ("glass_basaltic", Glass),
                ("glass_andesitic", Glass),
                ("glass_rhyolitic", Glass),
                ("magnetite", Opaque),
                ("ilmenite", Opaque),
                ("pyrite", Opaque),
                ("graphite", Opaque),
                ("blue_epoxy", Pore),
            ]
        );
        for n in phase_names() {
            assert!(lookup(n).unwrap().is_rock_phase(), "{n}");
        }
    }
}
