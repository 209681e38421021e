//! The library of rocks (`rock::presets`): every preset generates within its bounded work,
//! with its modal proportions by area within ± 3 % of its definition, its grains of the
//! sizes its definition asks (per-mineral factors of `rock.sizes`), a porphyry's
//! phenocrysts larger than its groundmass by the factor asked, and mica flakes with their
//! sheets across the section.

use std::collections::BTreeMap;
use thinsection_core::control::Control;
use thinsection_core::film::Film;
use thinsection_core::format::SceneFile;
use thinsection_core::material::biaxial::bunge;
use thinsection_core::rock::generate::{generate_with, map_geometry, work, RockParams};
use thinsection_core::rock::presets::PRESETS;
use thinsection_core::rock::{Grain, Labels};

/// A preset's parameters as a scene reads them, and its map for a 256² film of its field.
fn preset(name: &str) -> (RockParams, u32, f64) {
    let p = PRESETS.iter().find(|p| p.name == name).unwrap();
    let file = SceneFile::from_toml(&format!("[rock]\npreset = \"{name}\""), None).unwrap();
    let params = file.rock.unwrap().params();
    let (side, px) = map_geometry(&Film::new(256, 256, p.field_of_view_um), params.pixel_um, "rock").unwrap();
    (params, side, px)
}

/// Per parent grain: its mineral, its visible area (pixels, twin members included) and
/// whether it touches the map's edge.
fn parents(labels: &Labels, grains: &[Grain]) -> Vec<(String, u64, bool)> {
    let mut out: Vec<(String, u64, bool)> = grains.iter().map(|g| (g.mineral.clone(), 0, false)).collect();
    let w = labels.width as usize;
    for (i, &id) in labels.ids.iter().enumerate() {
        let p = grains[id as usize].parent as usize;
        out[p].1 += 1;
        let (c, r) = (i % w, i / w);
        if c == 0 || r == 0 || c == w - 1 || r == labels.height as usize - 1 {
            out[p].2 = true;
        }
    }
    out.into_iter().enumerate().filter(|(i, g)| grains[*i].parent as usize == *i && g.1 > 0).map(|(_, g)| g).collect()
}

/// The median equivalent-circle diameter (µm) of the interior grains of `mineral`.
fn median_ecd(parents: &[(String, u64, bool)], mineral: &str, px: f64) -> f64 {
    let mut d: Vec<f64> = parents
        .iter()
        .filter(|(m, _, edge)| m == mineral && !edge)
        .map(|(_, a, _)| (4.0 * *a as f64 / std::f64::consts::PI).sqrt() * px)
        .collect();
    assert!(!d.is_empty(), "no interior grain of {mineral}");
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

#[test]
fn every_preset_generates_within_its_work_with_its_modes_within_3_percent() {
    for p in PRESETS {
        let (params, side, px) = preset(p.name);
        let ctl = Control::new();
        let t = std::time::Instant::now();
        let (labels, grains) = generate_with(&params, side, px, "rock", &ctl).unwrap();
        let secs = t.elapsed().as_secs_f64();
        assert_eq!(ctl.progress(), (work(&params, side, px), work(&params, side, px)), "{}", p.name);
        let mut area: BTreeMap<&str, u64> = BTreeMap::new();
        for &id in &labels.ids {
            *area.entry(grains[id as usize].mineral.as_str()).or_default() += 1;
        }
        let total = labels.ids.len() as f64;
        let w = work(&params, side, px);
        let mut line =
            format!("{}: {side}² map, {} grains, {secs:.2} s, {w} units ({:.1} ns each):", p.name, grains.len(), secs * 1e9 / w as f64);
        for m in &params.minerals {
            let got = *area.get(m.name.as_str()).unwrap_or(&0) as f64 / total;
            line += &format!(" {} {:.3}/{:.3}", m.name, got, m.mode);
            assert!((got - m.mode).abs() <= 0.03, "{}: {} covers {got:.3} of the map, asked {}", p.name, m.name, m.mode);
        }
        eprintln!("{line}");
    }
}

#[test]
fn sized_grains_are_as_large_as_asked() {
    // Rocks without laths, and the protected grains of rocks with laths: the median
    // diameter of a mineral's grains is its factor × grain_size_um (the log-normal's
    // median), within 20 % (tens of grains).
    let cases = [
        ("peridotite", &["olivine", "spinel"][..]),
        ("sandstone", &["quartz", "blue_epoxy"]),
        ("rhyolite", &["sanidine", "biotite"]),
        ("limestone", &["calcite", "micrite"]),
        ("serpentinite", &["clinochlore", "magnetite"]),
    ];
    for (name, minerals) in cases {
        let (params, side, px) = preset(name);
        let (labels, grains) = generate_with(&params, side, px, "rock", &Control::new()).unwrap();
        let parents = parents(&labels, &grains);
        for m in minerals.iter() {
            let canonical = params.minerals.iter().find(|x| x.name == *m || (*m == "olivine" && x.name == "forsterite")).unwrap();
            let want = canonical.size * params.grain_size_um;
            let got = median_ecd(&parents, &canonical.name, px);
            eprintln!("{name}: {} median diameter {got:.1} µm, asked {want:.1}", canonical.name);
            assert!((got / want - 1.0).abs() < 0.2, "{name}: {} median diameter {got:.1} µm, asked {want:.1}", canonical.name);
        }
    }
}

#[test]
fn a_porphyry_s_phenocrysts_are_larger_than_its_groundmass_by_the_factor_asked() {
    // Andesite: labradorite phenocryst tablets (size factor 2, placed first) and augite
    // phenocrysts (1.25, equant, not crossed by laths) at their asked median diameters
    // (factor × grain_size_um) within 20 %; the labradorite / andesine-microlite ratio
    // (2 / 0.25 = 8, both laths) within 25 %; augite / microlites at least 90 % of its
    // factor 5 (microlites are cut by the phenocrysts placed before them, so they show
    // smaller, never larger).
    let (params, side, px) = preset("andesite");
    let (labels, grains) = generate_with(&params, side, px, "rock", &Control::new()).unwrap();
    let parents = parents(&labels, &grains);
    let size = |m: &str| params.minerals.iter().find(|x| x.name == m).unwrap().size;
    let ground = median_ecd(&parents, "andesine", px);
    for pheno in ["labradorite", "augite"] {
        let (got, want) = (median_ecd(&parents, pheno, px), size(pheno) * params.grain_size_um);
        let (ratio, factor) = (got / ground, size(pheno) / size("andesine"));
        eprintln!("andesite: {pheno} median diameter {got:.1} µm (asked {want:.1}), {ratio:.2} × the microlites' (asked {factor})");
        assert!((got / want - 1.0).abs() < 0.2, "{pheno}: {got:.1} µm, asked {want:.1}");
        if pheno == "labradorite" {
            assert!((ratio / factor - 1.0).abs() < 0.25, "{pheno}: {ratio:.2}, asked {factor}");
        } else {
            assert!(ratio >= 0.9 * factor, "{pheno}: {ratio:.2}, asked {factor}");
        }
    }
}

#[test]
fn mica_flakes_lie_along_the_foliation_with_their_sheets_across_the_section() {
    // Schist: every muscovite and biotite flake has its sheet normal (crystal z) in the
    // section plane, normal to the lineation (x): along y; and the garnets are not crossed.
    let (params, side, px) = preset("schist");
    let (labels, grains) = generate_with(&params, side, px, "rock", &Control::new()).unwrap();
    // Within the sheet, b takes any direction: its vertical component is uniform in
    // [−1, 1] over the flakes (cos of a uniform angle: mean 0, mean square 1/2), so the
    // flakes' birefringences and colours differ.
    let mut flakes = 0;
    let (mut sum, mut sum_sq) = (0.0, 0.0);
    for (i, g) in grains.iter().enumerate() {
        if g.parent as usize == i && (g.mineral == "muscovite" || g.mineral == "biotite") {
            let normal = bunge(g.euler_deg).transpose() * nalgebra::Vector3::z();
            assert!(normal.z.abs() < 1e-9 && normal.x.abs() < 1e-9, "{}: sheet normal {normal:?}", g.mineral);
            let b = bunge(g.euler_deg).transpose() * nalgebra::Vector3::y();
            sum += b.z;
            sum_sq += b.z * b.z;
            flakes += 1;
        }
    }
    assert!(flakes > 50, "{flakes} flakes");
    let (mean, mean_sq) = (sum / flakes as f64, sum_sq / flakes as f64);
    let se = (0.5 / flakes as f64).sqrt();
    assert!(
        mean.abs() < 4.0 * se && (mean_sq - 0.5).abs() < 4.0 * (0.125 / flakes as f64).sqrt(),
        "b's vertical component: mean {mean}, mean square {mean_sq}"
    );
    // A garnet porphyroblast keeps the whole cell: its pixels form one convex-ish blob,
    // so its visible area matches its fitted share (the mode test), and no flake id lies
    // inside a garnet's bounding box interior surrounded by garnet on all four sides.
    let w = labels.width as usize;
    let is = |i: usize, m: &str| grains[labels.ids[i] as usize].mineral == m;
    for r in 1..labels.height as usize - 1 {
        for c in 1..w - 1 {
            let i = r * w + c;
            if !is(i, "almandine") && [i - 1, i + 1, i - w, i + w].iter().all(|&j| is(j, "almandine")) {
                panic!("a {} pixel inside almandine at ({c}, {r})", grains[labels.ids[i] as usize].mineral);
            }
        }
    }
}

#[test]
fn bad_sizes_get_one_line_errors_that_name_the_key() {
    let cases = [
        ("minerals = { quartz = 0.5, calcite = 0.5 }\nsizes = { quartz = 0 }", "rock.sizes.quartz"),
        ("minerals = { quartz = 0.5, calcite = 0.5 }\nsizes = { quartz = 50 }", "rock.sizes.quartz"),
        ("minerals = { quartz = 0.5, calcite = 0.5 }\nsizes = { olivine = 2 }", "rock.sizes.forsterite"),
        ("minerals = { quartz = 0.5, calcite = 0.5 }\nsizes = { quartz = 'big' }", "rock.sizes.quartz"),
        ("minerals = { quartz = 0.5, calcite = 0.5 }\nsizes = { quartz = 2 }\ngeometry = 'volume'", "rock.sizes"),
        ("minerals = { quartz = 0.5, calcite = 0.5 }\ngrain_size_um = 50\npixel_um = 10\nsizes = { quartz = 0.1 }", "rock.sizes.quartz"),
    ];
    for (rock, key) in cases {
        let e = SceneFile::from_toml(&format!("[rock]\n{rock}"), None).unwrap_err().to_string();
        assert!(e.contains(key) && !e.contains('\n'), "{rock}: {e}");
    }
    // A preset's sizes follow its minerals: given minerals keep only their own.
    let f = SceneFile::from_toml("[rock]\npreset = \"andesite\"\nminerals = { labradorite = 0.3, glass_andesitic = 0.7 }", None).unwrap();
    assert_eq!(f.rock.unwrap().sizes, [("labradorite".to_string(), 2.0)]);
}
