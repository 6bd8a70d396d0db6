//! The `render` command-line tool. Usage: `render --help`; the README's
//! "Command line" section; the glue is in `cli/`.

mod cli;

/// mimalloc instead of the system allocator. glibc hands every large block
/// (≥ 128 KiB, up to 32 MiB once it adapts) back to the kernel on `free` and
/// maps fresh, kernel-zeroed pages for the next one, so the loader's and the
/// BVH builder's big temporary arrays (positions, boxes, Morton codes, PLOC's
/// clusters, the BVH2, the converter's tables: ≈ 0.5 GB for 10⁶ triangles)
/// were each faulted in anew; with two threads faulting at once, the faults
/// also contend in the kernel. `perf` put 35 % of `render info`'s samples on
/// the 10⁶-triangle sphere in page faults (18 % zeroing pages). mimalloc keeps
/// freed memory for reuse. Measured on that sphere, 2 threads, alternating
/// binaries, best of 8 (2026-12-15): build 0.292 → 0.223 s (PLOC alone
/// 120 → 84 ms), load without the build 0.142 → 0.096 s. Renders do not
/// allocate in their inner loops: unchanged. A library user picks their own
/// allocator; this is the binary's choice.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::main()
}
