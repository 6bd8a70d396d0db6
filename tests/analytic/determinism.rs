//! Same seed, same bits: for any thread count and any crop split.

use render::{CropWindow, Film, IntegratorKind, RenderSettings, SamplerKind};

use crate::common::{load, render};

fn bits(f: &Film) -> Vec<Vec<u32>> {
    f.layers
        .iter()
        .map(|l| l.data.iter().map(|v| v.to_bits()).collect())
        .collect()
}

#[test]
fn identical_across_threads_and_crops() {
    let scene = load("cornell-box.gltf");
    for sampler in [SamplerKind::Sobol, SamplerKind::Independent] {
        let base = RenderSettings {
            width: Some(40),
            height: Some(36),
            spp: 4,
            seed: 42,
            integrator: IntegratorKind::Path,
            sampler,
            ..Default::default()
        };
        let one = render(
            &scene,
            &RenderSettings {
                threads: Some(1),
                ..base.clone()
            },
        );
        for t in [2, 4] {
            let other = render(
                &scene,
                &RenderSettings {
                    threads: Some(t),
                    ..base.clone()
                },
            );
            assert!(
                bits(&one.film) == bits(&other.film),
                "{sampler:?}: threads 1 vs {t} differ"
            );
        }
        // Four crops (unequal, not tile aligned), pasted together.
        let mut pasted = one.film.clone();
        for l in &mut pasted.layers {
            l.data.fill(-1.0);
        }
        for (x0, x1, y0, y1) in [
            (0.0, 0.3, 0.0, 0.55),
            (0.3, 1.0, 0.0, 0.55),
            (0.0, 0.3, 0.55, 1.0),
            (0.3, 1.0, 0.55, 1.0),
        ] {
            let part = render(
                &scene,
                &RenderSettings {
                    crop: CropWindow { x0, x1, y0, y1 },
                    threads: Some(2),
                    ..base.clone()
                },
            );
            assert_eq!(part.film.full_width, 40);
            pasted.paste(&part.film);
        }
        assert!(
            bits(&one.film) == bits(&pasted),
            "{sampler:?}: crop split differs"
        );
    }
}
