//! Value parsers for the options that clap cannot type by itself. A parse error
//! is a usage error (exit status 2), reported by clap with the option's name.

use std::time::Duration;

use bvh_scene::CameraSelector;
use glam::Vec3;
use render::PixelFilter;

/// `NAME|INDEX`: all ASCII digits is an index in node order, anything else a name.
pub fn camera(s: &str) -> Result<CameraSelector, String> {
    if s.is_empty() {
        return Err("expected a camera name or index".into());
    }
    if s.bytes().all(|b| b.is_ascii_digit()) {
        s.parse::<usize>()
            .map(CameraSelector::Index)
            .map_err(|e| format!("camera index `{s}`: {e}"))
    } else {
        Ok(CameraSelector::Name(s.to_owned()))
    }
}

/// A finite float.
pub fn finite(s: &str) -> Result<f32, String> {
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}` is not finite"))
    }
}

/// A finite float ≥ 0.
pub fn non_negative(s: &str) -> Result<f32, String> {
    let v = finite(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("`{s}` is negative"))
    }
}

/// `r,g,b` (or one value for grey), each finite and ≥ 0: a radiance or intensity.
pub fn rgb(s: &str) -> Result<Vec3, String> {
    let parts = s
        .split(',')
        .map(non_negative)
        .collect::<Result<Vec<f32>, String>>()?;
    match parts[..] {
        [v] => Ok(Vec3::splat(v)),
        [r, g, b] => Ok(Vec3::new(r, g, b)),
        _ => Err(format!(
            "expected r,g,b or one value, got {} values",
            parts.len()
        )),
    }
}

/// A crop window as parsed; becomes the library's `CropWindow`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CropArg {
    pub x0: f32,
    pub x1: f32,
    pub y0: f32,
    pub y1: f32,
}

/// `x0,x1,y0,y1`, fractions of the frame as pbrt's `cropwindow`, with
/// `0 ≤ x0 < x1 ≤ 1` and `0 ≤ y0 < y1 ≤ 1`.
pub fn crop(s: &str) -> Result<CropArg, String> {
    let v = s
        .split(',')
        .map(finite)
        .collect::<Result<Vec<f32>, String>>()?;
    let [x0, x1, y0, y1] = v[..] else {
        return Err(format!("expected x0,x1,y0,y1, got {} values", v.len()));
    };
    let in_unit = |a: f32, b: f32| (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b) && a < b;
    if !in_unit(x0, x1) || !in_unit(y0, y1) {
        return Err(format!(
            "crop window {x0},{x1},{y0},{y1} must satisfy 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1"
        ));
    }
    Ok(CropArg { x0, x1, y0, y1 })
}

/// Radius of `gaussian` without one, pixels (pbrt-v4's default Gaussian radius).
const DEFAULT_GAUSSIAN_RADIUS: f32 = 1.5;

/// `box`, `gaussian` or `gaussian:RADIUS` (RADIUS > 0, pixels).
pub fn filter(s: &str) -> Result<PixelFilter, String> {
    match s.split_once(':') {
        None if s == "box" => Ok(PixelFilter::Box),
        None if s == "gaussian" => Ok(PixelFilter::Gaussian {
            radius: DEFAULT_GAUSSIAN_RADIUS,
        }),
        Some(("gaussian", r)) => {
            let radius = finite(r)?;
            if radius > 0.0 {
                Ok(PixelFilter::Gaussian { radius })
            } else {
                Err(format!("gaussian radius `{r}` must be > 0"))
            }
        }
        _ => Err(format!("`{s}`: expected box, gaussian or gaussian:RADIUS")),
    }
}

/// Seconds > 0 (fractions allowed).
pub fn seconds(s: &str) -> Result<Duration, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number of seconds"))?;
    if v.is_finite() && v > 0.0 {
        Duration::try_from_secs_f64(v).map_err(|e| format!("`{s}`: {e}"))
    } else {
        Err(format!(
            "`{s}`: the time limit must be a positive number of seconds"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cameras() {
        assert_eq!(camera("2"), Ok(CameraSelector::Index(2)));
        assert_eq!(camera("Main"), Ok(CameraSelector::Name("Main".into())));
        assert_eq!(camera("cam-2"), Ok(CameraSelector::Name("cam-2".into())));
        assert!(camera("").is_err());
    }

    #[test]
    fn colours() {
        assert_eq!(rgb("1,2,3"), Ok(Vec3::new(1.0, 2.0, 3.0)));
        assert_eq!(rgb("0.5"), Ok(Vec3::splat(0.5)));
        assert!(rgb("1,2").is_err());
        assert!(rgb("1,-2,3").is_err());
        assert!(rgb("1,nan,3").is_err());
        assert!(rgb("a,b,c").is_err());
    }

    #[test]
    fn crops() {
        let c = crop("0,0.5,0.25,1").unwrap();
        assert_eq!((c.x0, c.x1, c.y0, c.y1), (0.0, 0.5, 0.25, 1.0));
        assert!(crop("0.5,0.5,0,1").is_err(), "empty");
        assert!(crop("0.6,0.5,0,1").is_err(), "reversed");
        assert!(crop("0,1.5,0,1").is_err(), "outside");
        assert!(crop("0,1,0").is_err(), "three values");
    }

    #[test]
    fn filters() {
        assert_eq!(filter("box"), Ok(PixelFilter::Box));
        assert_eq!(
            filter("gaussian"),
            Ok(PixelFilter::Gaussian { radius: 1.5 })
        );
        assert_eq!(
            filter("gaussian:2"),
            Ok(PixelFilter::Gaussian { radius: 2.0 })
        );
        assert!(filter("gaussian:0").is_err());
        assert!(filter("gaussian:").is_err());
        assert!(filter("mitchell").is_err());
    }

    #[test]
    fn time_limits() {
        assert_eq!(seconds("1.5"), Ok(Duration::from_millis(1500)));
        assert!(seconds("0").is_err());
        assert!(seconds("-1").is_err());
        assert!(seconds("inf").is_err());
    }
}
