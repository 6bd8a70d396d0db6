//! Light sampling: punctual lights exactly (`KHR_lights_punctual`), emissive
//! triangles by power with area-uniform points converted to solid angle.
//!
//! Units (the scene-loading issue): point/spot `intensity` is radiant intensity
//! (W/sr), directional is irradiance (W/m²), emission is radiance.

// `!(x > 0.0)` is meant wherever it appears here: unlike `x <= 0.0`, it also
// rejects a NaN density or distance.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use bvh_scene::{AreaLight, Light, Scene};
use glam::{Vec2, Vec3, Vec3A};

use brdf::Distribution1D;
use brdf::warp::sample_uniform_triangle;

/// A punctual light as seen from a shading point: the direction to it, the
/// distance (`None` for directional), and the intensity term before the
/// distance falloff — `I·spot(·)·window(d)` for point and spot (W/sr),
/// irradiance for directional.
#[derive(Clone, Copy, Debug)]
pub struct PunctualSample {
    pub wi: Vec3,
    pub distance: Option<f32>,
    pub intensity: Vec3,
}

/// `KHR_lights_punctual` range window: `clamp(1 − (d/range)⁴, 0, 1)` (the
/// extension's recommended smooth cut-off; the `1/d²` is applied separately).
pub fn range_window(d: f32, range: Option<f32>) -> f32 {
    match range {
        Some(r) if r > 0.0 => (1.0 - (d / r).powi(4)).clamp(0.0, 1.0),
        _ => 1.0,
    }
}

/// `KHR_lights_punctual` spot attenuation: with `cd = ⟨spot direction, −wi⟩`,
/// `scale = 1/max(0.001, cos inner − cos outer)`, `offset = −cos outer · scale`,
/// the factor is `clamp(cd·scale + offset, 0, 1)²`. The 0.001 is the extension's
/// own guard against a zero-width transition (inner == outer).
pub fn spot_factor(spot_dir: Vec3, wi: Vec3, inner: f32, outer: f32) -> f32 {
    let cd = spot_dir.dot(-wi);
    let scale = 1.0 / (inner.cos() - outer.cos()).max(0.001);
    let offset = -outer.cos() * scale;
    let a = (cd * scale + offset).clamp(0.0, 1.0);
    a * a
}

/// The light's contribution geometry at `p`; `None` when it cannot reach `p`
/// (outside the range or the cone, or at the light's own position).
pub fn punctual_at(light: &Light, p: Vec3) -> Option<PunctualSample> {
    match *light {
        Light::Point {
            position,
            intensity,
            range,
        } => {
            let v = position - p;
            let d = v.length();
            let wi = v.try_normalize()?;
            let w = range_window(d, range);
            (w > 0.0).then_some(PunctualSample {
                wi,
                distance: Some(d),
                intensity: intensity * w,
            })
        }
        Light::Spot {
            position,
            direction,
            intensity,
            inner_cone_angle,
            outer_cone_angle,
            range,
        } => {
            let v = position - p;
            let d = v.length();
            let wi = v.try_normalize()?;
            let f = spot_factor(direction, wi, inner_cone_angle, outer_cone_angle)
                * range_window(d, range);
            (f > 0.0).then_some(PunctualSample {
                wi,
                distance: Some(d),
                intensity: intensity * f,
            })
        }
        Light::Directional {
            direction,
            irradiance,
        } => Some(PunctualSample {
            wi: (-direction).try_normalize()?,
            distance: None,
            intensity: irradiance,
        }),
    }
}

/// A point sampled on an emissive triangle (vectors in `Vec3A` lanes, as the
/// path tracer uses them).
#[derive(Clone, Copy, Debug)]
pub struct AreaSample {
    /// Index into [`LightSet::area`].
    pub light: usize,
    pub point: Vec3A,
    /// Unit geometric normal of the emitter.
    pub normal: Vec3A,
    pub wi: Vec3A,
    pub distance: f32,
    /// Emitted radiance towards the shading point (zero from the back face of a
    /// one-sided emitter).
    pub radiance: Vec3A,
    /// Per solid angle at the shading point.
    pub pdf: f32,
    /// [`LightSet::is_textured`] of `light`, read with the emitter's other
    /// fields (the shadow ray's test then needs no second lookup: −15.2
    /// instructions a sample, callgrind, Cornell box `path`, 128², 16 spp).
    pub textured: bool,
}

/// A point [`LightSet::sample_area_point`] picked on an emissive triangle,
/// before any shading point is known.
#[derive(Clone, Copy, Debug)]
pub struct AreaPoint {
    /// Index into [`LightSet::area`].
    pub light: usize,
    pub point: Vec3A,
}

/// All lights of a scene, with the power distribution over emissive triangles.
#[derive(Clone, Debug)]
pub struct LightSet {
    pub punctual: Vec<Light>,
    pub area: Vec<AreaLight>,
    /// Per area light, what sampling and its pdf read, packed together.
    emitters: Vec<Emitter>,
    area_distribution: Distribution1D,
    /// Per scene triangle: index into `area`, or `u32::MAX` when not emissive.
    area_of_primitive: Vec<u32>,
}

/// One emissive triangle as [`LightSet::sample_area`] and [`LightSet::area_pdf`]
/// read it (two cache lines instead of five arrays), in `Vec3A` lanes.
#[derive(Clone, Copy, Debug)]
struct Emitter {
    /// Vertex 0 and the edges to vertices 1 and 2.
    v0: Vec3A,
    e1: Vec3A,
    e2: Vec3A,
    /// Unit geometric normal.
    normal: Vec3A,
    radiance: Vec3A,
    /// `pmf / area`: the density per unit area of a point on this triangle.
    pdf_area: f32,
    double_sided: bool,
    /// Its material has an emissive texture, so its radiance varies over the
    /// triangle and must be read at the point a ray reaches.
    textured: bool,
}

/// Marks a triangle that is not an area light.
const NOT_EMISSIVE: u32 = u32::MAX;

impl LightSet {
    /// `drop_default_light`: leave out `bvh_scene`'s default light (added to scenes
    /// without lights) — used when an environment lights the scene instead.
    pub fn new(scene: &Scene, drop_default_light: bool) -> LightSet {
        let area: Vec<AreaLight> = scene
            .area_lights
            .iter()
            .copied()
            .filter(|a| a.area > 0.0 && a.radiance.max_element() > 0.0)
            .collect();
        let mut area_of_primitive = vec![
            NOT_EMISSIVE;
            if area.is_empty() {
                0
            } else {
                scene.triangle_count()
            }
        ];
        for (i, a) in area.iter().enumerate() {
            if let Some(slot) = area_of_primitive.get_mut(a.primitive as usize) {
                *slot = i as u32;
            }
        }
        // Pick triangles by emitted power (sum over RGB): pbrt-v4's PowerLightSampler.
        let power: Vec<f32> = area.iter().map(|a| a.power.element_sum()).collect();
        let area_distribution = Distribution1D::new(&power);
        let emitters = area
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let [v0, v1, v2] = scene.triangle(a.primitive);
                Emitter {
                    v0: v0.into(),
                    e1: (v1 - v0).into(),
                    e2: (v2 - v0).into(),
                    normal: scene.triangle_normal(a.primitive).into(),
                    radiance: a.radiance.into(),
                    pdf_area: area_distribution.pmf(i) / a.area,
                    double_sided: a.double_sided,
                    textured: scene
                        .materials
                        .get(scene.triangle_material(a.primitive) as usize)
                        .is_some_and(|m| m.emissive_texture.is_some()),
                }
            })
            .collect();
        LightSet {
            emitters,
            area_distribution,
            area_of_primitive,
            punctual: if drop_default_light && scene.lights == [bvh_scene::default_light()] {
                Vec::new()
            } else {
                scene.lights.clone()
            },
            area,
        }
    }

    pub fn has_area(&self) -> bool {
        !self.area.is_empty()
    }

    /// `true` when area light `light`'s emission is textured: [`AreaSample::radiance`]
    /// is then only the factor × strength (with the face test), and the
    /// emitted radiance must be read at the point with `Scene::emission`.
    pub fn is_textured(&self, light: usize) -> bool {
        self.emitters.get(light).is_some_and(|e| e.textured)
    }

    /// Index into [`Self::area`] of the emissive triangle `primitive`, if it is one.
    pub fn area_index(&self, primitive: u32) -> Option<usize> {
        match self.area_of_primitive.get(primitive as usize) {
            Some(&i) if i != NOT_EMISSIVE => Some(i as usize),
            _ => None,
        }
    }

    /// Samples a point on an emissive triangle for shading point `p` from one
    /// 2D number: `u.x` picks the triangle by power (`pmf`) and, rescaled to
    /// `[0, 1)` within the triangle's cdf interval (pbrt-v4 §A.1 "sample
    /// reuse": given the pick it is uniform and independent of it), gives with
    /// `u.y` a point uniform on its area (`1/A`; a stratified `u` stays
    /// stratified over all emitters at once). Heitz's low-distortion map was
    /// measured 1.5 % slower here than the square-root map (its `u₀ < u₁`
    /// branch is unpredictable), so the latter is used. The density
    /// is converted to solid angle by `d² / |cos θ_l|` (pbrt-v4 §12.3.2, eq. 12.7).
    ///
    /// The point does not depend on `p`: this is [`Self::sample_area_point`]
    /// followed by [`Self::area_sample_toward`], which a caller may run apart
    /// (the point while the ray to `p` is still being traced).
    #[inline]
    pub fn sample_area(&self, p: Vec3A, u: Vec2) -> Option<AreaSample> {
        self.area_sample_toward(&self.sample_area_point(u)?, p)
    }

    /// The emitter point [`Self::sample_area`] picks with the number `u`,
    /// whatever the shading point (`None` without emissive triangles).
    /// In `Vec3A` lanes: each lane computes what the `Vec3` formulas compute.
    #[inline]
    pub fn sample_area_point(&self, u: Vec2) -> Option<AreaPoint> {
        if self.emitters.is_empty() {
            return None;
        }
        let (i, ux) = self.area_distribution.sample_index(u.x);
        let e = self.emitters.get(i)?;
        if !(e.pdf_area > 0.0) {
            return None;
        }
        let bary = sample_uniform_triangle(Vec2::new(ux, u.y));
        Some(AreaPoint {
            light: i,
            point: e.v0 + e.e1 * bary.y + e.e2 * bary.z,
        })
    }

    /// [`Self::sample_area`]'s sample of the emitter point `a` seen from `p`:
    /// direction, distance, radiance towards `p` and the solid-angle density.
    #[inline]
    pub fn area_sample_toward(&self, a: &AreaPoint, p: Vec3A) -> Option<AreaSample> {
        let e = self.emitters.get(a.light)?;
        let q = a.point;
        let v = q - p;
        let d2 = v.length_squared();
        if !(d2 > 0.0) {
            return None;
        }
        let d = d2.sqrt();
        let wi = v / d;
        let cos_l = -e.normal.dot(wi);
        let abs_cos = cos_l.abs();
        if !(abs_cos > 0.0) {
            return None;
        }
        let radiance = if cos_l > 0.0 || e.double_sided {
            e.radiance
        } else {
            Vec3A::ZERO
        };
        let pdf = e.pdf_area * d2 / abs_cos;
        pdf.is_finite().then_some(AreaSample {
            light: a.light,
            point: q,
            normal: e.normal,
            wi,
            distance: d,
            radiance,
            pdf,
            textured: e.textured,
        })
    }

    /// Solid-angle density with which [`Self::sample_area`] picks the point `q` on
    /// area light `light` (normal `n`) seen from `p`.
    pub fn area_pdf(&self, light: usize, p: Vec3, q: Vec3) -> f32 {
        let Some(e) = self.emitters.get(light) else {
            return 0.0;
        };
        let v = Vec3A::from(q - p);
        let d2 = v.length_squared();
        if !(d2 > 0.0) {
            return 0.0;
        }
        let abs_cos = e.normal.dot(v).abs() / d2.sqrt();
        if !(abs_cos > 0.0) {
            return 0.0;
        }
        e.pdf_area * d2 / abs_cos
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_falloff_follows_the_extension() {
        let dir = Vec3::NEG_Y;
        // On the axis: full; outside the outer cone: zero; between: smooth.
        assert_eq!(spot_factor(dir, Vec3::Y, 0.2, 0.4), 1.0);
        let wi_out = Vec3::new(0.5f32.sin(), 0.5f32.cos(), 0.0);
        assert_eq!(spot_factor(dir, wi_out, 0.2, 0.4), 0.0);
        let wi_mid = Vec3::new(0.3f32.sin(), 0.3f32.cos(), 0.0);
        let expect = ((0.3f32.cos() - 0.4f32.cos()) / (0.2f32.cos() - 0.4f32.cos())).powi(2);
        assert!((spot_factor(dir, wi_mid, 0.2, 0.4) - expect).abs() < 1e-5);
    }

    #[test]
    fn range_window_cuts_off() {
        assert_eq!(range_window(5.0, None), 1.0);
        assert_eq!(range_window(2.0, Some(2.0)), 0.0);
        assert!((range_window(1.0, Some(2.0)) - (1.0 - 1.0 / 16.0)).abs() < 1e-6);
    }

    #[test]
    fn directional_has_no_distance() {
        let l = Light::Directional {
            direction: Vec3::NEG_Y,
            irradiance: Vec3::ONE,
        };
        let s = punctual_at(&l, Vec3::new(3.0, 0.0, 1.0)).unwrap();
        assert_eq!(s.wi, Vec3::Y);
        assert!(s.distance.is_none());
    }
}
