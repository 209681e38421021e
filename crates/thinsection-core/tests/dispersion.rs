//! Every registry material's indices pinned independently of `material::lookup`: against
//! published tables, and against each published dispersion formula typed here from its
//! source and evaluated here, at the Fraunhofer and mercury lines and the ends of each
//! material's valid range. A wrong coefficient, a swapped o/e pair, a pole squared or not
//! (refractiveindex.info forms 1 and 2), or a unit slip (nm against µm) fails here, where
//! the closed-form tests of the renderer, which take Δn from `lookup` on both sides,
//! cannot see it.
//!
//! Tolerances are the precision of the published values: half a unit in their last
//! digit for tables; rounding (1e-12) for a formula evaluated at the same wavelength.
//! Where a source gives only n_D (the one-term fits, the scaled carbonates, Canada
//! balsam), n_D is pinned to its digits and the documented form of the fit is checked,
//! not a dispersion that nobody measured.

use thinsection_core::material::{lookup, Material};

/// Fraunhofer and mercury lines (nm): h (Hg), F (H), D (Na), C (H).
const LINES: [f64; 4] = [404.656, 486.133, 589.3, 656.273];

fn indices(name: &str, wl: f64) -> (f64, f64) {
    lookup(name).unwrap().indices(wl).unwrap_or_else(|e| panic!("{name} at {wl} nm: {e}"))
}

/// The lines inside a range, and the range's ends.
fn wavelengths(range_nm: (f64, f64)) -> Vec<f64> {
    let mut v: Vec<f64> = LINES.iter().copied().filter(|w| (range_nm.0..=range_nm.1).contains(w)).collect();
    v.extend([range_nm.0, range_nm.1]);
    v
}

/// refractiveindex.info form 2: n² = 1 + C₀ + Σ Bᵢλ²/(λ² − Cᵢ), λ in µm.
fn form2(c0: f64, terms: &[(f64, f64)], wl_nm: f64) -> f64 {
    let l2 = (wl_nm * 1e-3).powi(2);
    (1.0 + c0 + terms.iter().map(|(b, c)| b * l2 / (l2 - c)).sum::<f64>()).sqrt()
}

/// refractiveindex.info form 1: n² = 1 + Σ Bᵢλ²/(λ² − Cᵢ²), λ in µm.
fn form1(terms: &[(f64, f64)], wl_nm: f64) -> f64 {
    let l2 = (wl_nm * 1e-3).powi(2);
    (1.0 + terms.iter().map(|(b, c)| b * l2 / (l2 - c * c)).sum::<f64>()).sqrt()
}

/// n² = A + B/(λ² − C) − Dλ², λ in µm.
fn form_h(a: f64, b: f64, c: f64, d: f64, wl_nm: f64) -> f64 {
    let l2 = (wl_nm * 1e-3).powi(2);
    (a + b / (l2 - c) - d * l2).sqrt()
}

struct Formula {
    name: &'static str,
    range_nm: (f64, f64),
    /// (n_o, n_e) at a wavelength in nm; n_o twice for an isotropic medium.
    n: fn(f64) -> (f64, f64),
}

/// The published formulas, with coefficients typed from their sources.
fn formulas() -> Vec<Formula> {
    vec![
        // G. Ghosh, Opt. Commun. 163:95 (1999), calcite, 0.204-2.172 µm.
        Formula {
            name: "calcite",
            range_nm: (204.0, 2172.0),
            n: |w| {
                (
                    form2(0.73358749, &[(0.96464345, 1.94325203e-2), (1.82831454, 120.0)], w),
                    form2(0.35859695, &[(0.82427830, 1.06689543e-2), (0.14429128, 120.0)], w),
                )
            },
        },
        // Ghosh (1999), α-quartz, 0.198-2.0531 µm.
        Formula {
            name: "quartz",
            range_nm: (198.0, 2053.1),
            n: |w| {
                (
                    form2(0.28604141, &[(1.07044083, 1.00585997e-2), (1.10202242, 100.0)], w),
                    form2(0.28851804, &[(1.09509924, 1.02101864e-2), (1.15662475, 100.0)], w),
                )
            },
        },
        // I. H. Malitson, M. J. Dodge, J. Opt. Soc. Am. 62:1405 (1972), sapphire, 0.2-5 µm.
        Formula {
            name: "corundum",
            range_nm: (200.0, 5000.0),
            n: |w| {
                (
                    form1(&[(1.4313493, 0.0726631), (0.65054713, 0.1193242), (5.3414021, 18.028251)], w),
                    form1(&[(1.5039759, 0.0740288), (0.55069141, 0.1216529), (6.5927379, 20.072248)], w),
                )
            },
        },
        // J. R. DeVore, J. Opt. Soc. Am. 41:416 (1951), rutile: n² = A + B/(λ² − C).
        Formula {
            name: "rutile",
            range_nm: (430.0, 1530.0),
            n: |w| (form_h(5.913, 0.2441, 0.0803, 0.0, w), form_h(7.197, 0.3322, 0.0843, 0.0, w)),
        },
        // M. J. Weber, Handbook of Optical Materials (CRC, 2003), §1.3.4, Ca₅(PO₄)₃F, 0.4-1.0 µm.
        Formula {
            name: "fluorapatite",
            range_nm: (400.0, 1000.0),
            n: |w| (form_h(2.626769, 0.014626, 0.012833, 0.007653, w), form_h(2.620175, 0.014703, 0.011037, 0.007544, w)),
        },
        // SCHOTT, Optical Glass Data Sheets, N-BK7 Sellmeier (B₁..₃, C₁..₃ in µm²).
        Formula {
            name: "bk7",
            range_nm: (300.0, 2500.0),
            n: |w| {
                let n = form2(0.0, &[(1.03961212, 0.00600069867), (0.231792344, 0.0200179144), (1.01046945, 103.560653)], w);
                (n, n)
            },
        },
        // M. Rubin, Sol. Energy Mater. 12:275 (1985), soda-lime-silica glass:
        // n = 1.5130 − 0.003169 λ² + 0.003962 λ⁻².
        Formula {
            name: "soda_lime_glass",
            range_nm: (320.0, 4600.0),
            n: |w| {
                let l = w * 1e-3;
                let n = 1.5130 - 0.003169 * l * l + 0.003962 / (l * l);
                (n, n)
            },
        },
    ]
}

#[test]
fn registry_formulas_are_the_published_ones() {
    for f in formulas() {
        let m = lookup(f.name).unwrap();
        assert_eq!(m.range_nm(), f.range_nm, "{}: valid range", f.name);
        for wl in wavelengths(f.range_nm) {
            let (o, e) = m.indices(wl).unwrap();
            let (po, pe) = (f.n)(wl);
            assert!((o - po).abs() < 1e-12 && (e - pe).abs() < 1e-12, "{} at {wl} nm: ({o}, {e}), published formula ({po}, {pe})", f.name);
        }
    }
}

#[test]
fn bk7_matches_the_schott_data_sheet() {
    // SCHOTT, Optical Glass Data Sheets, N-BK7: refractive indices at the F, e, d, He-Ne,
    // C lines and 1060 nm (five decimals), and the Abbe number ν_d = 64.17.
    for (wl, n) in [(486.133, 1.52238), (546.074, 1.51872), (587.562, 1.51680), (632.8, 1.51509), (656.273, 1.51432), (1060.0, 1.50669)] {
        let got = indices("bk7", wl).0;
        assert!((got - n).abs() <= 5e-6, "N-BK7 at {wl} nm: {got}, data sheet {n}");
    }
    let n = |wl| indices("bk7", wl).0;
    let abbe = (n(587.562) - 1.0) / (n(486.133) - n(656.273));
    assert!((abbe - 64.17).abs() <= 0.005, "ν_d = {abbe}");
}

#[test]
fn quartz_matches_the_crystran_handbook() {
    // Crystran Ltd., The Crystran Handbook of Infra-red and Ultra-violet Optical
    // Materials, 5th ed. (2023), crystal quartz, n_o and n_e to three decimals.
    let table = [
        (400.0, 1.558, 1.567),
        (488.0, 1.550, 1.559),
        (590.0, 1.544, 1.553),
        (633.0, 1.543, 1.552),
        (694.0, 1.541, 1.550),
        (1064.0, 1.534, 1.543),
        (1550.0, 1.528, 1.536),
        (2010.0, 1.521, 1.529),
    ];
    for (wl, no, ne) in table {
        let (o, e) = indices("quartz", wl);
        assert!((o - no).abs() <= 5e-4 && (e - ne).abs() <= 5e-4, "quartz at {wl} nm: ({o:.5}, {e:.5}), handbook ({no}, {ne})");
    }
}

#[test]
fn calcite_at_the_sodium_d_line() {
    // Handbook values at 589.3 nm (five decimals): calcite ω 1.65835, ε 1.48640 (R. A.
    // Chipman, W. S. T. Lam, G. Young, Polarized Light and Optical Systems, CRC 2019,
    // ch. 22, after the CRC Handbook of Chemistry and Physics). Ghosh's fit reproduces ω
    // to 1e-5 (a fit of many lines, not an interpolation of these), and lies 2.7e-4 below
    // ε: a disagreement between the two published sources, not a coding error (the
    // formula itself is pinned above), that changes calcite's birefringence by 0.16 %.
    let (o, e) = indices("calcite", 589.3);
    assert!((o - 1.65835).abs() <= 1e-5, "calcite ω {o}");
    assert!((e - 1.48640 + 2.7e-4).abs() <= 1e-5, "calcite ε {e}: no longer 2.7e-4 below the handbook's 1.48640");
}

/// n_D anchor, its digits, and the source of the one-term fits and scaled carbonates.
const N_D: [(&str, f64, f64); 7] = [
    // Gemmological and optical-mineralogy values (e.g. W. A. Deer, R. A. Howie,
    // J. Zussman, An Introduction to the Rock-Forming Minerals; J. W. Anthony et al.,
    // Handbook of Mineralogy), three decimals.
    ("beryl", 1.570, 1.566),
    ("zircon", 1.925, 1.984),
    ("tourmaline", 1.640, 1.620),
    ("nepheline", 1.537, 1.533),
    // Anthony, Bideaux, Bladh, Nichols, Handbook of Mineralogy (Mineral Data Publishing).
    ("dolomite", 1.680, 1.500),
    ("magnesite", 1.700, 1.509),
    ("siderite", 1.875, 1.633),
];

#[test]
fn n_d_anchored_materials_keep_their_n_d() {
    for (name, no, ne) in N_D {
        let (o, e) = indices(name, 589.3);
        assert!((o - no).abs() <= 5e-4 && (e - ne).abs() <= 5e-4, "{name} at 589.3 nm: ({o:.4}, {e:.4}), n_D ({no}, {ne})");
    }
    // Canada balsam: n_D = 1.540, the usual value for the cured resin.
    let n = indices("canada_balsam", 589.3).0;
    assert!((n - 1.540).abs() <= 5e-4, "balsam n_D {n}");
}

#[test]
fn one_term_fits_have_their_documented_form() {
    // n² = 1 + Bλ²/(λ² − C), one pole C shared by o and e: 1/(n² − 1) = 1/B − (C/B)/λ² is
    // linear in 1/λ², with C = −slope/intercept the same for both rays. The B−G
    // dispersion n_o(430.8) − n_o(686.7) is the anchor of each fit: 0.014 (beryl), 0.039
    // (zircon), 0.017 (tourmaline), 0.010 (nepheline, assumed), three decimals.
    for (name, bg) in [("beryl", 0.014), ("zircon", 0.039), ("tourmaline", 0.017), ("nepheline", 0.010)] {
        let y = |wl: f64, ray: usize| {
            let (o, e) = indices(name, wl);
            1.0 / ([o, e][ray].powi(2) - 1.0)
        };
        let x = |wl: f64| 1.0 / (wl * 1e-3).powi(2);
        let pole = |ray| {
            let (w0, w1, w2) = (400.0, 550.0, 750.0);
            let slope = (y(w2, ray) - y(w0, ray)) / (x(w2) - x(w0));
            let mid = y(w0, ray) + slope * (x(w1) - x(w0));
            assert!((mid - y(w1, ray)).abs() < 1e-12, "{name}: not a one-term Sellmeier");
            let intercept = y(w0, ray) - slope * x(w0);
            -slope / intercept
        };
        let (co, ce) = (pole(0), pole(1));
        assert!((co - ce).abs() < 1e-9, "{name}: poles {co}, {ce} µm²");
        let got = indices(name, 430.8).0 - indices(name, 686.7).0;
        assert!((got - bg).abs() <= 5e-4, "{name}: B−G dispersion {got}");
    }
}

#[test]
fn carbonates_carry_calcite_dispersion_scaled_about_vacuum() {
    // Documented form: n(λ) = 1 + s (n_calcite(λ) − 1), s fixed by n_D.
    for (name, _, _) in &N_D[4..] {
        let ratio = |wl: f64, ray: usize| {
            let (c, m) = (indices("calcite", wl), indices(name, wl));
            ([m.0, m.1][ray] - 1.0) / ([c.0, c.1][ray] - 1.0)
        };
        for ray in 0..2 {
            let s = ratio(589.3, ray);
            for wl in wavelengths(lookup(name).unwrap().range_nm()) {
                assert!((ratio(wl, ray) - s).abs() < 1e-12, "{name} at {wl} nm");
            }
        }
    }
}

#[test]
fn canada_balsam_is_a_cauchy_law_with_the_assumed_b() {
    // n = A + B/λ², B = 0.00673 µm² (assumed: Abbe number ≈ 42; no measured dispersion
    // of balsam is used), anchored at n_D.
    let nd = indices("canada_balsam", 589.3).0;
    for wl in wavelengths((380.0, 780.0)) {
        let want = nd + 0.00673 * (1.0 / (wl * 1e-3).powi(2) - 1.0 / 0.5893f64.powi(2));
        let got = indices("canada_balsam", wl).0;
        assert!((got - want).abs() < 1e-12, "balsam at {wl} nm: {got} vs {want}");
    }
}

#[test]
fn air_is_vacuum() {
    for wl in [200.0, 404.656, 589.3, 2500.0] {
        assert_eq!(indices("air", wl), (1.0, 1.0));
    }
}

/// Biaxial minerals: their registry entries are the literature's n_D values (cited per
/// entry in `biaxial_data.rs`); the dispersion must pass through them and give the entry's
/// B-G dispersion n(430.8) − n(686.7), the documented fit form.
#[test]
fn biaxial_minerals_reproduce_their_published_n_d_and_dispersion() {
    for e in thinsection_core::material::biaxial_data::BIAXIAL {
        let Material::Biaxial(m) = lookup(e.name).unwrap() else { panic!("{} is not biaxial", e.name) };
        let n = m.principal(589.3).unwrap();
        let (g, b) = (m.principal(430.8).unwrap(), m.principal(686.7).unwrap());
        for i in 0..3 {
            assert!((n[i] - e.n_d[i]).abs() < 1e-12, "{}: {} vs {}", e.name, n[i], e.n_d[i]);
            assert!((g[i] - b[i] - e.bg_dispersion).abs() < 1e-9, "{}", e.name);
        }
    }
}

#[test]
fn every_registry_material_is_pinned_here() {
    let pinned: Vec<&str> = formulas()
        .iter()
        .map(|f| f.name)
        .chain(N_D.iter().map(|(n, _, _)| *n))
        .chain(["canada_balsam", "air", "quartz_left"])
        .chain(["penninite"]) // its Δn(λ) and Michel-Lévy colours: tests/phases.rs
        .chain(["micrite"]) // calcite's indices: micrite_has_the_indices_of_calcite
        .chain(thinsection_core::material::biaxial_data::BIAXIAL.iter().map(|e| e.name))
        .collect();
    for name in thinsection_core::material::mineral_names().into_iter().chain(thinsection_core::material::isotropic_names()) {
        assert!(pinned.contains(&name), "{name} has no independent check");
    }
    // Isotropic media report one index twice.
    assert!(matches!(lookup("bk7").unwrap(), Material::Isotropic(_)));
}

/// Micrite is fine calcite: calcite's indices (Ghosh 1999, pinned above) at every wavelength.
#[test]
fn micrite_has_the_indices_of_calcite() {
    for wl in [204.0, 404.656, 486.1, 589.3, 656.3, 1000.0, 2172.0] {
        assert_eq!(indices("micrite", wl), indices("calcite", wl), "{wl} nm");
    }
}

/// Left-handed quartz has quartz's indices (Ghosh 1999) everywhere; only its rotation differs.
#[test]
fn left_handed_quartz_has_the_indices_of_quartz() {
    let (q, l) = (lookup("quartz").unwrap(), lookup("quartz_left").unwrap());
    assert_eq!(q.range_nm(), l.range_nm());
    for i in 0..=100 {
        let wl = 198.0 + (2053.1 - 198.0) * i as f64 / 100.0;
        assert_eq!(q.indices(wl).unwrap(), l.indices(wl).unwrap());
    }
}
