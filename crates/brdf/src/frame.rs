//! Orthonormal shading frame: local `z` is the normal.
use glam::Vec3;

/// Orthonormal basis with `n` as local `z`; `t`, `b` span the tangent plane and
/// `(t, b, n)` is right-handed (`t × b = n`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub t: Vec3,
    pub b: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// Frame around the unit normal `n`.
    ///
    /// Duff et al. 2017, "Building an Orthonormal Basis, Revisited" (JCGT 6(1)), listing 3:
    /// `s = sign(n.z)`, `a = −1/(s + n.z)`, `c = n.x·n.y·a`,
    /// `t = (1 + s·n.x²·a, s·c, −s·n.x)`, `b = (c, s + n.y²·a, −n.y)`.
    /// It has no singularity: `s + n.z` has magnitude ≥ 1 for unit `n`.
    pub fn from_normal(n: Vec3) -> Frame {
        debug_assert!(n.is_finite(), "Frame::from_normal: non-finite normal {n}");
        let s = 1.0f32.copysign(n.z);
        let a = -1.0 / (s + n.z);
        let c = n.x * n.y * a;
        let t = Vec3::new(1.0 + s * n.x * n.x * a, s * c, -s * n.x);
        let b = Vec3::new(c, s + n.y * n.y * a, -n.y);
        Frame { t, b, n }
    }

    /// World → local (components along `t`, `b`, `n`).
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    /// Local → world.
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Normals covering the sphere, including both poles (where naive frames break).
    fn normals() -> Vec<Vec3> {
        let mut v = vec![
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            -Vec3::Y,
            Vec3::new(0.0, 1e-8, -1.0).normalize(),
        ];
        for i in 0..17 {
            for j in 0..31 {
                let th = std::f32::consts::PI * (i as f32 + 0.5) / 17.0;
                let ph = std::f32::consts::TAU * j as f32 / 31.0;
                v.push(Vec3::new(
                    th.sin() * ph.cos(),
                    th.sin() * ph.sin(),
                    th.cos(),
                ));
            }
        }
        v
    }

    #[test]
    fn orthonormal_right_handed_and_round_trips() {
        // 1e-5: a few f32 ulps of accumulated rounding in the products above.
        let eps = 1e-5;
        for n in normals() {
            let f = Frame::from_normal(n);
            assert!(
                (f.t.length() - 1.0).abs() < eps,
                "{n}: |t| = {}",
                f.t.length()
            );
            assert!((f.b.length() - 1.0).abs() < eps, "{n}: |b|");
            assert!(f.t.dot(f.b).abs() < eps && f.t.dot(n).abs() < eps && f.b.dot(n).abs() < eps);
            assert!((f.t.cross(f.b) - n).length() < eps, "{n}: not right-handed");
            let v = Vec3::new(0.3, -0.5, 0.8).normalize();
            assert!((f.to_world(f.to_local(v)) - v).length() < eps);
            assert!((f.to_local(n) - Vec3::Z).length() < eps);
        }
    }
}
