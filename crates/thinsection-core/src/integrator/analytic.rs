//! Deterministic reference: the plane-wave transmittance of the stack, Fresnel
//! included, at fixed points of each pixel and every wavelength. With `supersample` N it
//! averages an N × N midpoint grid over the pixel's footprint (points outside the
//! conoscopic aperture count as 0), which is the pixel average the Monte Carlo
//! estimators converge to. Renders in passes over blocks of lit pixels.

use super::{Settings, Stats};
use crate::error::Result;
use crate::image::SpectralImage;
use crate::scene::Scene;
use rayon::prelude::*;

#[derive(Debug)]
pub struct Analytic {
    n: u32,
    /// Pixels that can receive light, and how many of them are done.
    lit: Vec<u32>,
    done: usize,
    wavelengths: usize,
    /// Spectra of the lit pixels, in `lit` order.
    data: Vec<f64>,
}

impl Analytic {
    pub fn new(scene: &Scene, settings: &Settings) -> Self {
        let (film, optics) = (*scene.film(), *scene.optics());
        let lit = optics.lit_pixels(&film);
        let l = scene.n_wavelengths();
        Analytic { n: settings.supersample, data: vec![0.0; lit.len() * l], lit, done: 0, wavelengths: l }
    }

    fn points_per_pixel(&self) -> u64 {
        (self.n * self.n) as u64
    }

    pub fn run_pass(&mut self, scene: &Scene, max_rays: u64) -> Result<u64> {
        if self.done >= self.lit.len() {
            return Ok(0);
        }
        let block = (max_rays / self.points_per_pixel()).clamp(1, (self.lit.len() - self.done) as u64) as usize;
        let (film, optics) = (*scene.film(), *scene.optics());
        let (n, l) = (self.n, self.wavelengths);
        let lit = &self.lit[self.done..self.done + block];
        let w = 1.0 / (n * n) as f64;
        self.data[self.done * l..(self.done + block) * l].par_chunks_mut(l).zip(lit).try_for_each_init(
            || (scene.tracer(), Vec::with_capacity((n * n) as usize)),
            |(tracer, rays), (out, &p)| -> Result<()> {
                let (col, row) = (p % film.width, p / film.width);
                rays.clear();
                for a in 0..n {
                    for b in 0..n {
                        let (u, v) = film.film_point(col, row, (a as f64 + 0.5) / n as f64, (b as f64 + 0.5) / n as f64);
                        rays.extend(optics.ray(&film, u, v));
                    }
                }
                // A rock at normal incidence: each grain under the pixel added once.
                scene.add_pixel_spectra(rays, tracer, w, out)
            },
        )?;
        self.done += block;
        Ok(block as u64 * self.points_per_pixel())
    }

    /// The pixels done so far (the others are 0).
    pub fn image(&self, scene: &Scene) -> SpectralImage {
        let film = scene.film();
        let l = self.wavelengths;
        let w = film.rendered();
        let mut img = SpectralImage::new(w.width as usize, w.height as usize, scene.wavelengths_nm.clone());
        for (i, &p) in self.lit[..self.done].iter().enumerate() {
            let k = film.image_index(p);
            img.data[k * l..(k + 1) * l].copy_from_slice(&self.data[i * l..(i + 1) * l]);
        }
        img
    }

    /// [`Analytic::image`] as f32, written directly (see [`super::Renderer::image_f32`]).
    pub fn image_f32(&self, scene: &Scene) -> Vec<f32> {
        let film = scene.film();
        let l = self.wavelengths;
        let w = film.rendered();
        let n = w.width as usize * w.height as usize;
        let every_pixel = self.done == n && self.lit.iter().enumerate().all(|(i, &p)| i == film.image_index(p));
        if every_pixel {
            // Orthoscopy, complete: the pixel spectra are the image, in order.
            return self.data.par_iter().map(|&x| x as f32).collect();
        }
        let mut img = vec![0f32; n * l];
        for (i, &p) in self.lit[..self.done].iter().enumerate() {
            let k = film.image_index(p);
            for (d, &s) in img[k * l..(k + 1) * l].iter_mut().zip(&self.data[i * l..(i + 1) * l]) {
                *d = s as f32;
            }
        }
        img
    }

    /// Counts quadrature points as rays.
    pub fn stats(&self) -> Stats {
        let done = self.done as u64 * self.points_per_pixel();
        Stats {
            rays_done: done,
            rays_total: self.lit.len() as u64 * self.points_per_pixel(),
            wavelength_samples: done * self.wavelengths as u64,
            map_entries: 0,
            memory_bytes: (self.data.capacity() * std::mem::size_of::<f64>()) as u64,
        }
    }
}
