//! Shared fixtures: the models under test and direction grids.
use brdf::{BlinnNorm, BlinnPhong, Lambert, LectureMaterial, LobeForm, Material, PhongMirror};
use glam::Vec3;

/// Unit direction with polar angle `theta` (radians) about `z` and azimuth `phi`.
pub fn dir(theta: f32, phi: f32) -> Vec3 {
    Vec3::new(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

/// Every kind of model, with parameters spanning diffuse to sharp.
pub fn models() -> Vec<(String, Material)> {
    let c = Vec3::new(0.7, 0.5, 0.3);
    let mut v: Vec<(String, Material)> = vec![(
        "lambert".into(),
        Lambert::new(Vec3::new(0.2, 0.5, 0.9)).into(),
    )];
    for s in [1.0, 10.0, 100.0] {
        v.push((format!("phong-mirror s={s}"), PhongMirror::new(c, s).into()));
        v.push((
            format!("blinn-exact s={s}"),
            BlinnPhong::new(c, s, BlinnNorm::Exact).into(),
        ));
        v.push((
            format!("blinn-approx s={s}"),
            BlinnPhong::new(c, s, BlinnNorm::Approx).into(),
        ));
    }
    for lobe in [LobeForm::Mirror, LobeForm::HalfVector] {
        let m = LectureMaterial::new(
            Vec3::splat(0.1),
            Vec3::new(0.5, 0.3, 0.2),
            Vec3::new(0.3, 0.3, 0.6),
            40.0,
            lobe,
        );
        v.push((
            format!("lecture-physical {lobe:?}"),
            m.physical().material(),
        ));
    }
    v
}

/// `wo` on a grid from normal incidence to 2° above the horizon, several azimuths.
pub fn wo_grid() -> Vec<Vec3> {
    let mut v = Vec::new();
    for deg in [0.0f32, 15.0, 30.0, 45.0, 60.0, 75.0, 85.0, 88.0] {
        for phi in [0.3f32, 2.1, 4.4] {
            v.push(dir(deg.to_radians(), phi));
        }
    }
    v
}
