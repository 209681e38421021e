//! Scene files: what lies on the stage and how it is looked at, as the user writes it
//! (TOML, or the same nested tables from a front end), read into a [`SceneFile`]: every
//! key checked, every default filled in. A scene file expands into the layer stack of a
//! [`SceneSpec`] (slide, balsam, specimen, balsam, cover, accessory plates) and the
//! render [`Settings`].
//!
//! Every key, its default and its range are in [`schema::KEYS`]; the rules that tie keys
//! together (one illuminant, plate or wedge keys, rays or rays per pixel, film and map
//! limits) are in [`SceneFile::read`]. Errors are one line that names `table.key`, the
//! value and what is allowed, with a "did you mean" suggestion for misspelt keys and
//! names.
//!
//! Units are in the key names: µm (`_um`), nm (`_nm`), degrees (`_deg`).

mod check;
mod film;
mod keys;
mod mineral_tables;
mod plates;
mod rock;
pub mod schema;
pub mod section;
mod tables;
#[cfg(test)]
mod tests;
mod update;
pub mod value;

use crate::camera::Optics;
use crate::error::{Error, Result};
use crate::film::Film;
use crate::illuminant::Illuminant;
use crate::integrator::Settings;
use crate::material::{self};
use crate::rock::generate::{self as rock_generate, RockParams};
use crate::rock::import::{self as rock_import, MapLoader};
use crate::scene::mineral::{self, MineralSpec};
use crate::scene::specimen::AxisOrientation;
use crate::scene::{LayerSpec, RockGrains, Scene, SceneSpec, Shape};
use crate::spectrum::WavelengthGrid;
use check::{key_err, toml_error, Tab};
use film::{read_film, read_render};
pub use keys::{
    Camera, Display, Exposure, IlluminantKey, ImportedMap, Microscope, Mode, Mount, PlateKeys, Polar, RenderKeys, RockKeys, ShapeKind,
    SpecimenKeys, WavelengthSampling,
};
use plates::read_plates;
pub use plates::{plate_retardation_nm, plate_thickness_um};
use rock::read_rock_table;
use schema::TABLES;
use serde::Serialize;
use std::path::Path;
pub use tables::read_illuminant;
use tables::{read_camera, read_display, read_lamp, read_microscope, read_minerals, read_mount, read_specimen, read_wavelengths, Span};
use update::count_read;
pub use update::reads;
use value::{Table, Value};

/// First line of [`SceneFile::to_toml`].
pub const TOML_HEADER: &str = "# thinsection scene (normalised: every key, defaults filled in; see docs/scene-format.md)\n";

/// A scene file read and checked, every default filled in (the normalised scene).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneFile {
    pub title: String,
    /// The scene's own minerals (`[[mineral]]`), names normalised.
    pub mineral: Vec<MineralSpec>,
    pub microscope: Microscope,
    pub illuminant: IlluminantKey,
    pub wavelengths: WavelengthGrid,
    /// The single crystal; not written when the specimen is a rock.
    pub specimen: SpecimenKeys,
    /// A generated rock, the specimen instead of `specimen`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rock: Option<RockKeys>,
    pub mount: Mount,
    pub plate: Vec<PlateKeys>,
    #[serde(serialize_with = "film_keys")]
    pub film: Film,
    pub render: RenderKeys,
    pub display: Display,
    /// The camera, applied after the render in Python; absent: the ideal film.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub camera: Option<Camera>,
    /// The lamp itself (a file's table read in).
    #[serde(skip)]
    pub lamp: Illuminant,
    /// Pixels of the whole film that can receive light ([`Optics::lit_pixel_count`]).
    #[serde(skip)]
    pub lit_pixels: u64,
    /// A rock of grains as volumes: its keys ([`section`]); written into their tables.
    #[serde(skip)]
    pub section: Option<section::SectionKeys>,
}

/// `[film]` as the file writes it: the window as `window_*` keys.
fn film_keys<S: serde::Serializer>(f: &Film, s: S) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(None)?;
    m.serialize_entry("width", &f.width)?;
    m.serialize_entry("height", &f.height)?;
    m.serialize_entry("field_of_view_um", &f.field_of_view_um)?;
    if let Some(w) = f.window {
        for (k, v) in [("window_x", w.x), ("window_y", w.y), ("window_width", w.width), ("window_height", w.height)] {
            m.serialize_entry(k, &v)?;
        }
    }
    m.end()
}

// --- reading --------------------------------------------------------------------------

impl SceneFile {
    /// Reads scene TOML. Relative file paths in it are taken from `base_dir` (else the
    /// working directory). Imported grain maps need a decoder: see [`Self::read_with`].
    pub fn from_toml(text: &str, base_dir: Option<&Path>) -> Result<SceneFile> {
        SceneFile::from_toml_with(text, base_dir, &mut rock_import::no_loader)
    }

    /// As [`Self::from_toml`], with `loader` decoding imported grain maps.
    pub fn from_toml_with(text: &str, base_dir: Option<&Path>, loader: &mut MapLoader) -> Result<SceneFile> {
        let table: toml::Table = toml::from_str(text).map_err(|e| toml_error(&e, text))?;
        SceneFile::read_with(&Value::from(toml::Value::Table(table)), base_dir, loader)
    }

    /// Reads a scene given as nested tables (the TOML structure).
    pub fn read(raw: &Value, base_dir: Option<&Path>) -> Result<SceneFile> {
        SceneFile::read_with(raw, base_dir, &mut rock_import::no_loader)
    }

    /// As [`Self::read`], with `loader` decoding the label images and EBSD maps of
    /// `[rock]` (the front end's: the core has no image or EBSD decoder).
    pub fn read_with(raw: &Value, base_dir: Option<&Path>, loader: &mut MapLoader) -> Result<SceneFile> {
        count_read();
        let top = raw.as_table().ok_or_else(|| key_err("scene", None, format!("must be a table, not {}", raw.type_name())))?;
        let top_keys: Vec<&str> = std::iter::once("title").chain(TABLES).collect();
        let top_tab = Tab::top(top);
        top_tab.check_keys(&top_keys)?;
        let title = top_tab.s("title")?;

        // [[mineral]]: read first, as the other tables name them.
        let minerals = read_minerals(top)?;

        let microscope = read_microscope(top)?;
        let default_lamp: Table = vec![("name".into(), Value::Str("D65".into()))];
        let (illuminant, lamp) = read_lamp(&Tab::table(top, "illuminant", &default_lamp)?, base_dir)?;
        let wavelengths = read_wavelengths(top, &illuminant, &lamp)?;
        let range = Span::new(&minerals, &wavelengths);
        let specimen = read_specimen(top, &range)?;
        let rock = read_rock_table(top, &range, base_dir, loader)?;
        let mount = read_mount(top, &range)?;
        let plate = read_plates(top, &range)?;
        let film = read_film(top, &microscope, rock.as_ref())?;
        let (render, lit_pixels) = read_render(top, &film, &microscope, rock.is_some(), wavelengths.samples as u64)?;
        let display = read_display(top)?;
        let camera = read_camera(top)?;
        let section = section::read(top, rock.as_ref(), &microscope, &mount, &film, render.method)?;

        let file = SceneFile {
            title,
            mineral: minerals,
            microscope,
            illuminant,
            wavelengths,
            specimen,
            rock,
            mount,
            plate,
            film,
            render,
            display,
            camera,
            lamp,
            lit_pixels,
            section,
        };
        // Last word: the prepared scene and settings accept it (they should: a failure here
        // is a gap in the checks above). A generated rock is checked, not generated.
        file.check().map_err(|e| key_err("scene", None, format!("rejected by the core: {e}")))?;
        Ok(file)
    }

    /// The normalised scene as TOML (reads back to an equal [`SceneFile`]).
    pub fn to_toml(&self) -> String {
        let mut table = toml::Table::try_from(self).unwrap_or_default();
        for (key, empty) in [("plate", self.plate.is_empty()), ("mineral", self.mineral.is_empty())] {
            if empty {
                table.remove(key);
            }
        }
        if self.rock.is_some() {
            table.remove("specimen");
        }
        if let Some(s) = &self.section {
            s.write(&mut table);
        }
        format!("{TOML_HEADER}{}", toml::to_string(&table).unwrap_or_default())
    }

    /// The normalised scene as JSON (every table, `plate` an array; `rock` or
    /// `specimen`).
    pub fn to_json(&self) -> String {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let (Some(m), true) = (v.as_object_mut(), self.rock.is_some()) {
            m.remove("specimen");
        }
        if let Some(s) = &self.section {
            s.write_json(&mut v);
        }
        v.to_string()
    }

    /// The microscope's optics between lamp and film.
    pub fn optics(&self) -> Optics {
        optics_of(&self.microscope)
    }

    /// Rays to trace: `render.rays`, or `rays_per_pixel` × lit pixels.
    pub fn rays(&self) -> u64 {
        match (self.render.rays, self.render.rays_per_pixel) {
            (Some(r), _) => r,
            (None, rpp) => rpp.unwrap_or(1) * self.lit_pixels.max(1),
        }
    }

    /// Display exposure: `display.exposure`, or for `"auto"` 2 when a polarizer (or the
    /// analyzer) is in — an ideal polarizer passes half of the unpolarized lamp, so the
    /// lamp seen through parallel ideal polars is white — else 1.
    pub fn exposure(&self) -> f64 {
        match self.display.exposure {
            Exposure::Value(x) => x,
            Exposure::Auto => {
                let m = &self.microscope;
                if m.polarizer_deg == Polar::Out && m.analyzer_deg == Polar::Out {
                    1.0
                } else {
                    2.0
                }
            }
        }
    }

    /// The lamp's relative power on the wavelength grid.
    pub fn lamp_spd(&self) -> Result<Vec<f64>> {
        Ok(self.lamp.spd(&self.wavelengths)?.values)
    }

    /// The layer stack from the lamp to the film: slide, balsam, specimen, balsam, cover
    /// (each left out at thickness 0), then the accessory plates.
    pub fn spec(&self) -> Result<SceneSpec> {
        let m = &self.mount;
        let mut layers = Vec::new();
        let mut iso = |name: &str, material: &str, t: f64| {
            if t > 0.0 {
                layers.push(LayerSpec::Isotropic { name: name.into(), material: material.into(), thickness_um: t });
            }
        };
        iso("slide", &m.slide_material, m.slide_thickness_um);
        iso("balsam below", &m.balsam_material, m.balsam_below_um);
        let s = &self.specimen;
        let shape = match s.shape {
            ShapeKind::Plate => Shape::Plate { thickness_um: s.thickness_um.unwrap_or_default() },
            ShapeKind::Wedge => Shape::Wedge {
                angle_deg: s.wedge_angle_deg.unwrap_or_default(),
                edge_thickness_um: s.edge_thickness_um.unwrap_or_default(),
            },
        };
        match &self.rock {
            Some(r) if self.section.is_some() => layers.push(self.section.as_ref().expect("checked").layer(r, &self.microscope)),
            Some(r) => layers.push(LayerSpec::Rock {
                name: "rock".into(),
                thickness_um: r.thickness_um,
                grains: match &r.map {
                    Some(m) => RockGrains::Map { labels: m.labels.clone(), table: m.grains.clone() },
                    None => RockGrains::Generated(r.params()),
                },
                conoscopic_point_um: r.conoscopic_point_um,
            }),
            None => layers.push(LayerSpec::Specimen {
                name: if s.name.is_empty() { "specimen".into() } else { s.name.clone() },
                material: s.mineral.clone(),
                axis: AxisOrientation { azimuth_deg: s.azimuth_deg.unwrap_or(0.0), plunge_deg: s.plunge_deg.unwrap_or(0.0) },
                frame: self.specimen_frame()?.map(|f| [0, 1, 2].map(|j| [f[(0, j)], f[(1, j)], f[(2, j)]])),
                shape,
            }),
        }
        let mut iso = |name: &str, material: &str, t: f64| {
            if t > 0.0 {
                layers.push(LayerSpec::Isotropic { name: name.into(), material: material.into(), thickness_um: t });
            }
        };
        iso("balsam above", &m.balsam_material, m.balsam_above_um);
        iso("cover", &m.cover_material, m.cover_thickness_um);
        for (i, p) in self.plate.iter().enumerate() {
            let thickness_um = plate_thickness_um(p, &self.mineral)?;
            if thickness_um == 0.0 {
                continue; // a quartz wedge pulled out
            }
            layers.push(LayerSpec::Crystal {
                name: if p.name.is_empty() { format!("plate {i}") } else { p.name.clone() },
                material: p.mineral.clone(),
                thickness_um,
                axis: AxisOrientation { azimuth_deg: p.azimuth_deg, plunge_deg: p.plunge_deg },
                on_stage: p.on_stage,
            });
        }
        let source = if self.render.wavelength_sampling == WavelengthSampling::Illuminant && self.wavelengths.samples > 1 {
            Some(self.lamp_spd()?)
        } else {
            None
        };
        Ok(SceneSpec {
            wavelengths: self.wavelengths.clone(),
            source,
            polarizer_deg: self.microscope.polarizer_deg.degrees(),
            analyzer_deg: self.microscope.analyzer_deg.degrees(),
            stage_deg: self.microscope.stage_deg,
            optics: self.optics(),
            film: self.film,
            layers,
            minerals: self.mineral.clone(),
        })
    }

    /// The specimen crystal's principal axes (columns) in the specimen frame, from its
    /// Euler angles or named section (`None`: the optic axis of `azimuth_deg`/`plunge_deg`).
    /// Euler angles are Bunge's g (sample → crystal); the crystal frame is x ∥ a*, z ∥ c.
    pub fn specimen_frame(&self) -> Result<Option<nalgebra::Matrix3<f64>>> {
        let s = &self.specimen;
        let m = mineral::resolve(&self.mineral, &s.mineral)?;
        let azimuth = s.azimuth_deg.unwrap_or(0.0);
        Ok(match (&m, s.euler_deg, s.section.as_deref()) {
            (material::Material::Biaxial(b), Some(e), _) => Some(material::biaxial::bunge(e).transpose() * b.optic_frame()),
            (_, Some(e), _) => Some(crate::scene::specimen::frame_of_axis(material::biaxial::bunge(e).row(2).transpose())),
            (material::Material::Biaxial(b), None, Some(sec)) => {
                Some(material::biaxial::section_named(sec)?.frame(b.v_z(material::SODIUM_D_NM)?, azimuth))
            }
            (_, None, Some("basal")) => Some(crate::scene::specimen::frame_of_axis(nalgebra::Vector3::z())),
            (_, None, Some("prism")) => {
                let a = azimuth.to_radians();
                Some(crate::scene::specimen::frame_of_axis(nalgebra::Vector3::new(a.cos(), a.sin(), 0.0)))
            }
            _ => None,
        })
    }

    /// The two indices (fast, slow) of the specimen's section at normal incidence and
    /// `wavelength_nm`: for wave normal ẑ, 1/n² are the eigenvalues of the xy block of
    /// ε⁻¹ (Born & Wolf §15.3). Their difference is the section's birefringence.
    pub fn section_indices(&self, wavelength_nm: f64) -> Result<(f64, f64)> {
        let m = mineral::resolve(&self.mineral, &self.specimen.mineral)?;
        let n = m.principal_indices(wavelength_nm)?;
        let frame = match self.specimen_frame()? {
            Some(f) => f,
            None => {
                let a = AxisOrientation {
                    azimuth_deg: self.specimen.azimuth_deg.unwrap_or(0.0),
                    plunge_deg: self.specimen.plunge_deg.unwrap_or(0.0),
                };
                crate::scene::specimen::frame_of_axis(a.axis(0.0))
            }
        };
        let inv = frame
            * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0 / (n[0] * n[0]), 1.0 / (n[1] * n[1]), 1.0 / (n[2] * n[2])))
            * frame.transpose();
        let block = nalgebra::Matrix2::new(inv[(0, 0)], inv[(0, 1)], inv[(1, 0)], inv[(1, 1)]);
        let ev = block.symmetric_eigenvalues();
        let (a, b) = (1.0 / ev[0].max(ev[1]).sqrt(), 1.0 / ev[0].min(ev[1]).sqrt());
        Ok((a, b))
    }

    /// The render settings (`rays` resolved to a total; no map memory limit).
    pub fn settings(&self) -> Settings {
        let r = &self.render;
        Settings {
            method: r.method,
            rays: self.rays(),
            seed: r.seed,
            all_wavelengths: r.all_wavelengths,
            supersample: r.supersample,
            map_phase: r.map_phase,
            map_memory_limit_bytes: None,
        }
    }

    /// The prepared scene (materials tabulated on the grid), after checking the settings;
    /// a generated rock is generated (or taken from the memo).
    pub fn build(&self) -> Result<Scene> {
        self.prepare(&crate::control::UNOBSERVED)
    }

    /// [`SceneFile::build`], a rock's generation watched and cancellable through `ctl`.
    pub fn prepare(&self, ctl: &crate::control::Control) -> Result<Scene> {
        self.settings().validate()?;
        Scene::prepare(self.spec()?, ctl)
    }

    /// Every check of [`SceneFile::build`], without generating a rock ([`Scene::check`]).
    pub fn check(&self) -> Result<()> {
        self.settings().validate()?;
        Scene::check(self.spec()?)
    }

    /// The work of generating this scene's rock ([`crate::rock::generate::work`], map-pixel
    /// labellings), 0 when it has none or it is generated already (in this process).
    pub fn pending_generation_work(&self) -> u64 {
        match self.generated_map() {
            Some((p, side, pixel_um)) if self.section.is_some() => {
                crate::rock::volume::work(&p, side, pixel_um, self.rock.as_ref().map_or(30.0, |r| r.thickness_um))
            }
            Some((p, side, pixel_um)) if !rock_generate::is_generated(&p, side, pixel_um) => rock_generate::work(&p, side, pixel_um),
            _ => 0,
        }
    }

    /// Pixels of a generated rock's map (side², about 4 bytes each while it is held), 0
    /// without one.
    pub fn generated_map_pixels(&self) -> u64 {
        self.generated_map().map_or(0, |(_, side, _)| side as u64 * side as u64)
    }

    /// A generated rock's parameters and map (side, pixel µm), as generation takes them.
    fn generated_map(&self) -> Option<(RockParams, u32, f64)> {
        let p = self.rock.as_ref().filter(|r| r.map.is_none())?.params();
        let (side, pixel_um) = rock_generate::map_geometry(&self.film, p.pixel_um, "rock").ok()?;
        Some((p, side, pixel_um))
    }
}

fn optics_of(m: &Microscope) -> Optics {
    match m.mode {
        Mode::Orthoscopic => Optics::Orthoscopic,
        Mode::Conoscopic => Optics::Conoscopic { model: m.optics, na: m.na, condenser_na: m.condenser_na },
    }
}

/// The value of the `[illuminant]` key, as written back in messages.
fn t_value(k: &IlluminantKey) -> Value {
    match k {
        IlluminantKey::Name(n) => Value::Str(n.clone()),
        IlluminantKey::LineNm(x) => Value::Float(*x),
        IlluminantKey::File(p) => Value::Str(p.clone()),
    }
}

/// The message of an error without its "invalid scene: " prefix.
fn strip_scene(e: Error) -> String {
    match e {
        Error::Scene(s) | Error::Illuminant(s) => s,
        other => other.to_string(),
    }
}
