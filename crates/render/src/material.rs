//! glTF PBR material → the lecture's coefficients and a physical BRDF.
//!
//! Every surface point gets two readings of one material: the lecture's
//! coefficients (`Ka, Kd, Km, s`, lobe form) for the `discrete` integrator, and a
//! physical, energy-conserving BRDF for the integral integrators. Both are
//! derived so that **for point lights, `k = 0` and no ambient, `discrete` and
//! `direct` agree exactly on the diffuse term** (`Kd = ρ/π`, LECTURE.md "How the
//! two forms meet") and share the specular lobe's peak value `Km`.
//!
//! # Mapping table
//!
//! Notation: `c` = base colour (factor × texture × `COLOR_0`, RGB), `m` =
//! metallic, `r` = roughness, `F₀ = 0.04` (dielectric reflectance at normal
//! incidence, glTF spec appendix B), `norm(s)` = the lobe's normalisation:
//! `(s+2)/(2π)` for the mirror form (Lafortune & Willems 1994, "Using the
//! modified Phong reflectance model"), Giesen's exact factor
//! `(s+2)(s+4)/(8π(2^(−s/2)+s))` for the half-vector form (Giesen 2009), as
//! `brdf::PhongMirror` and `brdf::BlinnPhong` (`BlinnNorm::Exact`) define them:
//! each normalized lobe has albedo exactly `ρs` at normal incidence, less elsewhere.
//!
//! | quantity | lecture extras present | derived from glTF PBR |
//! |---|---|---|
//! | diffuse albedo `ρd` | `min(π·Kd, 1)` | `c·(1−m)·(1 − F₀(1−r))` |
//! | specular albedo `ρs` | `Km / norm(s)` (scaled so `ρd+ρs ≤ 1`) | `(1−m)·F₀·(1−r) + m·c` |
//! | shininess `s` | `s` | `2/α² − 2`, `α = r²` (Walter et al. 2007 Beckmann↔Phong), clamped to `[0, 10⁴]` |
//! | lobe form | extras' `lobe` | half-vector (the lecture's `α = acos⟨H,N⟩`) |
//! | `Ka` | extras' `Ka` | `ρd` (LECTURE.md: `Ka = ρ` for Lambert in a uniform environment) |
//! | `Kd` | extras' `Kd` | `ρd/π` |
//! | `Km` | extras' `Km` | `ρs·norm(s)` |
//! | physical BRDF | `ρd/π + ρs·norm(s)·cosˢα` | same |
//!
//! So `metallic = 0, roughness = 1` gives `ρs = 0`, `ρd = c`: pure Lambert with
//! `ρ = baseColor`. A dielectric keeps `ρd + ρs ≤ 1` (for `c ≤ 1`); a metal has no
//! diffuse part. The physical lobe `ρs·norm(s)·cosˢα` integrates (times `cos θ'`)
//! to at most `ρs` (exactly `ρs` at normal incidence).
//!
//! Note: `brdf::LectureMaterial::physical` reads `Kd` as the Lambert albedo
//! itself; this project's scenes write `Kd = ρ/π` (scenes/README.md, LECTURE.md
//! "How the two forms meet"), so `render` maps extras with `ρd = π·Kd` here.

use brdf::phong::{cos_alpha, mirror_normalization};
use brdf::{BlinnNorm, BlinnPhong, Bsdf, Glossy, Lambert, Material, Mix, PhongMirror};
use bvh_scene::{Hit, LobeForm, Scene};
use glam::{Vec2, Vec3, Vec3A};

use std::borrow::Cow;
use std::f32::consts::FRAC_1_PI as INV_PI;

/// Dielectric reflectance at normal incidence (glTF 2.0 spec, appendix B).
pub const DIELECTRIC_F0: f32 = 0.04;
/// Upper clamp on the shininess: beyond it the lobe is a mirror at `f32` precision
/// (`cos^s α` for `s = 10⁴` falls to 1/e at α ≈ 0.8°), and `powf` stays finite.
pub const MAX_SHININESS: f32 = 1.0e4;

/// The lecture's coefficients at a surface point (LECTURE.md, "Phong with distance").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LectureCoeffs {
    pub ka: Vec3,
    pub kd: Vec3,
    pub km: Vec3,
    pub s: f32,
    pub lobe: LobeForm,
}

fn brdf_lobe(lobe: LobeForm) -> brdf::LobeForm {
    match lobe {
        LobeForm::HalfVector => brdf::LobeForm::HalfVector,
        LobeForm::Mirror => brdf::LobeForm::Mirror,
    }
}

impl LectureCoeffs {
    /// `cosˢ α` of the lecture's lobe: `α = acos⟨H,N⟩` (half-vector) or the angle
    /// between `V'` and the mirror of `V` (mirror form). Local frame, `z = N`.
    pub fn lobe_cos_pow(&self, wo: Vec3, wi: Vec3) -> f32 {
        let c = cos_alpha(brdf_lobe(self.lobe), wo, wi);
        if c <= 0.0 {
            0.0
        } else if self.s == 0.0 {
            1.0
        } else {
            c.powf(self.s)
        }
    }

    /// The lecture's bracket `Kd·cos θ' + Km·cosˢ α` (LECTURE.md "Phong, the
    /// standard model"); zero when either direction is below the horizon.
    pub fn classic_bracket(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.kd * wi.z + self.km * self.lobe_cos_pow(wo, wi)
    }
}

/// `norm(s)` of the mapping table.
pub fn lobe_norm(lobe: LobeForm, s: f32) -> f32 {
    match lobe {
        LobeForm::Mirror => mirror_normalization(s),
        LobeForm::HalfVector => BlinnNorm::Exact.factor(s),
    }
}

/// The physical BRDF `ρd/π + ρs·norm(s)·cosˢα` as a `brdf::Material`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicalBsdf {
    pub rho_d: Vec3,
    pub rho_s: Vec3,
    pub material: Material,
}

impl PhysicalBsdf {
    pub fn new(rho_d: Vec3, rho_s: Vec3, s: f32, lobe: LobeForm) -> PhysicalBsdf {
        let material = if rho_s.max_element() <= 0.0 {
            Material::Lambert(Lambert::new(rho_d))
        } else {
            let glossy = match lobe {
                LobeForm::Mirror => Glossy::Mirror(PhongMirror::new(rho_s, s)),
                LobeForm::HalfVector => {
                    Glossy::HalfVector(BlinnPhong::new(rho_s, s, BlinnNorm::Exact))
                }
            };
            Material::Mix(Mix::new(Lambert::new(rho_d), glossy))
        };
        PhysicalBsdf {
            rho_d,
            rho_s,
            material,
        }
    }

    /// Albedo for the `albedo` AOV.
    pub fn albedo(&self) -> Vec3 {
        self.rho_d + self.rho_s
    }

    pub fn is_black(&self) -> bool {
        self.rho_d.max_element() <= 0.0 && self.rho_s.max_element() <= 0.0
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        self.material.eval(wo, wi)
    }
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        self.material.pdf(wo, wi)
    }
    /// `(self.eval(wo, wi), self.pdf(wo, wi))` in one dispatch.
    ///
    /// The Lambert case (a few operations) is inlined into the caller, the
    /// others are called: [`Material::eval_pdf`]'s own arm, the same code.
    #[inline(always)]
    pub fn eval_pdf(&self, wo: Vec3, wi: Vec3) -> (Vec3, f32) {
        match &self.material {
            Material::Lambert(m) => m.eval_pdf(wo, wi),
            other => eval_pdf_out_of_line(other, wo.x, wo.y, wo.z, wi.x, wi.y, wi.z),
        }
    }
    /// [`Material::sample`]. The Lambert case is inlined into the caller, so
    /// its sample comes back in registers (not through memory, where loading
    /// the vectors right after the callee's scalar stores stalls on store
    /// forwarding); the others are called.
    #[inline(always)]
    pub fn sample(&self, wo: Vec3, uc: f32, u: glam::Vec2) -> Option<brdf::BsdfSample> {
        match &self.material {
            Material::Lambert(m) => m.sample(wo, uc, u),
            other => {
                // Read back field by field: the two arms then meet in
                // registers, not in the callee's return slot (which the
                // Lambert arm would otherwise fill with scalar stores).
                let s = sample_out_of_line(other, wo.x, wo.y, wo.z, uc, u)?;
                Some(brdf::BsdfSample {
                    wi: Vec3::new(s.wi.x, s.wi.y, s.wi.z),
                    f: Vec3::new(s.f.x, s.f.y, s.f.z),
                    pdf: s.pdf,
                    lobe: s.lobe,
                })
            }
        }
    }

    /// `false` when [`Self::sample`] ignores its lobe-selection number `uc`: a
    /// single lobe (Lambert) has nothing to choose, so a caller may skip
    /// drawing it (tested: the sample is the same for every `uc`).
    pub fn uses_lobe_choice(&self) -> bool {
        !matches!(self.material, Material::Lambert(_))
    }
}

/// `m.eval_pdf(wo, wi)`, kept out of line (the glossy models are long).
///
/// The vectors' components are passed as scalars (in registers): a `Vec3`
/// argument goes through a stack copy, which the compiler made before the
/// dispatch, so the inlined Lambert arm paid for it too. With the same for
/// [`sample_out_of_line`]: −13.0 instructions a sample (callgrind, Cornell box
/// `path`, 128², 16 spp).
#[inline(never)]
fn eval_pdf_out_of_line(
    m: &Material,
    wo_x: f32,
    wo_y: f32,
    wo_z: f32,
    wi_x: f32,
    wi_y: f32,
    wi_z: f32,
) -> (Vec3, f32) {
    m.eval_pdf(Vec3::new(wo_x, wo_y, wo_z), Vec3::new(wi_x, wi_y, wi_z))
}

/// `m.sample(wo, uc, u)`, kept out of line (the glossy models are long);
/// `wo` by components, as [`eval_pdf_out_of_line`]'s.
#[inline(never)]
fn sample_out_of_line(
    m: &Material,
    wo_x: f32,
    wo_y: f32,
    wo_z: f32,
    uc: f32,
    u: Vec2,
) -> Option<brdf::BsdfSample> {
    m.sample(Vec3::new(wo_x, wo_y, wo_z), uc, u)
}

/// A [`PhysicalBsdf`] with what the path tracer asks of it at every vertex
/// ([`PhysicalBsdf::albedo`], [`PhysicalBsdf::is_black`],
/// [`PhysicalBsdf::uses_lobe_choice`]) computed once, when the BSDF is made:
/// for a material whose BSDF is a constant ([`MaterialTable`]) that is once
/// per render instead of once per hit.
#[derive(Clone, Copy, Debug)]
pub struct ShadedBsdf {
    pub bsdf: PhysicalBsdf,
    /// `bsdf.albedo()`, in `Vec3A` lanes as the integrators' `SampleResult`
    /// stores it: −2.4 instructions a sample (callgrind, Cornell box `path`,
    /// 128², 16 spp).
    pub albedo: Vec3A,
    /// `bsdf.is_black()`.
    pub black: bool,
    /// `bsdf.uses_lobe_choice()`.
    pub lobe_choice: bool,
}

impl ShadedBsdf {
    pub fn new(bsdf: PhysicalBsdf) -> ShadedBsdf {
        ShadedBsdf {
            bsdf,
            albedo: bsdf.albedo().into(),
            black: bsdf.is_black(),
            lobe_choice: bsdf.uses_lobe_choice(),
        }
    }
}

/// What `MaterialTable::lookup` finds at a hit: the table's entry, or the
/// glTF PBR factors read there, to convert (a texture or vertex colour
/// changed them, or the material index is unknown).
enum Lookup<'a> {
    Table(&'a ShadedBsdf),
    Factors { base: Vec3, mr: Vec2 },
}

/// Both readings of the material at one surface point.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceMaterial {
    pub lecture: LectureCoeffs,
    pub bsdf: PhysicalBsdf,
    /// Base colour (RGB), for the `albedo` integrator.
    pub base_color: Vec3,
}

/// The mapping table applied at a hit.
pub fn surface_material(scene: &Scene, hit: &Hit) -> SurfaceMaterial {
    let base = scene.base_color(hit).truncate().max(Vec3::ZERO);
    let mat = scene.materials.get(hit.material as usize);
    match mat.and_then(|m| m.lecture) {
        Some(lp) => from_lecture(lecture_coeffs(&lp), base),
        None => {
            let mr = scene.metallic_roughness(hit);
            from_pbr(base, mr.x, mr.y)
        }
    }
}

/// The mapping table evaluated once per material at scene preparation, so a
/// hit costs a lookup instead of [`surface_material`]'s conversion (whose
/// `lobe_norm` calls `powf`). [`MaterialTable::at`] returns exactly what
/// `surface_material` returns, bit for bit:
/// - lecture extras: the coefficients and the BSDF are constants of the
///   material (the base colour enters only `SurfaceMaterial::base_color`,
///   which is read at the hit);
/// - glTF PBR: `from_pbr` of the material's factors, used at a hit whose base
///   colour and (metallic, roughness) equal the factors bit for bit (no
///   texture or vertex colour changes them there); any other hit converts.
#[derive(Clone, Debug)]
pub struct MaterialTable {
    entries: Vec<MaterialEntry>,
    /// Per material: its emissive factor is not zero. `Scene::emission` is
    /// exactly zero for every hit on any other material, so a caller may skip it.
    may_emit: Vec<bool>,
}

#[derive(Clone, Copy, Debug)]
enum MaterialEntry {
    /// The material and its BSDF as [`ShadedBsdf`].
    Lecture(SurfaceMaterial, ShadedBsdf),
    Pbr {
        base: Vec3,
        metallic_roughness: Vec2,
        material: SurfaceMaterial,
        shaded: ShadedBsdf,
    },
}

/// Bitwise equality: the cached conversion is reused only for identical inputs.
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

impl MaterialTable {
    pub fn new(scene: &Scene) -> MaterialTable {
        let entries = scene
            .materials
            .iter()
            .map(|m| {
                let base = m.base_color.truncate().max(Vec3::ZERO);
                match m.lecture {
                    Some(lp) => {
                        let material = from_lecture(lecture_coeffs(&lp), base);
                        MaterialEntry::Lecture(material, ShadedBsdf::new(material.bsdf))
                    }
                    None => {
                        let material = from_pbr(base, m.metallic, m.roughness);
                        MaterialEntry::Pbr {
                            base,
                            metallic_roughness: Vec2::new(m.metallic, m.roughness),
                            material,
                            shaded: ShadedBsdf::new(material.bsdf),
                        }
                    }
                }
            })
            .collect();
        let may_emit = scene
            .materials
            .iter()
            .map(|m| m.emissive != Vec3::ZERO)
            .collect();
        MaterialTable { entries, may_emit }
    }

    /// `false` only when `Scene::emission` is zero at every hit on `material`
    /// (its emissive factor is zero); `true` for an unknown index.
    pub fn may_emit(&self, material: u32) -> bool {
        self.may_emit
            .get(material as usize)
            .copied()
            .unwrap_or(true)
    }

    /// `surface_material(scene, hit).bsdf`, borrowed from the table where it
    /// is a constant of the material (no base-colour lookup for lecture
    /// extras, no copy of the coefficients).
    pub fn bsdf_at<'a>(&'a self, scene: &Scene, hit: &Hit) -> Cow<'a, PhysicalBsdf> {
        match self.lookup(scene, hit) {
            Lookup::Table(shaded) => Cow::Borrowed(&shaded.bsdf),
            Lookup::Factors { base, mr } => Cow::Owned(from_pbr(base, mr.x, mr.y).bsdf),
        }
    }

    /// [`Self::bsdf_at`] as a [`ShadedBsdf`]: borrowed from the table where
    /// the BSDF is a constant of the material, else converted at the hit into
    /// `slot` (a caller's place for it, so no [`Cow`] is matched at every use).
    ///
    /// The lecture-extras case (a lookup) is inlined into the caller.
    #[inline(always)]
    pub fn shaded_at<'a>(
        &'a self,
        scene: &Scene,
        hit: &Hit,
        slot: &'a mut Option<ShadedBsdf>,
    ) -> &'a ShadedBsdf {
        match self.entries.get(hit.material as usize) {
            Some(MaterialEntry::Lecture(_, shaded)) => shaded,
            _ => self.shaded_at_converted(scene, hit, slot),
        }
    }

    /// [`Self::shaded_at`] of a glTF PBR material or an unknown index (out of
    /// line: the path tracer's loop stays as small as for lecture extras).
    #[inline(never)]
    fn shaded_at_converted<'a>(
        &'a self,
        scene: &Scene,
        hit: &Hit,
        slot: &'a mut Option<ShadedBsdf>,
    ) -> &'a ShadedBsdf {
        match self.lookup(scene, hit) {
            Lookup::Table(shaded) => shaded,
            Lookup::Factors { base, mr } => {
                slot.insert(ShadedBsdf::new(from_pbr(base, mr.x, mr.y).bsdf))
            }
        }
    }

    /// The table's BSDF where it is the hit's, else the glTF PBR factors at
    /// the hit (what [`surface_material`] converts).
    #[inline(always)]
    fn lookup(&self, scene: &Scene, hit: &Hit) -> Lookup<'_> {
        match self.entries.get(hit.material as usize) {
            Some(MaterialEntry::Lecture(_, shaded)) => Lookup::Table(shaded),
            Some(MaterialEntry::Pbr {
                base: b,
                metallic_roughness,
                shaded,
                ..
            }) => {
                let base = scene.base_color(hit).truncate().max(Vec3::ZERO);
                let mr = scene.metallic_roughness(hit);
                if same_bits(&base.to_array(), &b.to_array())
                    && same_bits(&mr.to_array(), &metallic_roughness.to_array())
                {
                    Lookup::Table(shaded)
                } else {
                    Lookup::Factors { base, mr }
                }
            }
            // `surface_material` of an unknown index: PBR at the hit's factors.
            None => Lookup::Factors {
                base: scene.base_color(hit).truncate().max(Vec3::ZERO),
                mr: scene.metallic_roughness(hit),
            },
        }
    }

    /// [`surface_material`] at `hit`.
    pub fn at(&self, scene: &Scene, hit: &Hit) -> SurfaceMaterial {
        let Some(entry) = self.entries.get(hit.material as usize) else {
            return surface_material(scene, hit);
        };
        let base = scene.base_color(hit).truncate().max(Vec3::ZERO);
        match entry {
            MaterialEntry::Lecture(m, _) => SurfaceMaterial {
                base_color: base,
                ..*m
            },
            MaterialEntry::Pbr {
                base: b,
                metallic_roughness,
                material,
                ..
            } => {
                let mr = scene.metallic_roughness(hit);
                if same_bits(&base.to_array(), &b.to_array())
                    && same_bits(&mr.to_array(), &metallic_roughness.to_array())
                {
                    *material
                } else {
                    from_pbr(base, mr.x, mr.y)
                }
            }
        }
    }
}

fn lecture_coeffs(lp: &bvh_scene::LectureParams) -> LectureCoeffs {
    LectureCoeffs {
        ka: lp.ka,
        kd: lp.kd,
        km: lp.km,
        s: lp.shininess.clamp(0.0, MAX_SHININESS),
        lobe: lp.lobe,
    }
}

/// Column "lecture extras present" of the table.
pub fn from_lecture(lecture: LectureCoeffs, base_color: Vec3) -> SurfaceMaterial {
    let rho_d = (std::f32::consts::PI * lecture.kd).clamp(Vec3::ZERO, Vec3::ONE);
    let mut rho_s = (lecture.km / lobe_norm(lecture.lobe, lecture.s)).max(Vec3::ZERO);
    // Energy conservation per channel: ρd + ρs ≤ 1 (LECTURE.md, "Energy bookkeeping").
    let total = rho_d + rho_s;
    for c in 0..3 {
        if total[c] > 1.0 && rho_s[c] > 0.0 {
            rho_s[c] = (1.0 - rho_d[c]).max(0.0);
        }
    }
    SurfaceMaterial {
        lecture,
        bsdf: PhysicalBsdf::new(rho_d, rho_s, lecture.s, lecture.lobe),
        base_color,
    }
}

/// Column "derived from glTF PBR" of the table.
pub fn from_pbr(base_color: Vec3, metallic: f32, roughness: f32) -> SurfaceMaterial {
    let m = metallic.clamp(0.0, 1.0);
    let r = roughness.clamp(0.0, 1.0);
    let spec_dielectric = DIELECTRIC_F0 * (1.0 - r);
    let rho_d = base_color * ((1.0 - m) * (1.0 - spec_dielectric));
    let rho_s = Vec3::splat((1.0 - m) * spec_dielectric) + m * base_color;
    let alpha = r * r;
    // Walter et al. 2007, eq. 33 inverted: s = 2/α² − 2. α → 0 gives s → ∞ (clamped).
    let s = if alpha > 0.0 {
        (2.0 / (alpha * alpha) - 2.0).clamp(0.0, MAX_SHININESS)
    } else {
        MAX_SHININESS
    };
    let lobe = LobeForm::HalfVector;
    let lecture = LectureCoeffs {
        ka: rho_d,
        kd: rho_d * INV_PI,
        km: rho_s * lobe_norm(lobe, s),
        s,
        lobe,
    };
    SurfaceMaterial {
        lecture,
        bsdf: PhysicalBsdf::new(rho_d, rho_s, s, lobe),
        base_color,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rough_dielectric_is_pure_lambert() {
        let c = Vec3::new(0.2, 0.5, 0.9);
        let m = from_pbr(c, 0.0, 1.0);
        assert_eq!(m.bsdf.rho_s, Vec3::ZERO);
        assert_eq!(m.bsdf.rho_d, c);
        assert_eq!(m.lecture.kd, c * INV_PI);
        assert!(matches!(m.bsdf.material, Material::Lambert(_)));
        let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
        let wi = Vec3::new(-0.5, 0.2, 0.6).normalize();
        assert!((m.bsdf.eval(wo, wi) - c * INV_PI).abs().max_element() < 1e-7);
    }

    /// The premise of `uses_lobe_choice`: Lambert sampling ignores `uc`.
    #[test]
    fn lambert_sampling_ignores_the_lobe_choice() {
        let m = from_pbr(Vec3::new(0.2, 0.5, 0.9), 0.0, 1.0).bsdf;
        assert!(!m.uses_lobe_choice());
        assert!(from_pbr(Vec3::ONE, 0.0, 0.3).bsdf.uses_lobe_choice());
        let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
        for k in 0..64 {
            let u = glam::Vec2::new((k as f32 + 0.5) / 64.0, ((k * 37) % 64) as f32 / 64.0);
            let reference = format!("{:?}", m.sample(wo, 0.0, u));
            for uc in [0.25, 0.5, 0.999_999] {
                assert_eq!(format!("{:?}", m.sample(wo, uc, u)), reference);
            }
        }
    }

    /// `PhysicalBsdf::sample` and `eval_pdf` (Lambert inlined, the others
    /// called and read back field by field) equal `Material`'s, bit for bit,
    /// for Lambert, both mixtures and a grid of directions and numbers.
    #[test]
    fn inlined_dispatch_equals_the_material() {
        let bsdfs = [
            from_pbr(Vec3::new(0.2, 0.5, 0.9), 0.0, 1.0).bsdf,
            from_pbr(Vec3::new(0.8, 0.6, 0.3), 0.3, 0.4).bsdf,
            PhysicalBsdf::new(Vec3::splat(0.3), Vec3::splat(0.5), 30.0, LobeForm::Mirror),
        ];
        let wos = [
            Vec3::Z,
            Vec3::new(0.3, 0.1, 0.9).normalize(),
            Vec3::new(-0.9, 0.2, 0.05).normalize(),
            Vec3::new(0.1, 0.2, -0.9).normalize(),
        ];
        let mut checked = 0;
        for b in &bsdfs {
            for wo in wos {
                for k in 0..400 {
                    let u = glam::Vec2::new((k % 20) as f32 / 20.0, (k / 20) as f32 / 20.0);
                    let uc = ((k * 7) % 13) as f32 / 13.0;
                    let (s, reference) = (b.sample(wo, uc, u), b.material.sample(wo, uc, u));
                    assert_eq!(format!("{s:?}"), format!("{reference:?}"), "{wo} {u} {uc}");
                    let wi = Vec3::new(u.x - 0.5, u.y - 0.5, uc - 0.3).normalize_or_zero();
                    assert_eq!(
                        format!("{:?}", b.eval_pdf(wo, wi)),
                        format!("{:?}", b.material.eval_pdf(wo, wi))
                    );
                    checked += usize::from(s.is_some());
                }
            }
        }
        assert!(checked > 1000, "only {checked} samples");
    }

    #[test]
    fn dielectric_conserves_energy() {
        for &r in &[0.0, 0.3, 0.7, 1.0] {
            let m = from_pbr(Vec3::ONE, 0.0, r);
            assert!((m.bsdf.rho_d + m.bsdf.rho_s).max_element() <= 1.0 + 1e-6);
        }
    }

    /// `MaterialTable::at` equals `surface_material` at every hit of rays from
    /// inside and around scenes with lecture extras, PBR factors and textures.
    #[test]
    fn material_table_equals_per_hit_conversion() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        let mut hits_checked = 0;
        for name in [
            "cornell-box.gltf",
            "feature-textured.gltf",
            "furnace.gltf",
            "feature-lights.gltf",
            "lecture-point-phong.gltf",
        ] {
            let path = dir.join(name);
            if !path.exists() {
                eprintln!("skipping {name}: {} is absent", path.display());
                continue;
            }
            let scene = Scene::load(&path, &bvh_scene::LoadOptions::default())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let table = MaterialTable::new(&scene);
            let (lo, hi) = (Vec3::from(scene.bounds.min), Vec3::from(scene.bounds.max));
            let centre = 0.5 * (lo + hi);
            let origins = [
                centre,
                centre + 0.4 * (hi - lo),
                centre - 0.4 * (hi - lo),
                centre + 2.0 * (hi - lo),
            ];
            // Fibonacci-sphere directions (Marques et al. 2013): even coverage.
            let n = 1500;
            for o in origins {
                for k in 0..n {
                    let z = 1.0 - (2.0 * k as f32 + 1.0) / n as f32;
                    let r = (1.0 - z * z).max(0.0).sqrt();
                    let phi = k as f32 * 2.399_963;
                    let d = Vec3::new(r * phi.cos(), r * phi.sin(), z);
                    let ray = bvh_scene::Ray::new(o.into(), d.into(), 0.0, f32::INFINITY);
                    let Some(hit) = scene.intersect(&ray) else {
                        continue;
                    };
                    let a = table.at(&scene, &hit);
                    let b = surface_material(&scene, &hit);
                    let bsdf = table.bsdf_at(&scene, &hit);
                    assert_eq!(
                        format!("{:?}", *bsdf),
                        format!("{:?}", b.bsdf),
                        "{name} ray {k}"
                    );
                    let mut slot = None;
                    let shaded = table.shaded_at(&scene, &hit, &mut slot);
                    assert_eq!(
                        format!("{shaded:?}"),
                        format!("{:?}", ShadedBsdf::new(b.bsdf)),
                        "{name} ray {k}"
                    );
                    // Debug prints every f32 exactly (and -0 apart from 0).
                    assert_eq!(
                        format!("{a:?}"),
                        format!("{b:?}"),
                        "{name} ray {k} from {o}"
                    );
                    hits_checked += 1;
                }
            }
        }
        assert!(hits_checked > 1000, "only {hits_checked} hits");
    }

    /// Extras with `Kd = ρ/π` give Lambert `ρ`; the physical lobe's peak equals `Km`.
    #[test]
    fn lecture_extras_meet_the_physical_model() {
        for lobe in [LobeForm::Mirror, LobeForm::HalfVector] {
            let km = Vec3::splat(0.4 * lobe_norm(lobe, 20.0));
            let lec = LectureCoeffs {
                ka: Vec3::splat(0.5),
                kd: Vec3::splat(0.5 * INV_PI),
                km,
                s: 20.0,
                lobe,
            };
            let m = from_lecture(lec, Vec3::ONE);
            assert!((m.bsdf.rho_d - Vec3::splat(0.5)).abs().max_element() < 1e-6);
            assert!((m.bsdf.rho_s - Vec3::splat(0.4)).abs().max_element() < 1e-6);
            // wo = wi = N: f = ρd/π + Km (lobe at its peak).
            let f = m.bsdf.eval(Vec3::Z, Vec3::Z);
            assert!((f - (Vec3::splat(0.5 * INV_PI) + km)).abs().max_element() < 1e-4 * f.x);
            // Lambert-only extras: the discrete bracket equals f·cos θ' (the meeting point).
            let lam = from_lecture(
                LectureCoeffs {
                    km: Vec3::ZERO,
                    ..lec
                },
                Vec3::ONE,
            );
            let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
            let wi = Vec3::new(-0.5, 0.2, 0.6).normalize();
            let a = lam.lecture.classic_bracket(wo, wi);
            let b = lam.bsdf.eval(wo, wi) * wi.z;
            assert!((a - b).abs().max_element() <= 1e-6 * a.x);
        }
    }
}
