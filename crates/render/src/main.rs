//! The `render` command-line tool. Usage: `render --help`; the README's
//! "Command line" section; the glue is in `cli/`.

mod cli;

/// mimalloc instead of the system allocator, without transparent huge pages
/// (the `no_thp` feature). glibc hands every large block (≥ 128 KiB, up to
/// 32 MiB once it adapts) back to the kernel on `free` and maps fresh,
/// kernel-zeroed pages for the next one, so the loader's and the BVH builder's
/// big temporaries (positions, boxes, Morton codes, PLOC's clusters, the BVH2,
/// the converter's tables: ≈ 0.4 GB for 10⁶ triangles) were each faulted in
/// anew (≈ 103 k page faults for `render info` on the 10⁶-triangle sphere,
/// 35 % of its `perf` samples); mimalloc reuses freed memory.
///
/// Measured on that sphere (2 threads, 2026-12-15, best / median): the build
/// takes 0.25 / 0.27 s against glibc's 0.26–0.27 / 0.28 s run after run, and
/// 0.25–0.28 / 0.28 s against 0.29 / 0.32 s in a fresh process after another
/// process has used and freed 1.2 GB (the VM's memory then has to be backed
/// anew, as on any machine that runs other programs). With mimalloc's default
/// huge pages the repeated build was faster still (0.21–0.22 s) but the fresh
/// one 2.3× slower (0.53–0.62 s: every 2 MiB fault zeroes a cold huge page;
/// `MIMALLOC_ALLOW_THP=0` or `MIMALLOC_ARENA_EAGER_COMMIT=0` cured it), so the
/// huge pages are off. Renders do not allocate in their inner loops: the
/// image and the instruction count are unchanged. A library user picks their
/// own allocator; this is the binary's choice. (Huge pages for the BVH
/// builder's temporaries only, as Embree advises them, were measured again
/// on 2026-12-25: ≈ 12 % faster warm, ≈ 30–40 % slower cold; `bvh-scene`'s
/// `build/ploc.rs`, "Huge pages".)
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::main()
}
