//! Parsed options → the library's settings types.

use bvh_scene::BuildPreset;
use render::{
    Compression, CropWindow, EnvironmentSpec, IntegratorKind, RenderSettings, SamplerKind,
    Strategy, ToneMap,
};

use super::args::{
    AgainstArg, CompressionArg, IntegratorArg, PresetArg, RenderOptions, SamplerArg, StrategyArg,
    Switch, ToneMapArg,
};

/// The library's defaults with every option given on the command line applied.
pub fn render_settings(o: &RenderOptions) -> RenderSettings {
    let mut s = RenderSettings::default();
    if let Some(v) = o.integrator {
        s.integrator = integrator(v);
    }
    if let Some(v) = o.strategy {
        s.strategy = match v {
            StrategyArg::Uniform => Strategy::Uniform,
            StrategyArg::Cosine => Strategy::Cosine,
            StrategyArg::Brdf => Strategy::Brdf,
        };
    }
    if let Some(v) = o.sampler {
        s.sampler = match v {
            SamplerArg::Sobol => SamplerKind::Sobol,
            SamplerArg::Independent => SamplerKind::Independent,
        };
    }
    if let Some(v) = o.spp {
        s.spp = v;
    }
    if o.width.is_some() {
        s.width = o.width;
    }
    if o.height.is_some() {
        s.height = o.height;
    }
    if let Some(c) = &o.camera {
        s.camera = c.clone();
    }
    if let Some(v) = o.seed {
        s.seed = v;
    }
    if let Some(t) = o.threads {
        s.threads = usize::try_from(t).ok();
    }
    if o.max_depth.is_some() {
        s.max_depth = o.max_depth;
    }
    if let Some(v) = o.shadows {
        s.shadows = v == Switch::On;
    }
    if o.ambient.is_some() {
        s.ambient = o.ambient;
    }
    if o.attenuation_k.is_some() {
        s.attenuation_k = o.attenuation_k;
    }
    if let Some(path) = &o.env {
        s.environment = EnvironmentSpec::Map(path.clone());
    } else if let Some(l) = o.env_radiance {
        s.environment = EnvironmentSpec::Uniform(l);
    }
    if let Some(c) = o.cropwindow {
        s.crop = CropWindow {
            x0: c.x0,
            x1: c.x1,
            y0: c.y0,
            y1: c.y1,
        };
    }
    if let Some(f) = o.filter {
        s.filter = f;
    }
    if o.time_limit.is_some() {
        s.time_limit = o.time_limit;
    }
    s
}

pub fn integrator(v: IntegratorArg) -> IntegratorKind {
    match v {
        IntegratorArg::Discrete => IntegratorKind::Discrete,
        IntegratorArg::Direct => IntegratorKind::Direct,
        IntegratorArg::Hemisphere => IntegratorKind::Hemisphere,
        IntegratorArg::Path => IntegratorKind::Path,
        IntegratorArg::Albedo => IntegratorKind::Albedo,
    }
}

pub fn against(v: AgainstArg) -> IntegratorKind {
    match v {
        AgainstArg::Direct => IntegratorKind::Direct,
        AgainstArg::Path => IntegratorKind::Path,
        AgainstArg::Hemisphere => IntegratorKind::Hemisphere,
    }
}

/// The integrator's name as the CLI spells it (for the EXR header and messages).
pub fn integrator_name(k: IntegratorKind) -> &'static str {
    match k {
        IntegratorKind::Discrete => "discrete",
        IntegratorKind::Direct => "direct",
        IntegratorKind::Hemisphere => "hemisphere",
        IntegratorKind::Path => "path",
        IntegratorKind::Albedo => "albedo",
    }
}

pub fn compression(v: CompressionArg) -> Compression {
    match v {
        CompressionArg::None => Compression::None,
        CompressionArg::Zip => Compression::Zip,
        CompressionArg::Zips => Compression::Zips,
        CompressionArg::Piz => Compression::Piz,
        CompressionArg::Dwaa => Compression::Dwaa,
        CompressionArg::Dwab => Compression::Dwab,
    }
}

pub fn tonemap(v: ToneMapArg) -> ToneMap {
    match v {
        ToneMapArg::Clamp => ToneMap::Clamp,
        ToneMapArg::Reinhard => ToneMap::Reinhard,
        ToneMapArg::Aces => ToneMap::Aces,
    }
}

pub fn preset(v: PresetArg) -> BuildPreset {
    match v {
        PresetArg::Fastest => BuildPreset::Fastest,
        PresetArg::VeryFast => BuildPreset::VeryFast,
        PresetArg::Fast => BuildPreset::Fast,
        PresetArg::Medium => BuildPreset::Medium,
        PresetArg::Slow => BuildPreset::Slow,
        PresetArg::VerySlow => BuildPreset::VerySlow,
    }
}
