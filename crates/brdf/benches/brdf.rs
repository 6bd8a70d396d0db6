//! `eval`, `pdf` and `sample` per model (ns/op), plus the samplers.
//! Each iteration takes the next of 1024 precomputed (wo, wi, u) tuples so that branch
//! predictors and caches see realistic variety.
use brdf::{
    BlinnNorm, BlinnPhong, Bsdf, Lambert, LectureMaterial, LobeForm, Material, PcgSampler,
    PhongMirror, Sampler, SobolSampler, warp,
};
use criterion::{Criterion, criterion_group, criterion_main};
use glam::{UVec2, Vec2, Vec3};
use std::hint::black_box;

const N: usize = 1024;

struct Inputs {
    wo: Vec<Vec3>,
    wi: Vec<Vec3>,
    uc: Vec<f32>,
    u: Vec<Vec2>,
}

fn inputs() -> Inputs {
    let mut s = PcgSampler::new(1);
    let mut x = Inputs {
        wo: vec![],
        wi: vec![],
        uc: vec![],
        u: vec![],
    };
    for i in 0..N as u32 {
        s.start_pixel_sample(UVec2::ZERO, i);
        x.wo.push(warp::sample_cosine_hemisphere(s.next_2d()));
        x.wi.push(warp::sample_uniform_hemisphere(s.next_2d()));
        x.uc.push(s.next_1d());
        x.u.push(s.next_2d());
    }
    x
}

fn models() -> Vec<(&'static str, Material)> {
    let c = Vec3::new(0.7, 0.5, 0.3);
    vec![
        ("lambert", Lambert::new(c).into()),
        ("phong_mirror_s20", PhongMirror::new(c, 20.0).into()),
        (
            "blinn_exact_s20",
            BlinnPhong::new(c, 20.0, BlinnNorm::Exact).into(),
        ),
        (
            "blinn_approx_s20",
            BlinnPhong::new(c, 20.0, BlinnNorm::Approx).into(),
        ),
        (
            "lecture_mirror_s20",
            LectureMaterial::new(Vec3::ZERO, c * 0.5, c * 0.5, 20.0, LobeForm::Mirror)
                .physical()
                .material(),
        ),
        (
            "lecture_half_s20",
            LectureMaterial::new(Vec3::ZERO, c * 0.5, c * 0.5, 20.0, LobeForm::HalfVector)
                .physical()
                .material(),
        ),
    ]
}

fn bench_models(c: &mut Criterion) {
    let x = inputs();
    for (name, m) in models() {
        let mut g = c.benchmark_group(name);
        let mut i = 0usize;
        g.bench_function("eval", |b| {
            b.iter(|| {
                i = (i + 1) % N;
                black_box(m.eval(black_box(x.wo[i]), black_box(x.wi[i])))
            })
        });
        g.bench_function("pdf", |b| {
            b.iter(|| {
                i = (i + 1) % N;
                black_box(m.pdf(black_box(x.wo[i]), black_box(x.wi[i])))
            })
        });
        g.bench_function("sample", |b| {
            b.iter(|| {
                i = (i + 1) % N;
                black_box(m.sample(black_box(x.wo[i]), black_box(x.uc[i]), black_box(x.u[i])))
            })
        });
        g.finish();
    }
}

fn bench_samplers(c: &mut Criterion) {
    let mut g = c.benchmark_group("sampler");
    let mut pcg = PcgSampler::new(3);
    let mut sobol = SobolSampler::new(3);
    let mut k = 0u32;
    g.bench_function("pcg_start_and_2d", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            pcg.start_pixel_sample(UVec2::new(k & 255, 7), k);
            black_box(pcg.next_2d())
        })
    });
    g.bench_function("sobol_start_and_2d", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            sobol.start_pixel_sample(UVec2::new(k & 255, 7), k);
            black_box(sobol.next_2d())
        })
    });
    g.finish();
}

criterion_group!(benches, bench_models, bench_samplers);
criterion_main!(benches);
