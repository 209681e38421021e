//! The named registry of materials: one entry per material, each with its citation,
//! valid wavelength range and (for minerals) optic sign. Look entries up with
//! [`lookup`] (case-insensitive; `_`, `-` and spaces are interchangeable).
//!
//! Minerals (uniaxial), in registry order; λ in µm inside the formulas:
//!
//! | name | sign | form | range nm | source |
//! |---|---|---|---|---|
//! | calcite | − | F2 | 204-2172 | Ghosh, Opt. Commun. 163:95 (1999) |
//! | quartz | + | F2 | 198-2053.1 | Ghosh, Opt. Commun. 163:95 (1999); right-handed |
//! | quartz_left | + | F2 | 198-2053.1 | as quartz, left-handed |
//! | corundum (sapphire) | − | F1 | 200-5000 | Malitson & Dodge, JOSA 62:1405 (1972) |
//! | rutile | + | H | 430-1530 | Devore, JOSA 41:416 (1951); absorbs below 430 nm |
//! | fluorapatite | − | H | 400-1000 | Weber, Handbook of Optical Materials (CRC, 2003) |
//! | beryl | − | S1 | 380-780 | fit: n_D 1.570/1.566, B-G dispersion 0.014 |
//! | zircon | + | S1 | 380-780 | fit: n_D 1.925/1.984, B-G dispersion 0.039 |
//! | tourmaline | − | S1 | 380-780 | fit: n_D 1.640/1.620, B-G dispersion 0.017; band model (schorl) |
//! | nepheline | − | S1 | 380-780 | fit: n_D 1.537/1.533, dispersion assumed |
//! | dolomite | − | scaled calcite | 380-780 | n_D 1.680/1.500, Handbook of Mineralogy |
//! | magnesite | − | scaled calcite | 380-780 | n_D 1.700/1.509, Handbook of Mineralogy |
//! | siderite | − | scaled calcite | 380-780 | n_D 1.875/1.633, Handbook of Mineralogy |
//! | penninite | + | Cauchy | 380-780 | n_e − n_o through 0 at 550 nm ([`super::phases`]) |
//! | micrite | − | F2 | 204-2172 | calcite's (Ghosh 1999): a name for fine calcite in a rock (see [`micrite`]) |
//!
//! The S1 rows are one-term Sellmeier fits anchored at n_D and the gemmological B-G
//! (686.7-430.8 nm) dispersion, not published dispersion formulas. The carbonates carry
//! calcite's measured dispersion, scaled about vacuum (n = 1 + s(n_calcite − 1)) to the
//! Handbook of Mineralogy (Anthony et al., Mineral Data Publishing) n_D values: their
//! dispersion is assumed calcite-like, not measured.
//!
//! Isotropic media: air (n = 1), Canada balsam (Cauchy, n_D 1.540, dispersion assumed),
//! Schott N-BK7 (Sellmeier), soda-lime window glass (Rubin 1985).
//!
//! Rock phases ([`PHASES`], [`phase_names`]; data and models in [`super::phases`]):
//! isotropic minerals (almandine, pyrope, grossular, spinel, fluorite, halite, sodalite),
//! volcanic glass (basaltic, andesitic, rhyolitic, and `glass_sio2_NN` for any SiO₂
//! content), opaque minerals (magnetite, ilmenite, pyrite, graphite) and blue-dyed epoxy
//! in pores. A rock's grains may be any mineral or rock phase; a mounting layer only a
//! medium.
//!
//! Coefficients are exactly those of the sources cited in each entry; `docs/sources.md`
//! lists them all, with the check values at 589.3 nm.

use super::biaxial::{Absorption, Band, Principal};
use super::biaxial_data::BIAXIAL;
use super::phases;
use super::{Biaxial, Dispersion, Isotropic, IsotropicKind, Material, OpticSign, Uniaxial, SODIUM_D_NM};
use crate::error::{Error, Result};

/// A mineral of the registry.
pub struct MineralEntry {
    pub name: &'static str,
    /// Other names [`lookup`] accepts.
    pub aliases: &'static [&'static str],
    /// The optic sign the literature gives (the tests check the formulas agree).
    pub sign: OpticSign,
    pub build: fn() -> Uniaxial,
}

/// An isotropic medium of the registry.
pub struct MediumEntry {
    pub name: &'static str,
    pub aliases: &'static [&'static str],
    pub build: fn() -> Isotropic,
}

use OpticSign::{Negative, Positive};

/// The minerals, in registry order.
pub const MINERALS: &[MineralEntry] = &[
    MineralEntry { name: "calcite", aliases: &[], sign: Negative, build: calcite },
    MineralEntry { name: "quartz", aliases: &["right_quartz", "quartz_right"], sign: Positive, build: quartz },
    MineralEntry { name: "quartz_left", aliases: &["left_quartz"], sign: Positive, build: quartz_left },
    MineralEntry { name: "corundum", aliases: &["sapphire"], sign: Negative, build: corundum },
    MineralEntry { name: "rutile", aliases: &[], sign: Positive, build: rutile },
    MineralEntry { name: "fluorapatite", aliases: &["apatite"], sign: Negative, build: fluorapatite },
    MineralEntry { name: "beryl", aliases: &[], sign: Negative, build: beryl },
    MineralEntry { name: "zircon", aliases: &[], sign: Positive, build: zircon },
    MineralEntry { name: "tourmaline", aliases: &[], sign: Negative, build: tourmaline },
    MineralEntry { name: "nepheline", aliases: &[], sign: Negative, build: nepheline },
    MineralEntry { name: "dolomite", aliases: &[], sign: Negative, build: dolomite },
    MineralEntry { name: "magnesite", aliases: &[], sign: Negative, build: magnesite },
    MineralEntry { name: "siderite", aliases: &[], sign: Negative, build: siderite },
    MineralEntry { name: "penninite", aliases: &["pennine", "anomalous_chlorite"], sign: Positive, build: phases::penninite },
    MineralEntry { name: "micrite", aliases: &["micritic_calcite"], sign: Negative, build: micrite },
];

/// The isotropic media, in registry order.
pub const MEDIA: &[MediumEntry] = &[
    MediumEntry { name: "air", aliases: &[], build: air },
    MediumEntry { name: "canada_balsam", aliases: &["balsam"], build: canada_balsam },
    MediumEntry { name: "bk7", aliases: &["n_bk7", "schott_bk7"], build: bk7 },
    MediumEntry { name: "soda_lime_glass", aliases: &["soda_lime", "window_glass"], build: soda_lime_glass },
];

/// The rock phases that are not crystals, in registry order (all isotropic: see
/// [`super::phases`]).
pub const PHASES: &[MediumEntry] = &[
    MediumEntry { name: "almandine", aliases: &["almandite", "garnet"], build: phases::almandine },
    MediumEntry { name: "pyrope", aliases: &[], build: phases::pyrope },
    MediumEntry { name: "grossular", aliases: &["grossularite"], build: phases::grossular },
    MediumEntry { name: "spinel", aliases: &[], build: phases::spinel },
    MediumEntry { name: "fluorite", aliases: &["fluorspar"], build: phases::fluorite },
    MediumEntry { name: "halite", aliases: &["rock_salt"], build: phases::halite },
    MediumEntry { name: "sodalite", aliases: &[], build: phases::sodalite },
    MediumEntry { name: "glass_basaltic", aliases: &["basaltic_glass", "sideromelane"], build: phases::glass_basaltic },
    MediumEntry { name: "glass_andesitic", aliases: &["andesitic_glass"], build: phases::glass_andesitic },
    MediumEntry { name: "glass_rhyolitic", aliases: &["rhyolitic_glass", "obsidian"], build: phases::glass_rhyolitic },
    MediumEntry { name: "magnetite", aliases: &[], build: phases::magnetite },
    MediumEntry { name: "ilmenite", aliases: &[], build: phases::ilmenite },
    MediumEntry { name: "pyrite", aliases: &[], build: phases::pyrite },
    MediumEntry { name: "graphite", aliases: &[], build: phases::graphite },
    MediumEntry { name: "blue_epoxy", aliases: &["pore", "epoxy", "blue_dyed_epoxy"], build: phases::blue_epoxy },
];

/// Canonical spelling for look-up: trimmed, lower case, runs of `_`, `-`, space → `_`.
pub fn normalize(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for word in name.trim().split(['_', '-', ' ']).filter(|w| !w.is_empty()) {
        if !out.is_empty() {
            out.push('_');
        }
        out.push_str(&word.to_lowercase());
    }
    out
}

/// Names of the minerals (birefringent: the uniaxial ones, then the biaxial ones of
/// [`super::biaxial_data`]), in registry order.
pub fn mineral_names() -> Vec<&'static str> {
    MINERALS.iter().map(|e| e.name).chain(BIAXIAL.iter().map(|e| e.name)).collect()
}

/// Names of the isotropic media (the mounting and optical media), in registry order.
pub fn isotropic_names() -> Vec<&'static str> {
    MEDIA.iter().map(|e| e.name).collect()
}

/// Names of the rock phases that are not crystals ([`PHASES`]), in registry order.
pub fn phase_names() -> Vec<&'static str> {
    PHASES.iter().map(|e| e.name).collect()
}

/// Every accepted alias and the name it stands for.
pub fn aliases() -> Vec<(&'static str, &'static str)> {
    let m = MINERALS.iter().flat_map(|e| e.aliases.iter().map(move |a| (*a, e.name)));
    let b = BIAXIAL.iter().flat_map(|e| e.aliases.iter().map(move |a| (*a, e.name)));
    let i = MEDIA.iter().flat_map(|e| e.aliases.iter().map(move |a| (*a, e.name)));
    let p = PHASES.iter().flat_map(|e| e.aliases.iter().map(move |a| (*a, e.name)));
    m.chain(b).chain(i).chain(p).collect()
}

/// A registry material by name (case-insensitive; `_`, `-`, spaces interchangeable;
/// aliases such as "sapphire" accepted). `plagioclase_anNN` (NN the An content, 0 to 100)
/// gives a plagioclase of that composition ([`super::plagioclase`]), `glass_sio2_NN` a
/// volcanic glass of NN wt % SiO₂ ([`super::phases::glass`]). Unknown names give
/// [`Error::UnknownMaterial`] listing the known names.
pub fn lookup(name: &str) -> Result<Material> {
    let key = normalize(name);
    let hit = |n: &str, aliases: &[&str]| n == key || aliases.contains(&key.as_str());
    if let Some(e) = MINERALS.iter().find(|e| hit(e.name, e.aliases)) {
        return Ok(Material::Uniaxial((e.build)()));
    }
    if let Some(e) = BIAXIAL.iter().find(|e| hit(e.name, e.aliases)) {
        return Ok(Material::Biaxial(Biaxial::from_entry(e)));
    }
    if let Some(e) = MEDIA.iter().chain(PHASES).find(|e| hit(e.name, e.aliases)) {
        return Ok(Material::Isotropic((e.build)()));
    }
    if let Some(m) = super::plagioclase::lookup(&key) {
        return m;
    }
    if let Some(m) = phases::lookup_glass(&key) {
        return m;
    }
    Err(Error::UnknownMaterial {
        name: name.to_string(),
        known: mineral_names().into_iter().chain(phase_names()).chain(isotropic_names()).collect::<Vec<_>>().join(", "),
    })
}

fn uniaxial(name: &str, o: Dispersion, e: Dispersion, range_nm: (f64, f64), source: &str) -> Uniaxial {
    Uniaxial { name: name.into(), ordinary: o, extraordinary: e, range_nm, source: source.into(), absorption: None, rotatory: None }
}

fn isotropic(name: &str, d: Dispersion, range_nm: (f64, f64), source: &str) -> Isotropic {
    Isotropic { name: name.into(), dispersion: d, range_nm, source: source.into(), kind: IsotropicKind::Mount, absorption: None }
}

/// Range of the one-term fits and the scaled carbonates: the visible.
const VISIBLE_NM: (f64, f64) = (380.0, 780.0);

/// Calcite, CaCO₃: two-pole Sellmeier (F2), Ghosh 1999.
pub fn calcite() -> Uniaxial {
    uniaxial(
        "calcite",
        Dispersion::F2(vec![0.73358749, 0.96464345, 1.94325203e-2, 1.82831454, 120.0]),
        Dispersion::F2(vec![0.35859695, 0.82427830, 1.06689543e-2, 0.14429128, 120.0]),
        (204.0, 2172.0),
        "Ghosh 1999, Opt. Commun. 163:95 (Sellmeier, refractiveindex.info form 2)",
    )
}

/// Micrite: microcrystalline calcite, the lime mud of limestones (crystals < 4 µm: Folk,
/// AAPG Bull. 43:1, 1959). Calcite's optics under its own name, so that a rock can hold
/// fine calcite (micrite) beside coarse calcite (sparite) with its own grain size and its
/// own label in the grain table. Each grain is one calcite crystal: the aggregate of
/// crystals far below a map pixel that real micrite is, is not modelled.
pub fn micrite() -> Uniaxial {
    Uniaxial {
        name: "micrite".into(),
        source: "calcite's indices (Ghosh 1999, Opt. Commun. 163:95); micrite: microcrystalline calcite (Folk 1959)".into(),
        ..calcite()
    }
}

/// Quartz, SiO₂ (α): two-pole Sellmeier (F2), Ghosh 1999.
pub fn quartz() -> Uniaxial {
    let mut q = uniaxial(
        "quartz",
        Dispersion::F2(vec![0.28604141, 1.07044083, 1.00585997e-2, 1.10202242, 100.0]),
        Dispersion::F2(vec![0.28851804, 1.09509924, 1.02101864e-2, 1.15662475, 100.0]),
        (198.0, 2053.1),
        "Ghosh 1999, Opt. Commun. 163:95 (Sellmeier, refractiveindex.info form 2); right-handed (dextrorotatory): \
         rotatory power from Lowry & Coode-Adams 1927",
    );
    q.rotatory = Some(super::rotatory::QUARTZ_RIGHT);
    q
}

/// Left-handed (laevorotatory) quartz: quartz's indices, the opposite rotation.
pub fn quartz_left() -> Uniaxial {
    let mut q = quartz();
    q.name = "quartz_left".into();
    q.source = q.source.replace("right-handed (dextrorotatory)", "left-handed (laevorotatory)");
    q.rotatory = Some(super::rotatory::QUARTZ_LEFT);
    q
}

/// Corundum (sapphire), Al₂O₃: three-term Sellmeier (F1), Malitson & Dodge 1972.
pub fn corundum() -> Uniaxial {
    uniaxial(
        "corundum",
        Dispersion::F1(vec![0.0, 1.4313493, 0.0726631, 0.65054713, 0.1193242, 5.3414021, 18.028251]),
        Dispersion::F1(vec![0.0, 1.5039759, 0.0740288, 0.55069141, 0.1216529, 6.5927379, 20.072248]),
        (200.0, 5000.0),
        "Malitson & Dodge 1972, JOSA 62:1405 (Sellmeier, refractiveindex.info form 1)",
    )
}

/// Rutile, TiO₂: form H, Devore 1951. Absorbs below 430 nm, so the range starts there.
pub fn rutile() -> Uniaxial {
    uniaxial(
        "rutile",
        Dispersion::H { a: 5.913, b: 0.2441, c: 0.0803, d: 0.0 },
        Dispersion::H { a: 7.197, b: 0.3322, c: 0.0843, d: 0.0 },
        (430.0, 1530.0),
        "Devore 1951, JOSA 41:416 (n^2 = A + B/(l^2 - C)); absorbs below 430 nm",
    )
}

/// Fluorapatite, Ca₅(PO₄)₃F: form H, Weber 2003.
pub fn fluorapatite() -> Uniaxial {
    uniaxial(
        "fluorapatite",
        Dispersion::H { a: 2.626769, b: 0.014626, c: 0.012833, d: 0.007653 },
        Dispersion::H { a: 2.620175, b: 0.014703, c: 0.011037, d: 0.007544 },
        (400.0, 1000.0),
        "Weber, Handbook of Optical Materials, CRC 2003 (n^2 = A + B/(l^2 - C) - D l^2)",
    )
}

/// Beryl, Be₃Al₂Si₆O₁₈: one-term Sellmeier fit to n_D and B-G dispersion.
pub fn beryl() -> Uniaxial {
    uniaxial(
        "beryl",
        Dispersion::S1 { b: 1.427660, c: 0.008828 },
        Dispersion::S1 { b: 1.415434, c: 0.008828 },
        VISIBLE_NM,
        "one-term Sellmeier fit to n_D 1.570/1.566 and gem B-G dispersion 0.014 (not a published formula)",
    )
}

/// Zircon, ZrSiO₄: one-term Sellmeier fit to n_D and B-G dispersion.
pub fn zircon() -> Uniaxial {
    uniaxial(
        "zircon",
        Dispersion::S1 { b: 2.582378, c: 0.015819 },
        Dispersion::S1 { b: 2.802503, c: 0.015819 },
        VISIBLE_NM,
        "one-term Sellmeier fit to n_D 1.925/1.984 and gem B-G dispersion 0.039 (not a published formula)",
    )
}

/// Tourmaline: one-term Sellmeier fit to n_D and B-G dispersion.
pub fn tourmaline() -> Uniaxial {
    let mut t = uniaxial(
        "tourmaline",
        Dispersion::S1 { b: 1.642539, c: 0.009673 },
        Dispersion::S1 { b: 1.579155, c: 0.009673 },
        VISIBLE_NM,
        "one-term Sellmeier fit to n_D 1.640/1.620 and gem B-G dispersion 0.017 (not a published formula)",
    );
    t.absorption = Some(TOURMALINE_BANDS);
    t
}

/// Schorl-like (Fe-rich) tourmaline: O ≫ E (Nesse; Deer, Howie & Zussman).
const TOURMALINE_BANDS: Absorption = Absorption {
    bands: &[
        Band { principal: Principal::X, center_nm: 330.0, width_nm: 60.0, kappa: 0.018 },
        Band { principal: Principal::X, center_nm: 700.0, width_nm: 90.0, kappa: 0.009 },
        Band { principal: Principal::X, center_nm: 1080.0, width_nm: 150.0, kappa: 0.006 },
        Band { principal: Principal::Z, center_nm: 330.0, width_nm: 60.0, kappa: 0.0045 },
        Band { principal: Principal::Z, center_nm: 700.0, width_nm: 90.0, kappa: 0.0002 },
    ],
    source: "band model (not fitted to measured spectra): Fe2+–Fe3+ intervalence charge transfer near 700 nm and the \
             Fe2+ crystal-field band near 1080 nm, both polarized ⟂ c (O), after Burns, Mineralogical Applications of \
             Crystal Field Theory (1993), and a near-UV edge (Gaussian at 330 nm); O ≫ E. 30 µm: O dark blue-green, \
             E pale yellow; darkest with c ⟂ the polarizer",
};

/// Nepheline, (Na,K)AlSiO₄: one-term Sellmeier anchored at n_D; dispersion assumed.
pub fn nepheline() -> Uniaxial {
    uniaxial(
        "nepheline",
        Dispersion::S1 { b: 1.336076, c: 0.006702 },
        Dispersion::S1 { b: 1.324033, c: 0.006702 },
        VISIBLE_NM,
        "one-term Sellmeier anchored at n_D 1.537/1.533; dispersion assumed (B-G 0.010), not measured",
    )
}

/// A carbonate of the calcite group: calcite's dispersion scaled to the mineral's n_D.
fn scaled_calcite(name: &str, s_o: f64, s_e: f64, source: &str) -> Uniaxial {
    let c = calcite();
    let scaled = |base: Dispersion, s: f64| Dispersion::Scaled { base: Box::new(base), s };
    uniaxial(name, scaled(c.ordinary, s_o), scaled(c.extraordinary, s_e), VISIBLE_NM, source)
}

/// Dolomite, CaMg(CO₃)₂: calcite's dispersion scaled to n_D 1.680/1.500.
pub fn dolomite() -> Uniaxial {
    scaled_calcite(
        "dolomite",
        1.032896,
        1.028531,
        "calcite (Ghosh 1999) scaled to n_D 1.680/1.500 (Handbook of Mineralogy); dispersion assumed calcite-like",
    )
}

/// Magnesite, MgCO₃: calcite's dispersion scaled to n_D 1.700/1.509.
pub fn magnesite() -> Uniaxial {
    scaled_calcite(
        "magnesite",
        1.063275,
        1.047045,
        "calcite (Ghosh 1999) scaled to n_D 1.700/1.509 (Handbook of Mineralogy); dispersion assumed calcite-like",
    )
}

/// Siderite, FeCO₃: calcite's dispersion scaled to n_D 1.875/1.633.
pub fn siderite() -> Uniaxial {
    scaled_calcite(
        "siderite",
        1.329094,
        1.302121,
        "calcite (Ghosh 1999) scaled to n_D 1.875/1.633 (Handbook of Mineralogy); dispersion assumed calcite-like",
    )
}

/// Air, taken as n = 1 exactly at every wavelength (real air: n − 1 ≈ 2.8e-4).
pub fn air() -> Isotropic {
    isotropic("air", Dispersion::Constant(1.0), (0.0, f64::INFINITY), "n = 1 exactly (vacuum value; real air differs by about 3e-4)")
}

/// Canada balsam n_D, anchor of the Cauchy fit.
pub const CANADA_BALSAM_ND: f64 = 1.540;
/// Assumed Cauchy B of Canada balsam, µm²: Abbe number ≈ 42 (typical of natural resins).
pub const CANADA_BALSAM_B_UM2: f64 = 0.00673;

/// Canada balsam (cured): Cauchy n = A + B/λ², anchored at n_D = 1.540; B assumed.
pub fn canada_balsam() -> Isotropic {
    let l_d = SODIUM_D_NM * 1e-3;
    let a = CANADA_BALSAM_ND - CANADA_BALSAM_B_UM2 / (l_d * l_d);
    isotropic(
        "canada_balsam",
        Dispersion::Cauchy(vec![a, CANADA_BALSAM_B_UM2, -2.0]),
        VISIBLE_NM,
        "Cauchy n = A + B/l^2 anchored at n_D 1.540 (usual value for cured balsam); \
         B = 0.00673 um^2 assumed (Abbe number ~42), not a measured dispersion",
    )
}

/// Schott N-BK7: Sellmeier (F2), n_D = 1.51673.
pub fn bk7() -> Isotropic {
    isotropic(
        "bk7",
        Dispersion::F2(vec![0.0, 1.03961212, 0.00600069867, 0.231792344, 0.0200179144, 1.01046945, 103.560653]),
        (300.0, 2500.0),
        "Schott N-BK7 data sheet (Sellmeier, refractiveindex.info form 2); n_D 1.51673",
    )
}

/// Soda-lime-silica window glass: n = 1.5130 − 0.003169 λ² + 0.003962 λ⁻² (Rubin 1985).
pub fn soda_lime_glass() -> Isotropic {
    isotropic(
        "soda_lime_glass",
        Dispersion::Cauchy(vec![1.5130, -0.003169, 2.0, 0.003962, -2.0]),
        (320.0, 4600.0),
        "Rubin 1985, Sol. Energy Mater. 12:275 (soda-lime-silica window glass; refractiveindex.info form 5)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalize_spellings() {
        assert_eq!(normalize("  Canada -- Balsam "), "canada_balsam");
        assert_eq!(normalize("N-BK7"), "n_bk7");
        assert_eq!(normalize(""), "");
    }

    #[test]
    fn aliases_resolve_to_registry_names() {
        for (alias, name) in aliases() {
            assert_eq!(lookup(alias).unwrap().name(), name);
            assert_eq!(normalize(alias), alias, "aliases are stored normalized");
        }
        assert_eq!(lookup("apatite").unwrap().name(), "fluorapatite");
        assert_eq!(lookup("N-BK7").unwrap().name(), "bk7");
    }

    #[test]
    fn entry_names_are_normalized_and_unique() {
        let mut all: Vec<&str> = mineral_names().into_iter().chain(isotropic_names()).chain(phase_names()).collect();
        all.extend(aliases().iter().map(|(a, _)| *a));
        for n in &all {
            assert_eq!(normalize(n), *n);
        }
        let count = all.len();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), count, "duplicate name or alias");
    }
}
