//! Prints the statistics of a scene: `cargo run -p bvh-scene --example scene_info -- FILE`.
use bvh_scene::{LoadOptions, Scene};

fn main() {
    for arg in std::env::args().skip(1) {
        match Scene::load(std::path::Path::new(&arg), &LoadOptions::default()) {
            Ok(s) => println!("{arg}: {:#?}", s.stats),
            Err(e) => println!("{arg}: error: {e}"),
        }
    }
}
