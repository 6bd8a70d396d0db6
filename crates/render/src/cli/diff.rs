//! `render diff A.exr B.exr`: metrics of B − A per common layer.

use super::args::DiffArgs;
use super::exit::{Exit, Failure, require_readable};

pub fn run(args: &DiffArgs) -> Result<Exit, Failure> {
    require_readable(&args.a, "EXR")?;
    require_readable(&args.b, "EXR")?;
    let a = render::read_exr(&args.a)?;
    let b = render::read_exr(&args.b)?;
    let metrics = render::diff_films(&a, &b)?;
    super::metrics::print(&metrics, args.json);
    Ok(Exit::Success)
}
