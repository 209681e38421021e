//! Image formation of a section's top leaves: the coherent groups of one ray's children,
//! where each lands on the film (orthoscopy: the focal plane; conoscopy: a direction), and
//! its intensity through the plane layers above, the tube and the polars.

use super::{Landing, SectionRay, SectionTracer};
use crate::crystal::C;
use crate::error::Result;
use crate::rock::volume::V3;
use crate::scene::Scene;
use nalgebra::Matrix2;

/// A coherent group of top leaves: its first member's tangential wave vector, whether it
/// is coherent (unreflected), its members (leaf, lab Jones matrix).
type Group = ([f64; 2], bool, Vec<(usize, Matrix2<C>)>);

/// p̂ and ŝ of a wave vector's plane of incidence on z (ŝ = ẑ × ρ̂, p̂ = ŝ × k̂; at
/// normal incidence ρ̂ = x̂).
pub fn ps_basis(k: &V3) -> (V3, V3) {
    let az = if k.x == 0.0 && k.y == 0.0 { 0.0 } else { k.y.atan2(k.x) };
    let s_hat = V3::new(-az.sin(), az.cos(), 0.0);
    (s_hat.cross(&k.normalize()), s_hat)
}

impl Scene {
    /// The light of the last traced ray's top leaves as it reaches the film, at
    /// wavelength sample `wl`: (where, intensity) pairs, intensities relative to the unit
    /// unpolarized source through the polars and the tube's plates.
    ///
    /// Unreflected children add coherently with those whose tangential wave vector lies
    /// within λ/(8p) of theirs (p the pixel, or the field stop in conoscopy: their
    /// relative phase changes by less than π/4 across it), and such a group lands at the
    /// power-weighted mean of its children's landing points (orthoscopy) or directions
    /// (conoscopy). A child that left parallel to the ray's own direction (within 1e-9 in
    /// the tangential wave vector, as a plate's faces give) lands at the ray's own film
    /// point, the undisturbed line's: a plane wave's children overlap wherever they left,
    /// which is what makes a plate, and the prism mosaic, uniform. A group landing within
    /// a thousandth of a pixel of its own point lands there. Reflected children each add
    /// as an intensity (the fringes of multiple reflections averaged: docs/optics.md's
    /// incoherent sum). Children outside the objective's aperture, or trapped in the plane
    /// layers above by total reflection, are lost.
    pub fn image_leaves(&self, ray: &SectionRay, wl: usize, st: &SectionTracer, out: &mut Vec<(Landing, f64)>) -> Result<()> {
        out.clear();
        let Some(sec) = self.section() else { return Ok(()) };
        let imaging = &sec.imaging;
        let conoscopic = self.spec.optics.is_conoscopic();
        let na = match self.spec.optics {
            crate::camera::Optics::Conoscopic { na, .. } => na,
            crate::camera::Optics::Orthoscopic => imaging.objective_na,
        };
        let (_, above) = self.section_stack();
        let (s_st, c_st) = self.stage_sin_cos;
        let stage = s_st.atan2(c_st);
        let az_in = ray.azimuth - stage;
        let kt_in = [ray.sin_theta * az_in.cos(), ray.sin_theta * az_in.sin()];
        let lambda_um = self.wavelengths_nm[wl] * 1e-3;
        let k0 = 2.0 * std::f64::consts::PI / lambda_um;
        let pixel = self.spec.film.pixel_um();
        let width = if conoscopic { imaging.field_stop_um.max(1.0) } else { pixel };
        let tol = lambda_um / (8.0 * width);
        let near = |a: [f64; 2], b: [f64; 2], t: f64| (a[0] - b[0]).hypot(a[1] - b[1]) <= t;
        let (x, y) = (ray.x_um + self.specimen_offset_um.0, ray.y_um + self.specimen_offset_um.1);
        let origin = V3::new(c_st * x + s_st * y, -s_st * x + c_st * y, ray.z_um);
        // Groups: (first member's tangential k, coherent, members (leaf, lab Jones)).
        let mut groups: Vec<Group> = Vec::new();
        for (i, leaf) in st.leaves.top.iter().enumerate() {
            let kt = [leaf.k[0], leaf.k[1]];
            let tau = kt[0].hypot(kt[1]);
            if tau > na {
                continue;
            }
            let Some((tp, ts)) = self.plane_transmission(&above, wl, tau)? else { continue };
            let az_s = if kt[0] == 0.0 && kt[1] == 0.0 { 0.0 } else { kt[1].atan2(kt[0]) };
            let (c, s) = ((az_s + stage).cos(), (az_s + stage).sin());
            let rotation = Matrix2::new(C::from(c), C::from(-s), C::from(s), C::from(c));
            let fresnel = Matrix2::new(C::from(tp), C::from(0.0), C::from(0.0), C::from(ts));
            let jones = rotation * fresnel * leaf.ps;
            let coherent = leaf.reflections == 0;
            match groups.iter_mut().find(|g| coherent && g.1 && near(g.0, kt, tol)) {
                Some(g) => g.2.push((i, jones)),
                None => groups.push((kt, coherent, vec![(i, jones)])),
            }
        }
        for (_, _, members) in &groups {
            let power = |i: usize| 0.5 * st.leaves.top[i].ps.iter().map(|z| z.norm_sqr()).sum::<f64>();
            let parallel = |i: usize| near([st.leaves.top[i].k[0], st.leaves.top[i].k[1]], kt_in, 1e-9);
            // The point the group's phases are referred to, and where it lands.
            let (point, landing) = if members.iter().all(|&(i, _)| parallel(i)) {
                (origin, Landing::Own)
            } else if conoscopic {
                let (mut kx, mut ky, mut wsum) = (0.0, 0.0, 0.0);
                for &(i, _) in members {
                    let (l, w) = (&st.leaves.top[i], power(i));
                    kx += l.k[0] * w;
                    ky += l.k[1] * w;
                    wsum += w;
                }
                if wsum <= 0.0 {
                    continue;
                }
                let (kx, ky) = (kx / wsum, ky / wsum);
                let tau = kx.hypot(ky);
                let l = &st.leaves.top[members[0].0];
                if near([kx, ky], kt_in, 1e-9) {
                    (V3::from(l.at), Landing::Own)
                } else {
                    let az = if tau == 0.0 { 0.0 } else { ky.atan2(kx) };
                    (V3::from(l.at), Landing::Direction(tau, az + stage))
                }
            } else {
                let (mut sum, mut wsum) = (V3::zeros(), 0.0);
                for &(i, _) in members {
                    let (l, w) = (&st.leaves.top[i], power(i));
                    let at = if parallel(i) { Some([origin.x, origin.y]) } else { imaging.landing(l.at, l.k) };
                    if let Some(p) = at {
                        sum += V3::new(p[0], p[1], imaging.focus_um) * w;
                        wsum += w;
                    }
                }
                if wsum <= 0.0 {
                    continue;
                }
                let p = sum / wsum;
                if (p.x - origin.x).hypot(p.y - origin.y) <= 1e-3 * pixel {
                    (origin, Landing::Own)
                } else {
                    // Specimen frame → lab.
                    let lab = [c_st * p.x - s_st * p.y - self.specimen_offset_um.0, s_st * p.x + c_st * p.y - self.specimen_offset_um.1];
                    (p, Landing::Point(lab))
                }
            };
            let mut j = Matrix2::<C>::zeros();
            for (i, jones) in members {
                let l = &st.leaves.top[*i];
                let k = V3::from(l.k);
                // Parallel children are referred to their own point along their plane wave.
                let phase = l.phase + k0 * k.dot(&(point - V3::from(l.at)));
                j += jones * crate::phase::phasor(phase);
            }
            let mut ch = crate::scene::trace::stack::Children::default();
            ch.push(crate::scene::trace::stack::Child {
                jones: j,
                phase: 0.0,
                offset_um: nalgebra::Vector2::zeros(),
                specimen_rate: 0.0,
                specimen_slope: nalgebra::Vector2::zeros(),
                specimen_decay: 0.0,
            });
            self.through_tube(wl, &mut ch)?;
            out.push((landing, self.polars.intensity(&ch.total_jones())));
        }
        Ok(())
    }
}
