//! The microscope scene as data (paper Fig. 1): source, polarizer, a stack of layers
//! (glass slide, balsam, specimen, balsam, cover glass…) on the stage, accessory plates
//! in the tube, analyzer, film. Any layer may be a crystal; the specimen is a function of
//! position and sits on the rotating stage.
//!
//! **The accessory slot.** Accessory plates (crystal layers with `on_stage = false`) sit
//! in the microscope tube above the objective, in air, where the light of every film
//! point crosses them at normal incidence (within the field angle, see `docs/optics.md`):
//! they are traced once per wavelength as air → plate → air at normal incidence, and
//! their lab Jones matrices multiply those of every ray leaving the objective. So in
//! conoscopy a plate adds its normal-incidence retardation uniformly across the figure
//! (the gypsum-plate sign test). Crystal layers with `on_stage = true` lie on the cover
//! glass and are traced with the specimen, in the converging cone.
//!
//! [`SceneSpec`] is the serialisable description (the Python front end writes it as JSON
//! after validating the user's TOML); [`Scene`] is the prepared form the integrators use,
//! with every material's indices tabulated on the wavelength grid.

pub mod accessory;

pub mod mineral;
pub mod section;
pub mod specimen;
pub mod trace;

pub use trace::grain_pixels::GrainColour;
pub use trace::SceneTracer;

use crate::camera::Optics;
use crate::control::Control;
use crate::crystal::Medium;
use crate::crystal::Tangential;
use crate::error::{Error, Result};
use crate::film::Film;
use crate::material::phases::attenuating_kappa;
use crate::material::Material;
use crate::polarization::Polars;
use crate::rock::generate::{self as rock_generate, RockParams};
use crate::rock::{Grain, GrainMap, Labels};
use crate::spectrum::{SampledSpectrum, WavelengthGrid};
use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use specimen::{frame_of_axis, AxisOrientation, LocalCrystal, Plate, Specimen, Wedge};
use trace::stack::{Child, Children, LayerMedium, Tracer, MAX_BIREFRINGENT_LAYERS, MAX_CHILDREN};

/// Specimen thickness (µm) at which normal-incidence traces are kept for reuse.
const NORMAL_REFERENCE_UM: f64 = 1.0;

/// Largest layer thickness accepted, µm (10 cm).
pub const MAX_THICKNESS_UM: f64 = 1e5;
/// Largest accessory-plate retardation of a scene file, nm.
pub const MAX_RETARDATION_NM: f64 = 1e6;
/// Wavelength (nm) at which a plate's `retardation_nm` is defined (the sensitive tint).
pub const RETARDATION_REFERENCE_NM: f64 = 550.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Shape {
    /// Plane-parallel plate.
    Plate { thickness_um: f64 },
    /// Wedge thickening towards +x (before stage rotation) from `edge_thickness_um` at
    /// the left edge of the field of view, with face angle `angle_deg`.
    Wedge { angle_deg: f64, edge_thickness_um: f64 },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum LayerSpec {
    Isotropic {
        #[serde(default)]
        name: String,
        material: String,
        thickness_um: f64,
    },
    /// A uniform crystal layer (e.g. an accessory plate). `on_stage` layers turn with the
    /// stage; accessory plates in the tube do not.
    Crystal {
        #[serde(default)]
        name: String,
        material: String,
        thickness_um: f64,
        axis: AxisOrientation,
        #[serde(default)]
        on_stage: bool,
    },
    /// The specimen (on the stage).
    Specimen {
        #[serde(default)]
        name: String,
        material: String,
        /// The optic axis (uniaxial crystals), unless `frame` is given.
        #[serde(default)]
        axis: AxisOrientation,
        /// The principal axes of the crystal's indicatrix (rows: the directions of the
        /// material's first, second and third principal index) in the specimen frame;
        /// `None`: from `axis` (a uniaxial crystal's optic axis third).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frame: Option<[[f64; 3]; 3]>,
        shape: Shape,
    },
    /// A rock (the specimen, on the stage): grains of one thickness, generated from
    /// parameters or given as a label raster and a grain table ([`crate::rock`]).
    Rock {
        #[serde(default)]
        name: String,
        thickness_um: f64,
        grains: RockGrains,
        /// Conoscopy: the point of the field (lab frame, µm from the field's centre, x
        /// right, y up) the conoscopic rays cross, so whose grain the figure shows (the
        /// stage turns the rock beneath it); `None`: the centre, the crosshair.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        conoscopic_point_um: Option<[f64; 2]>,
    },
    /// A rock whose grains are volumes, between polished surfaces ([`section`]).
    Section(section::SectionLayer),
}

/// Where a rock's grains come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "lowercase")]
pub enum RockGrains {
    /// Generated ([`crate::rock::generate`]); the raster is rebuilt from the parameters,
    /// covering the film's field at every stage angle.
    Generated(RockParams),
    /// A label raster and its grain table (every label an index into `table`).
    Map { labels: std::sync::Arc<Labels>, table: std::sync::Arc<Vec<Grain>> },
}

/// Serialisable scene. Angles in degrees, lengths in µm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    pub wavelengths: WavelengthGrid,
    /// Relative spectral power of the source on the grid, used to choose wavelengths when
    /// a ray carries one (importance sampling). `None`: uniform, as the paper's eq. (6).
    #[serde(default)]
    pub source: Option<Vec<f64>>,
    /// Polarizer transmission axis from +x; `None` = taken out.
    pub polarizer_deg: Option<f64>,
    /// Analyzer transmission axis from +x; `None` = taken out.
    pub analyzer_deg: Option<f64>,
    #[serde(default)]
    pub stage_deg: f64,
    pub optics: Optics,
    pub film: Film,
    /// From the source towards the film.
    pub layers: Vec<LayerSpec>,
    /// The scene's own minerals ([`mineral`]); layers name them like registry minerals,
    /// and they are looked up first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub minerals: Vec<mineral::MineralSpec>,
}

impl SceneSpec {
    pub fn from_json(text: &str) -> Result<SceneSpec> {
        serde_json::from_str(text).map_err(|e| Error::Scene(e.to_string()))
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a SceneSpec always serialises")
    }
}

/// Resolved layer.
#[derive(Debug)]
enum Layer {
    /// `frame`: the principal axes of a crystal (columns), `None` for an isotropic layer.
    Uniform {
        material: usize,
        frame: Option<Matrix3<f64>>,
        thickness_um: f64,
    },
    Specimen(Box<dyn Specimen>),
}

/// A scene prepared for rendering.
#[derive(Debug)]
pub struct Scene {
    pub spec: SceneSpec,
    pub wavelengths_nm: Vec<f64>,
    pub materials: Vec<Material>,
    /// `indices[material][wavelength]`: the principal indices ([`Material::principal_indices`]).
    pub(crate) indices: Vec<Vec<[f64; 3]>>,
    /// Per material: biaxial (its medium is built from all three indices and the frame).
    biaxial: Vec<bool>,
    /// `kappa[material][wavelength]`: extinction coefficients along the principal axes
    /// (all 0 for colourless materials).
    pub(crate) kappa: Vec<Vec<[f64; 3]>>,
    /// `gyration[material][wavelength]`: the gyration tensor's principal components (all
    /// 0 for optically inactive materials; see `material::rotatory`).
    gyration: Vec<Vec<[f64; 3]>>,
    layers: Vec<Layer>,
    /// A rock's per-grain spectra at normal incidence (one slot per grain of its table,
    /// filled on first use by whichever thread meets the grain: the values do not
    /// depend on which); empty for other specimens.
    grain_spectra: Vec<std::sync::OnceLock<Box<[f64]>>>,
    /// The rock's grains' Jones matrices with the stage at 0, shared by the scenes of a
    /// stage series (`grain_pixels`); `None` without a rock or with another crystal on
    /// the stage.
    grain_jones: Option<std::sync::Arc<trace::grain_pixels::GrainJones>>,
    /// Per wavelength sample, the children of the tube's plates at normal incidence (lab
    /// Jones matrices); empty when the tube holds none.
    tube_children: Vec<Children>,
    /// (sin, cos) of the stage rotation of the specimen (lab frame).
    stage_sin_cos: (f64, f64),
    /// Lab point (µm) the rays cross the specimen at, added to a ray's position:
    /// a rock's `conoscopic_point_um` in conoscopy, else (0, 0).
    specimen_offset_um: (f64, f64),
    /// Normalised probabilities of the wavelength samples for one-wavelength rays.
    pub wavelength_pdf: Vec<f64>,
    wavelength_cdf: Vec<f64>,
    polars: Polars,
}

/// Materials of a scene with their indices tabulated on the wavelength grid.
struct MaterialTable<'a> {
    /// The scene's custom minerals, looked up before the registry.
    custom: &'a [mineral::MineralSpec],
    materials: Vec<Material>,
    pub(crate) indices: Vec<Vec<[f64; 3]>>,
    /// Per material, its custom mineral (whose absorption bands the scene adds).
    own: Vec<Option<&'a mineral::MineralSpec>>,
}

impl<'a> MaterialTable<'a> {
    fn new(custom: &'a [mineral::MineralSpec]) -> Self {
        MaterialTable { custom, materials: Vec::new(), indices: Vec::new(), own: Vec::new() }
    }

    /// κ along the principal axes: the material's own and its custom bands.
    fn kappa(&self, id: usize, wavelength_nm: f64) -> [f64; 3] {
        let mut k = self.materials[id].principal_kappa(wavelength_nm);
        if let Some(m) = self.own[id] {
            m.add_kappa(&mut k, wavelength_nm);
        }
        k
    }

    fn id(&mut self, wavelengths_nm: &[f64], key: String, name: &str, need: Need) -> Result<usize> {
        let m = mineral::resolve(self.custom, name).map_err(|e| Error::Scene(format!("{key}: {e}")))?;
        match need {
            Need::Crystal if !m.is_birefringent() => return Err(Error::param(key, name, "must be a birefringent mineral")),
            Need::RockPhase if !m.is_rock_phase() => {
                return Err(Error::param(
                    key,
                    name,
                    "must be a mineral or a rock phase (`thinsection minerals --phases`), not a mounting medium",
                ))
            }
            Need::Medium if m.is_rock_phase() => {
                return Err(Error::param(key, name, "is a mineral or rock phase: a mounting layer must be a medium (air, balsam, glass)"))
            }
            _ => {}
        }
        if let Some(i) = self.materials.iter().position(|x| x.name() == m.name()) {
            return Ok(i);
        }
        let table = wavelengths_nm
            .iter()
            .map(|&wl| m.principal_indices(wl))
            .collect::<Result<Vec<_>>>()
            .map_err(|e| Error::Scene(format!("{key}: {e}; choose wavelengths inside {:?} nm", m.range_nm())))?;
        self.materials.push(m);
        self.indices.push(table);
        self.own.push(mineral::find(self.custom, name));
        Ok(self.materials.len() - 1)
    }
}

/// What a material of the table must be where it is used.
#[derive(Clone, Copy)]
enum Need {
    /// A mounting layer: an isotropic medium that is no rock phase.
    Medium,
    /// A crystal layer or a single-crystal specimen.
    Crystal,
    /// A rock's grain: a crystal or an isotropic rock phase.
    RockPhase,
}

fn finite(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::param(key, v, "must be a finite number"))
    }
}

fn thickness(key: &str, v: f64, allow_zero: bool) -> Result<f64> {
    let ok = v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) && v <= MAX_THICKNESS_UM;
    if ok {
        Ok(v)
    } else {
        let lower = if allow_zero { "≥ 0" } else { "> 0" };
        Err(Error::param(key, v, format!("a thickness must be {lower} and ≤ {MAX_THICKNESS_UM} µm")))
    }
}

impl Scene {
    /// The scene prepared for rendering; a generated rock is generated (or taken from the
    /// memo of [`rock_generate::shared`]).
    pub fn new(spec: SceneSpec) -> Result<Scene> {
        Scene::prepare(spec, &crate::control::UNOBSERVED)
    }

    /// [`Scene::new`], its rock's generation watched and cancellable through `ctl`.
    pub fn prepare(spec: SceneSpec, ctl: &Control) -> Result<Scene> {
        Scene::build(spec, Some(ctl))
    }

    /// Every check [`Scene::new`] makes, without generating a rock: a generated rock's
    /// parameters and map are checked ([`rock_generate::stand_in`]) and its grains stood
    /// in for by one grain of each mineral. For reading scene files, which never generate.
    pub fn check(spec: SceneSpec) -> Result<()> {
        Scene::build(spec, None).map(|_| ())
    }

    fn build(spec: SceneSpec, ctl: Option<&Control>) -> Result<Scene> {
        let grid = WavelengthGrid::new(spec.wavelengths.start_nm, spec.wavelengths.end_nm, spec.wavelengths.samples)?;
        let wavelengths_nm = grid.wavelengths();
        spec.film.validate()?;
        spec.optics.validate()?;
        for (key, v) in [("polarizer_deg", spec.polarizer_deg), ("analyzer_deg", spec.analyzer_deg)] {
            if let Some(v) = v {
                finite(key, v)?;
            }
        }
        finite("stage_deg", spec.stage_deg)?;

        mineral::check_all(&spec.minerals, "minerals").map_err(|e| Error::Scene(e.to_string()))?;
        let mut table = MaterialTable::new(&spec.minerals);

        let (layers, tube, specimen_offset_um) = prepare_layers(&spec, &wavelengths_nm, &mut table, ctl)?;

        // The source's relative power on the grid (SampledSpectrum checks length and values).
        let weights = match &spec.source {
            None => SampledSpectrum::constant(grid.clone()).values,
            Some(s) => SampledSpectrum::new(grid.clone(), s.clone()).map_err(|e| Error::Scene(format!("source: {e}")))?.values,
        };
        if weights.iter().sum::<f64>() <= 0.0 {
            return Err(Error::param("source", "values", "must not be all zero"));
        }
        let total: f64 = weights.iter().sum();
        let wavelength_pdf: Vec<f64> = weights.iter().map(|w| w / total).collect();
        let mut acc = 0.0;
        let wavelength_cdf = wavelength_pdf
            .iter()
            .map(|p| {
                acc += p;
                acc
            })
            .collect();

        let polars = Polars::new(spec.polarizer_deg.map(|d| unit(d.to_radians())), spec.analyzer_deg.map(|d| unit(d.to_radians())));
        let biaxial: Vec<bool> = table.materials.iter().map(|m| matches!(m, Material::Biaxial(_))).collect();
        let kappa: Vec<Vec<[f64; 3]>> =
            (0..table.materials.len()).map(|m| wavelengths_nm.iter().map(|&wl| table.kappa(m, wl)).collect()).collect();
        let gyration: Vec<Vec<[f64; 3]>> = table
            .materials
            .iter()
            .map(|m| wavelengths_nm.iter().map(|&wl| m.principal_gyration(wl)).collect::<Result<_>>())
            .collect::<Result<_>>()?;
        let tube_children = tube_children(&tube, &table.indices, &biaxial, &gyration, &wavelengths_nm)?;
        let MaterialTable { materials, indices, .. } = table;
        let grains = layers
            .iter()
            .find_map(|l| match l {
                Layer::Specimen(sp) => sp.grain_map().map(|g| g.grains().len()),
                _ => None,
            })
            .unwrap_or(0);
        // (not for a checked scene: its rock's grains are stand-ins, not to be remembered)
        let grain_jones = (ctl.is_some() && grains > 0 && trace::grain_pixels::stage_shares_grains(&layers))
            .then(|| trace::grain_pixels::shared_grain_jones(&spec, grains));
        let scene = Scene {
            grain_spectra: (0..grains).map(|_| std::sync::OnceLock::new()).collect(),
            grain_jones,
            tube_children,
            polars,
            stage_sin_cos: spec.stage_deg.to_radians().sin_cos(),
            specimen_offset_um,
            spec,
            wavelengths_nm,
            materials,
            indices,
            biaxial,
            kappa,
            gyration,
            layers,
            wavelength_pdf,
            wavelength_cdf,
        };
        section::check(&scene)?;
        Ok(scene)
    }

    pub fn film(&self) -> &Film {
        &self.spec.film
    }

    pub fn optics(&self) -> &Optics {
        &self.spec.optics
    }

    pub fn n_wavelengths(&self) -> usize {
        self.wavelengths_nm.len()
    }

    /// Wavelength sample for a uniform number `xi` ∈ [0, 1) (inverse CDF).
    pub fn sample_wavelength(&self, xi: f64) -> usize {
        self.wavelength_cdf.partition_point(|&c| c <= xi).min(self.wavelengths_nm.len() - 1)
    }

    /// The specimen's crystal seen at lab position (x, y), with the stage rotation
    /// applied (the specimen frame is the lab frame rotated by the stage angle).
    pub fn specimen_at(&self, x_um: f64, y_um: f64) -> Option<LocalCrystal> {
        let (s, c) = self.stage_sin_cos;
        let (x_um, y_um) = (x_um + self.specimen_offset_um.0, y_um + self.specimen_offset_um.1);
        self.layers.iter().find_map(|l| match l {
            Layer::Specimen(sp) => {
                let mut local = sp.at(c * x_um + s * y_um, -s * x_um + c * y_um);
                local.frame = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0) * local.frame;
                Some(local)
            }
            _ => None,
        })
    }

    /// The grain id under each rendered film pixel's centre (row 0 at the top, after the stage
    /// rotation), `u32::MAX` where there is no grain; `None` unless the specimen is a
    /// rock seen in orthoscopy.
    pub fn grain_ids(&self) -> Option<Vec<u32>> {
        let map = self.grain_map()?;
        let film = &self.spec.film;
        let (s, c) = self.stage_sin_cos;
        let w = film.rendered();
        let mut out = Vec::with_capacity(w.width as usize * w.height as usize);
        for row in w.y..w.y + w.height {
            for col in w.x..w.x + w.width {
                let (u, v) = film.film_point(col, row, 0.5, 0.5);
                let ray = self.spec.optics.ray(film, u, v)?;
                if ray.tangential.tau() != 0.0 {
                    return None;
                }
                out.push(map.grain_at(c * ray.x_um + s * ray.y_um, -s * ray.x_um + c * ray.y_um).unwrap_or(u32::MAX));
            }
        }
        Some(out)
    }

    /// The rock's grains, when the specimen is a rock.
    pub fn grain_map(&self) -> Option<&GrainMap> {
        self.layers.iter().find_map(|l| match l {
            Layer::Specimen(sp) => sp.grain_map(),
            _ => None,
        })
    }

    /// The media a ray meets at wavelength sample `wl`, with `local` the specimen's crystal
    /// where it crosses ([`Scene::specimen_at`]), written into `out` (no allocation once
    /// `out` has grown).
    pub fn media_at(&self, local: Option<LocalCrystal>, wl: usize, out: &mut Vec<LayerMedium>) {
        out.clear();
        for l in &self.layers {
            let (material, frame, d) = match l {
                Layer::Uniform { material, frame, thickness_um } => (*material, *frame, *thickness_um),
                Layer::Specimen(_) => {
                    let Some(local) = local else { continue };
                    if local.thickness_um.is_nan() || local.thickness_um <= 0.0 {
                        continue; // no crystal here: mounting medium only
                    }
                    // An isotropic rock phase (a rock's grain) has no principal frame.
                    let frame = self.materials[local.material].is_birefringent().then_some(local.frame);
                    (local.material, frame, local.thickness_um)
                }
            };
            let medium = medium_of(self.indices[material][wl], self.biaxial[material], frame);
            let k = self.kappa[material][wl];
            let absorption = match frame {
                Some(f) => principal_tensor(&k, &f),
                // An absorbing isotropic grain (opaque, coloured, dyed): K = κ I, κ bounded so
                // that amplitudes stay normal numbers (`material::phases::attenuating_kappa`).
                None if k[0] > 0.0 && matches!(l, Layer::Specimen(_)) => {
                    Some(Matrix3::identity() * attenuating_kappa(k[0], self.wavelengths_nm[wl], d))
                }
                None => None,
            };
            let gyration = frame.and_then(|f| principal_tensor(&self.gyration[material][wl], &f));
            out.push(LayerMedium {
                medium,
                thickness_um: d,
                // The tracer attenuates the modes of the layers it splits: an absorbing
                // isotropic layer is split too (its two modes, p and s, share one q).
                birefringent: frame.is_some() || absorption.is_some(),
                specimen: matches!(l, Layer::Specimen(_)),
                absorption,
                gyration,
            });
        }
    }

    /// Polarizer and analyzer as what they transmit.
    pub fn polarizers(&self) -> Polars {
        self.polars
    }
}

/// A scene's layers prepared (their materials added to `table`; a rock generated through
/// `ctl`, or only checked without it), the tube's plates (material, frame, thickness) and
/// the specimen's offset (conoscopy's point on a rock).
#[allow(clippy::type_complexity)]
fn prepare_layers(
    spec: &SceneSpec,
    wavelengths_nm: &[f64],
    table: &mut MaterialTable<'_>,
    ctl: Option<&Control>,
) -> Result<(Vec<Layer>, Vec<(usize, Matrix3<f64>, f64)>, (f64, f64))> {
    let half_width = 0.5 * spec.film.field_of_view_um;
    let mut specimen_offset_um = (0.0, 0.0);
    let mut layers = Vec::with_capacity(spec.layers.len());
    let mut tube = Vec::new();
    let mut birefringent = 0;
    let mut specimens = 0;
    for (i, l) in spec.layers.iter().enumerate() {
        let key = |field: &str| format!("layers[{i}].{field}");
        layers.push(match l {
            LayerSpec::Isotropic { material, thickness_um, .. } => {
                thickness(&key("thickness_um"), *thickness_um, false)?;
                let id = table.id(wavelengths_nm, key("material"), material, Need::Medium)?;
                if table.materials[id].is_birefringent() {
                    return Err(Error::param(key("material"), material, "is birefringent: use a crystal layer"));
                }
                Layer::Uniform { material: id, frame: None, thickness_um: *thickness_um }
            }
            LayerSpec::Crystal { material, thickness_um, axis, on_stage, .. } => {
                thickness(&key("thickness_um"), *thickness_um, false)?;
                axis.validate(&key("axis"))?;
                let id = table.id(wavelengths_nm, key("material"), material, Need::Crystal)?;
                birefringent += 1;
                if !*on_stage {
                    tube.push((id, frame_of_axis(axis.axis(0.0)), *thickness_um));
                    continue;
                }
                Layer::Uniform { material: id, frame: Some(frame_of_axis(axis.axis(spec.stage_deg))), thickness_um: *thickness_um }
            }
            LayerSpec::Specimen { material, axis, frame, shape, .. } => {
                axis.validate(&key("axis"))?;
                let id = table.id(wavelengths_nm, key("material"), material, Need::Crystal)?;
                birefringent += 1;
                specimens += 1;
                let frame = match frame {
                    Some(rows) => checked_frame(&key("frame"), rows)?,
                    None => frame_of_axis(axis.axis(0.0)),
                };
                match *shape {
                    Shape::Plate { thickness_um } => {
                        thickness(&key("shape.thickness_um"), thickness_um, false)?;
                        Layer::Specimen(Box::new(Plate { material: id, frame, thickness_um }))
                    }
                    Shape::Wedge { angle_deg, edge_thickness_um } => {
                        if !(angle_deg.is_finite() && angle_deg > 0.0 && angle_deg < 45.0) {
                            return Err(Error::param(key("shape.angle_deg"), angle_deg, "a wedge angle must be in (0, 45) degrees"));
                        }
                        thickness(&key("shape.edge_thickness_um"), edge_thickness_um, true)?;
                        Layer::Specimen(Box::new(Wedge {
                            material: id,
                            frame,
                            tan_angle: angle_deg.to_radians().tan(),
                            edge_thickness_um,
                            edge_x_um: -half_width,
                        }))
                    }
                }
            }
            LayerSpec::Rock { thickness_um, grains, conoscopic_point_um, .. } => {
                thickness(&key("thickness_um"), *thickness_um, false)?;
                if let Some(p) = conoscopic_point_um {
                    let k = key("conoscopic_point_um");
                    let (hx, hy) = (half_width, half_width * spec.film.height as f64 / spec.film.width as f64);
                    if !spec.optics.is_conoscopic() {
                        return Err(Error::param(k, format!("{p:?}"), "is used only in conoscopy"));
                    }
                    if !(p[0].abs() <= hx && p[1].abs() <= hy) {
                        return Err(Error::param(k, format!("{p:?}"), format!("must lie in the field of view: |x| ≤ {hx}, |y| ≤ {hy} µm")));
                    }
                    specimen_offset_um = (p[0], p[1]);
                }
                birefringent += 1;
                specimens += 1;
                let (labels, table_of_grains) = match grains {
                    RockGrains::Generated(p) => {
                        let (side, pixel_um) = rock_generate::map_geometry(&spec.film, p.pixel_um, &key("grains"))?;
                        match ctl {
                            Some(ctl) => rock_generate::shared(p, side, pixel_um, &key("grains"), ctl)?,
                            None => rock_generate::stand_in(p, side, pixel_um, &key("grains"))?,
                        }
                    }
                    RockGrains::Map { labels, table } => (labels.clone(), table.clone()),
                };
                let map = GrainMap::new(labels, table_of_grains, *thickness_um, &key("grains"), |name| {
                    let id = table.id(wavelengths_nm, key("grains.mineral"), name, Need::RockPhase)?;
                    let optic = match &table.materials[id] {
                        Material::Biaxial(b) => b.optic_frame(),
                        _ => Matrix3::identity(),
                    };
                    Ok((id, optic))
                })?;
                Layer::Specimen(Box::new(map))
            }
            LayerSpec::Section(s) => {
                thickness(&key("thickness_um"), s.thickness_um, false)?;
                birefringent += 1;
                specimens += 1;
                // (crystals and the isotropic rock phases: garnet, glass, opaques, pores)
                let sec = section::prepare(s, &key("section"), &spec.film, ctl, |name| {
                    let id = table.id(wavelengths_nm, key("grains.mineral"), name, Need::RockPhase)?;
                    let optic = match &table.materials[id] {
                        Material::Biaxial(b) => b.optic_frame(),
                        _ => Matrix3::identity(),
                    };
                    Ok((id, optic))
                })?;
                if let Some(p) = s.conoscopic_point_um {
                    if !spec.optics.is_conoscopic() {
                        return Err(Error::param(key("conoscopic_point_um"), format!("{p:?}"), "is used only in conoscopy"));
                    }
                    specimen_offset_um = (p[0], p[1]);
                }
                Layer::Specimen(Box::new(sec))
            }
        });
    }
    if birefringent > MAX_BIREFRINGENT_LAYERS {
        return Err(Error::param("layers", birefringent, format!("at most {MAX_BIREFRINGENT_LAYERS} birefringent layers")));
    }
    if specimens > 1 {
        return Err(Error::param("layers", specimens, "at most one specimen layer"));
    }
    Ok((layers, tube, specimen_offset_um))
}

/// F diag(p) Fᵀ: a tensor of principal components `p` along the columns of `frame`;
/// `None` when every component is 0.
fn principal_tensor(p: &[f64; 3], frame: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    p.iter().any(|&x| x != 0.0).then(|| frame * Matrix3::from_diagonal(&Vector3::new(p[0], p[1], p[2])) * frame.transpose())
}

/// The children of the tube's plates at every wavelength: air → plate → air for each, at
/// normal incidence. With the plane of incidence along x, the (p, s) basis is the lab's.
/// The medium of principal indices `n` along the columns of `frame` (`None`: isotropic,
/// n[0]); uniaxial unless `biaxial` (then the optic axis is the frame's third column).
fn medium_of(n: [f64; 3], biaxial: bool, frame: Option<Matrix3<f64>>) -> Medium {
    match frame {
        None => Medium::Isotropic { n: n[0] },
        Some(f) if biaxial => {
            let d = Matrix3::from_diagonal(&Vector3::new(n[0] * n[0], n[1] * n[1], n[2] * n[2]));
            Medium::Biaxial { eps: f * d * f.transpose() }
        }
        Some(f) => Medium::Uniaxial { n_o: n[0], n_e: n[2], axis: f.column(2).into_owned() },
    }
}

/// A frame given as rows (the principal directions) checked to be a rotation; returned
/// with the directions as columns.
fn checked_frame(key: &str, rows: &[[f64; 3]; 3]) -> Result<Matrix3<f64>> {
    let m = Matrix3::from_fn(|i, j| rows[j][i]);
    let orthonormal = m.iter().all(|v| v.is_finite()) && (m.transpose() * m - Matrix3::identity()).norm() < 1e-9;
    if !orthonormal {
        return Err(Error::param(key, format!("{rows:?}"), "must be three orthonormal directions"));
    }
    Ok(m)
}

fn tube_children(
    tube: &[(usize, Matrix3<f64>, f64)],
    indices: &[Vec<[f64; 3]>],
    biaxial: &[bool],
    gyration: &[Vec<[f64; 3]>],
    wavelengths_nm: &[f64],
) -> Result<Vec<Children>> {
    if tube.is_empty() {
        return Ok(Vec::new());
    }
    let mut tracer = Tracer::new(2 * tube.len());
    let air = LayerMedium::AIR;
    wavelengths_nm
        .iter()
        .enumerate()
        .map(|(wl, &nm)| {
            tracer.media.clear();
            for (i, &(material, frame, d)) in tube.iter().enumerate() {
                if i > 0 {
                    tracer.media.push(air);
                }
                let medium = medium_of(indices[material][wl], biaxial[material], Some(frame));
                let gyration = principal_tensor(&gyration[material][wl], &frame);
                tracer.media.push(LayerMedium { medium, thickness_um: d, birefringent: true, specimen: false, absorption: None, gyration });
            }
            tracer.trace(&Tangential::NORMAL, nm)?;
            Ok(tracer.children)
        })
        .collect()
}

impl Scene {
    /// Passes the children of a ray leaving the objective (lab Jones matrices) through the
    /// tube's plates at wavelength sample `wl`: every child splits into one per tube child,
    /// J = J_tube · J, phases add. Nothing changes when the tube is empty.
    fn through_tube(&self, wl: usize, children: &mut Children) -> Result<()> {
        let Some(tube) = self.tube_children.get(wl) else { return Ok(()) };
        if children.len * tube.len > MAX_CHILDREN {
            return Err(Error::Scene(format!("more than {MAX_BIREFRINGENT_LAYERS} birefringent layers")));
        }
        let stage = *children;
        children.len = 0;
        children.reference_phase = stage.reference_phase + tube.reference_phase;
        for c in stage.as_slice() {
            for t in tube.as_slice() {
                children.push(Child { jones: t.jones * c.jones, phase: c.phase + t.phase, ..*c });
            }
        }
        Ok(())
    }
}

fn unit(a: f64) -> Vector2<f64> {
    Vector2::new(a.cos(), a.sin())
}
