//! thinsection-core: the physics and rendering of a virtual polarizing microscope.
//!
//! One module per physical concept, in the order light meets them:
//! [`spectrum`] (wavelength grids), [`material`] (dispersion and the mineral registry),
//! [`crystal`] (eigenmodes of anisotropic media), [`interface`] (Fresnel coefficients),
//! [`polarization`] (the polarizer and analyzer, and the intensity they pass), [`rock`]
//! (specimens of many grains: grain maps, their generator and twins), [`scene`] (the
//! microscope's layer stack and specimen), [`camera`] (orthoscopic and conoscopic optics),
//! [`integrator`] (analytic, coherent and interference-map estimators), [`film`] (its
//! pixels) and [`image`] (the spectral images it records); [`illuminant`] is the lamp;
//! [`input`] checks the files users bring before they are read.
//! [`format`] reads scene files (TOML) into scenes: every key, default and limit
//! of the format is defined there once.
//!
//! Units: lengths in µm, wavelengths in nm, angles in radians (degrees only at the
//! user-facing boundary), wave vectors in units of k0 = 2π/λ.

pub mod camera;
pub mod closed_form;
pub mod control;
pub mod crystal;
pub mod error;
pub mod film;
pub mod format;
pub mod illuminant;
pub mod image;
pub mod imaging;
pub mod input;
pub mod integrator;
pub mod interface;
pub mod material;
pub mod phase;
pub mod polarization;
pub mod quote;
pub mod rock;
pub mod sampler;
pub mod scene;
pub mod spectrum;

pub use error::{Error, Result};
