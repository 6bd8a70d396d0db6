//! BVH construction: PLOC (our [`ploc`], every pass parallel, the same tree as
//! obvhs' `PlocBuilder`; obvhs' own builder for the presets with spatial
//! pre-splits or 128-bit Morton codes) and reinsertion ([`reinsert`]: obvhs'
//! optimizer, the same tree, with less work around the searches), then
//! the CWBVH or collapsed BVH2 layout. The builders are the ones of obvhs'
//! `build_cwbvh_from_tris` / `build_bvh2_from_tris`, minus their debug-build
//! validation passes (which cost more than the build itself on 10⁶ triangles),
//! with padded primitive boxes, and with our own BVH2 → wide BVH conversion
//! ([`convert`]: obvhs' dynamic program in less memory and in parallel, the
//! wide layout of `bvh.rs` written in place, no intermediate CWBVH).
//!
//! # Where the time goes (issue 5: "build no slower than Embree")
//!
//! Measured 2026-12-14 on the 2-vCPU machine shared with other sessions' compiles
//! (1-minute load 4–5, so every figure is ±15 %), `render info` on the generated
//! 1,048,576-triangle sphere (`/work/peers-out/sphere-1m.glb`), obvhs' Medium
//! preset, phases timed with temporary `Instant`s:
//!
//! | phase | before | now |
//! |---|---|---|
//! | boxes + padding | 5 ms + in PLOC | parallel, ~5 ms |
//! | PLOC (Morton sort, merge passes; obvhs) | 310–380 ms | 270–350 ms (search distance 6, see `params`) |
//! | reinsertion, ratio 0.05 (obvhs, parallel) | 110 ms | 110 ms |
//! | BVH2 → CWBVH: allocation / DP / emission | 46 / 120 / 172 ms | 1 / 95 / 190 ms |
//!
//! obvhs' converter spends 46 ms just filling its 117 MB decision table (2·10⁶
//! nodes × 7 × 8 B of fresh pages; page faults were ~15 % of the build's
//! profile) and runs single-threaded; [`convert`] keeps 8 B per node and forks
//! both passes. On this loaded machine the second core barely helps (with load
//! 4–5, 2 rayon threads were no faster than 1, sometimes slower), so the wins
//! measured here are the serial ones.
//!
//! Back to back at load 5.4 (best of 3): sphere-1m ours 1.04 s (was 1.23 s)
//! against Embree 4.4's 0.65 s (1.6×; was 1.9×); bunny (69 k) 0.047 s against
//! 0.026 s (unchanged). Quiet-machine Embree: 0.344 s for sphere-1m. The target
//! is still missed: what is left is mostly obvhs' PLOC (serial merge loop,
//! ~300 ms floor even at search distance 1) and the tree walks of the conversion
//! (memory-latency bound: the reinserted BVH2 is not in depth-first order).
//!
//! Later the same day, on a quiet machine (load 1.4–1.8), with leaves of up to
//! 4, children kept as found (no octant assignment), no 8-bit boxes in the
//! production emission and the wide arrays written in parallel (ms, 3 runs):
//! PLOC 190–215, reinsertion 75–93, cost pass 47–68, emission 64–89, slot
//! triangles (parallel) 17–19, wide layout (parallel) 29–63; `render info`
//! 0.44–0.51 s against Embree's 0.27–0.36 s in the same minutes (bunny
//! 0.027–0.033 s against 0.015–0.017 s). The cost pass is ≈ 220 instructions per
//! BVH2 node (the 28 slot combinations of the dynamic program); obvhs' PLOC and
//! reinsertion are 60 % of the time.
//!
//! 2026-12-15: our own PLOC ([`ploc`]) replaces obvhs' for every preset without
//! pre-splits. Same tree, node for node (tested), so the same SAH, the same
//! hits (`render rays` hit files byte-identical) and the same traversal; what
//! changes is that every pass is parallel (obvhs merges and compacts serially)
//! and that it moves 32-byte clusters instead of 48-byte nodes. On the sphere
//! the medium preset runs 99 passes over Σ 3.08 M clusters (the first five,
//! at distance 1, over 2.5 M of them). Measured with the machine at load 5
//! (other sessions compiling, so the second core mostly busy; ms, best of 8,
//! the 1.05 M-triangle grid of the tests, PLOC only):
//!
//! | PLOC | 1 thread | 2 threads | instructions (callgrind, 320 k boxes) |
//! |---|---|---|---|
//! | obvhs `PlocBuilder` | 281–312 | 295–307 | 236 M |
//! | ours | 185–252 | 222–258 | 268 M (307 M before the carried distance-1 cost and the `Vec4` clusters) |
//!
//! (More instructions but less time: the serial merge loop's stores and page
//! faults are what obvhs waits on.) `render info` on the sphere, alternating
//! the two builders, best of 5 at load 5: 0.836 s against 0.888 s with obvhs'
//! PLOC; at load 2.7, 0.487–0.586 s against 0.633–0.735 s (4 pairs).
//! `tools/peers/build_presets.py --presets medium --meshes sphere-1m,bunny
//! --repeat 3 --embree` (best of 3, Embree read right before ours): at load
//! 5.0 sphere-1m 0.843 s against Embree's 0.607 s (1.39×), bunny 0.035 s
//! against 0.038 s; at load 3.0 0.510 s against 0.396 s (1.29×), bunny 0.026 s
//! against 0.025 s; at load 4.0 (first version of [`ploc`]) 0.353 s against
//! 0.185 s (1.9×). All `check`s ok; rays/s within the noise of the rows above
//! (the trees are the same). The target is still missed on the sphere: not
//! re-measured on a quiet machine; besides PLOC, obvhs' reinsertion (75–93 ms
//! quiet, above), the conversion and `bvh.rs`' layout are left as they were.
//! Tried and dropped: an LSD radix sort of the Morton codes (8-bit
//! digits, stable) took 67 ms against 44 ms for rayon's sort (1 thread);
//! transparent huge pages for the 96 MB node array (glibc's
//! `glibc.malloc.hugetlb=1`) made the merge passes 4× slower here (the faults
//! of 2 MiB pages on this loaded machine). Reinsertion at batch ratio 0.03
//! instead of 0.05 (best of 3): 87 → 69 ms on the sphere for N + 0.3 T +0.37 %
//! (bunny +0.02 %): not equal quality, so Medium keeps 0.05.
//!
//! 2026-12-15, later: the conversion emits the wide layout directly. Before,
//! it wrote obvhs' `CwBvh` (80-byte nodes, growing vectors, per-subtree
//! arrays spliced together) plus our per-node `Children` (208 bytes), then
//! `bvh.rs` walked those to list the leaves, gathered the slot triangles, and
//! built the leaves and `WideNode`s, each pass into fresh memory. Now the
//! bottom-up pass also counts what each of its choices emits (wide nodes,
//! one-triangle leaves, packets: three 32-bit lanes of a `u128`, one
//! addition per split), so every output array is allocated once at its final
//! size and the top levels of the emission fork into disjoint parts of them;
//! nodes, leaves and slot triangles are written once, in place. Same tree,
//! same slots (`render rays` hit files byte-identical on the sphere and the
//! bunny; the test `wide_emission_is_the_cwbvh_emission` compares it with the
//! CWBVH emission, kept for the tests). Phases on the sphere, 4 alternating
//! runs at load 6 (ms; the second core mostly taken by other sessions'
//! compiles):
//!
//! | before | cost pass | emission | slot triangles | leaves + nodes | sum |
//! |---|---|---|---|---|---|
//! | | 106–133 | 147–159 | 45–53 | 53–84 | 356–400 |
//! | **now** | **cost pass** | **fill** (fresh pages, parallel) | **emission** (+ slots, leaves) | | |
//! | | 107–124 | 33–63 | 127–140 | | 290–310 |
//!
//! `render info`, old and new binaries alternating at load 3 (build s): sphere
//! best of 8 0.581 → 0.549, median 0.602 → 0.567; bunny best of 10 0.034 →
//! 0.028, median 0.047 → 0.041. `build_presets.py --presets medium --repeat 5
//! --embree` in the same minutes: Embree 0.347–0.446 s on the sphere, 0.025 s
//! on the bunny, so the target is still missed (≈ 1.3–1.5×); all `check`s ok.
//!
//! Callgrind, bunny, 1 thread, the whole `render info`: 206.3 M instructions
//! before, 207.6 M now (the counts cost ~70 instructions per BVH2 node in the
//! cost pass, +10 M; copies and memsets −9 M); 219.1 M with the counts as
//! three `u32`s recomputed for all seven choices. What is left: PLOC (~40 %),
//! obvhs' reinsertion (~20 %), and the two walks over the 2·10⁶ BVH2 nodes
//! (cost pass, emission: memory-latency bound, the reinserted BVH2 is not in
//! depth-first order). The fill writes every output array once before the
//! emission overwrites it (safe code needs initialised slices to split):
//! calloc'd buffers (`bytemuck::Zeroable` on `Single`, `Tri4`, `SoaTriangle`,
//! `WideNode`) would fault the pages in during the emission instead and skip
//! one ~100 MB write.
//!
//! 2026-12-15, session 6 (phases with temporary `Instant`s, 2 threads, the
//! sphere; `perf` first): 35 % of `render info`'s samples were page faults,
//! 18 % the kernel zeroing pages, because glibc returns every large block to
//! the kernel on `free`. The binary now uses mimalloc (without huge pages:
//! `crates/render/src/main.rs` has the measurements). Tried here: calloc'd
//! (`Zeroable`) output arrays instead of the fill, as proposed above. Rust's
//! system allocator serves `alloc_zeroed` with an alignment above 16 (our
//! 32- and 64-byte leaves and nodes) by `posix_memalign` and a serial
//! `memset`, so the "fill" grew from 18–29 to 29 ms; with mimalloc it was
//! 16 ms either way: dropped. Kept: the closed-form dynamic program for two
//! leaf children (`convert.rs`), the exact tree depth from PLOC (`ploc.rs`),
//! the parallel padding, and the build on a pool worker (`bvh.rs`). Phases
//! then (ms, quiet minutes, best of 5): boxes, padding and Morton codes 20,
//! sort 17, clusters 5, merge passes 40, reinsertion 57, cost pass 30, fill
//! 11, emission 33 (with mimalloc's huge pages, measured before they were
//! turned off); the committed binary builds in 0.25–0.26 s against 0.26–0.29 s
//! before (warm, best of 8–10), while
//! Embree took 0.15–0.17 s in the same minutes (`tools/peers/build_vs_embree.py`).
//!
//! 2026-12-15, reinsertion ported ([`reinsert`]: obvhs' optimizer, the same
//! tree node for node, tested against it on the bunny, a 55 k-triangle mesh,
//! a 108 k one where `rdst`'s sort is unstable, and 1–64 triangles, at every
//! ratio the presets use). obvhs' order of equal keys matters: a stable sort
//! of the candidates or of the moves changes the tree, so both sorts are
//! obvhs' own (`rdst`, rayon's pdqsort); the gains are the reused search
//! stacks, the `touched` flags cleared one by one and the parallel candidate
//! costs. Phases on the sphere (ms, 2 threads, same binary alternating with
//! obvhs' optimizer, 10 rounds each, best / median):
//!
//! | reinsertion | load 2.3 | load 4.0 |
//! |---|---|---|
//! | obvhs | 67 / 72 | 108 / 119 |
//! | ours | 59 / 64 | 93 / 103 |
//!
//! (ours at load 2.3: parent links 11, candidates 11 — mostly `rdst` —,
//! searches 44, sort of the moves 1, applying them 3.) `render info` on the
//! sphere, old and new binaries alternating, 10 rounds at load 2.5: build
//! best 0.273 → 0.267 s, median 0.287 → 0.280 s. Callgrind, bunny, 1 thread,
//! the whole `render info`: 200.8 M → 199.8 M instructions; the reinsertion
//! itself 40.9 M (obvhs) against 41.3 M: the time saved is memory traffic
//! (a 1.5 KB stack zero-filled per search, 16 × 2 MB of flags cleared), not
//! instructions. `render rays` hit files byte-identical (bunny and sphere,
//! primary and random), node counts unchanged (69,143 and 4,614). Tried and
//! dropped: the passes on a 32-byte copy of the nodes (`reinsert.rs` says
//! why). Batch ratio of Medium (not changed; CWBVH SAH as in the table
//! below; sphere build s and random Mrays/s, 1 thread, best / median of 5
//! alternating at load 2.9–3.5):
//!
//! | ratio | sphere N + 0.3 T | bunny N + 0.3 T | sphere build s | sphere random Mrays/s |
//! |---|---|---|---|---|
//! | 0.05 | 15.713 | 9.865 | 0.269 / 0.291 | 2.08 / 1.93 |
//! | 0.03 | 15.771 (+0.37 %) | 9.866 (+0.02 %) | 0.246 / 0.257 | 2.13 / 1.92 |
//! | 0.02 | 15.788 (+0.47 %) | 9.937 (+0.73 %) | 0.239 / 0.256 | 2.12 / 1.88 |
//!
//! 2026-12-24, the BVH2's order and fresh memory (sphere, 2 threads, phases
//! with temporary `Instant`s, alternating rounds; the machine was slower
//! than in its quiet minutes, which measured 0.24 s: read the rows against
//! each other). The binned-SAH builder of branch `binned` showed the
//! conversion at 52 instead of 89 ms on a BVH2 in depth-first order (a node's two children adjacent, then
//! the left subtree, then the right). Three ways of handing the conversion
//! the reinserted tree in that order were built and measured; each gave the
//! same wide BVH (the last one: `render rays` hit files byte-identical on the
//! sphere), and each made the build slower (ms; build s best / median):
//!
//! | variant | extra pass | cost pass | emission | build s |
//! |---|---|---|---|---|
//! | as now (6 rounds) | – | 63–77 | 70–97 | 0.405 / 0.425 |
//! | count walk, then a parallel copy into a fresh array (6) | 97–109 | 35–45 | 58–71 | 0.469 / 0.497 |
//! | sizes from the cost pass, copy with the decisions in the nodes' meta words, then the emission (6) | 81–91 | 58–71 | 52–67 | 0.496 / 0.526 |
//! | as now (5 more rounds) | – | 62–72 | 68–124 | 0.365 / 0.421 |
//! | the cost pass writes the copy (no sizes needed: each task takes blocks of 128 nodes from one array) (5) | – | 101–112 | 55–63 | 0.409 / 0.448 |
//!
//! The order does what was promised (cost pass −45 %, emission −15–20 %),
//! but every copy writes ≈ 100 MB the process has not touched, and a page
//! fault here costs ≈ 3.3 µs (`perf stat`, `render info`: 85.7 k faults, 0.28 s
//! of system time, against 97.5 k and 97.8 k with the first and last variant):
//! ≈ 80 ms of CPU for the copy's pages, more than the walks save. What could
//! still pay is a copy into memory already faulted in (PLOC's two cluster
//! buffers, 64 MB, hold 32-byte nodes: a pair per cache line), not tried.
//! Kept instead, the same tree (hit files byte-identical on the sphere and the
//! bunny, primary and random; Cornell box `path` and `direct` images
//! bit-identical): [`ploc`] frees the boxes before its second cluster buffer,
//! which then takes their pages (85.7 k → 80.9 k faults), and writes the parent
//! links during its merges, so that the reinsertion does not compute them
//! (reinsertion 73 → 64 ms, PLOC 136 → 141 ms, medians of 6); the converter's
//! 16 MB decision table is initialised in parallel (4.4–5.9 → 0.4–2.8 ms);
//! and the conversion's walks prefetch both cache lines of the pairs they
//! read next (`convert.rs`: cost pass median 45 → 41 ms). `render info`, old
//! and new binaries alternating, 10 rounds at load 1.6–1.8 before the
//! prefetches: build best 0.296 → 0.295 s, median 0.358 → 0.346 s; with them,
//! 20 rounds at load 1.5–1.9: best 0.228 → 0.213 s, median 0.260 → 0.238 s,
//! the new binary faster in 18 of the 20 pairs (median difference −15 ms);
//! 20 more minutes later, the machine slower again: best 0.250 → 0.246 s,
//! median 0.347 → 0.333 s, faster in 17 of 20 (−19 ms); page faults
//! 86.4 k → 80.9 k (`perf stat -r 5`). The machine drifted between a 0.24 s
//! and a 0.40 s state within minutes, so `tools/peers/build_vs_embree.py`,
//! which runs one binary's builds as a block, did not separate the two
//! (`--mode warm`, 6 rounds, four blocks alternating old and new: new
//! 0.372 / 0.400 and 0.346 / 0.368 s, old 0.264 / 0.312 and 0.292 / 0.331 s,
//! with Embree's 0.167–0.252 / 0.271–0.373 s in the same blocks; `--mode
//! cold`: new 0.247 / 0.271 against Embree's 0.231 / 0.245, old 0.242 / 0.291
//! against 0.202 / 0.233, the old binary's block partly overlapping another
//! measurement). Only alternating single builds see the 5 %.
//!
//! 2026-12-25, the same trees throughout (the tests compare them with obvhs'
//! node for node; `render rays` hit files byte-identical on the bunny, the
//! sphere and the Cornell box, primary and random rays). Phases on the sphere
//! before (2 threads, temporary `Instant`s, quiet minutes): PLOC 96–104 ms
//! (41.3 k page faults), reinsertion 42–48, conversion 81–94 (cost pass ≈ 35,
//! emission ≈ 45, ≈ 1 k faults: its arrays reuse PLOC's freed clusters).
//! - The BVH2 in 32-byte nodes ([`tree`]), written by PLOC, read and
//!   rewritten by the reinsertion, read by the conversion: each sibling pair
//!   in one cache line, the node array 64 MB instead of 96 MB; PLOC's faults
//!   41.3 k → 33.1 k (the whole `render info` 80.9 k → 72.7 k). The phases
//!   moved little (8 and 10 alternating rounds, best: PLOC 128 → 114 ms,
//!   reinsertion 63 → 56, conversion 115 → 99, in the machine's slow state).
//! - The conversion's cost pass below `PAR_DEPTH` lists each subtree breadth
//!   first, prefetching as it lists, then costs it in reverse (a depth-first
//!   walk waited for each pair in series; `perf annotate`: 41 % of the pass's
//!   samples on the load of a child pair): best / median 39.4 / 47.8 →
//!   33.7 / 37.9 ms (8 rounds), 46.3 / 60.3 → 41.6 / 49.8 (12, slow state).
//!   The emission gathers a wide node's leaf primitives before it writes any
//!   leaf, prefetching their triangles (33 % of its samples were on the
//!   triangle loads: the soup is in input order): 43.2 / 47.8 → 38.9 /
//!   40.8 ms.
//! - PLOC reads the padded boxes from the triangles when it needs them
//!   (`ploc::PaddedTriangles`) instead of writing a 32 MB array first, and
//!   its searches run in AVX lanes (helper-29, `ploc.rs`: the distance-6
//!   search 234.6 M → 17.4 M instructions, the whole `render info` −8.4 %).
//! - Tried and dropped: the reinsertion's searches interleaved, 8 or 3 per
//!   thread round-robin with each pushed node prefetched (as the ray walks
//!   of `bvh.rs`): slower, best 67 → 83 ms (8) and 50 → 57 ms (3); the
//!   searches are compute-bound (callgrind: 362 M instructions, ≈ 1,460 per
//!   search), and switching between them costs more than the misses it hides.
//!
//! `render info` build_seconds, the session's first binary against the last,
//! 16 alternating rounds (the machine in its slow state): best 255 → 224 ms,
//! median 312 → 260 ms, the new one faster in 13 of 16 (median difference
//! −33 ms); `tools/peers/build_vs_embree.py --mode warm --rounds 6`, four
//! blocks of the last binary against Embree in the same minutes: 1.15–1.55×
//! best to best, 1.04–1.16× median to median (the first binary's two blocks:
//! 1.14× / 1.12× and 1.87× / 1.66×); `--mode cold`: 1.47× / 1.12×, bunny
//! 0.99× / 1.14×. Still missed best to best. 20 more alternating rounds at
//! 02:21: best 217 → 179 ms, median 267 → 234 ms (14 of 20; bunny 18.1 →
//! 16.6 / 22.5 → 18.7 ms, 19 of 20); `render bench` (in process, best of 3):
//! the 1,002,528-triangle generated mesh 0.195 → 0.143 s, 4 M 1.09 → 0.805 s.
//! In a quiet minute (02:36, `build_vs_embree.py --mode warm --rounds 8`):
//! sphere 0.170 / 0.183 s against Embree's 0.133 / 0.157 s (1.28× / 1.16×),
//! bunny 1.00× / 1.02×; the first binary next: 1.31× / 1.13×, bunny 1.40× /
//! 1.26×. Also tried then: prefetching both split children's pairs in
//! `children` and the grandchildren in `primitives` (emission 34.3 / 36.3 →
//! 33.2 / 35.2 ms, then 31.9 / 35.7 → 32.4 / 34.2: within the noise, not kept).
//!
//! 2026-12-25, later (the same trees: `render rays` hit files byte-identical
//! on all six ray sets, the obvhs node-for-node tests pass): the reinsertion's
//! search no longer pushes children its pops would discard and visits the
//! second child without a push, with two half areas per node in two SIMD
//! lanes (helper-30, [`reinsert`]: 700.6 M → 463.2 M instructions for the
//! 248,308 searches, 2 threads 38.0 / 44.1 → 31.5 / 37.6 ms); the emission
//! prefetches the BVH2 below its forks breadth first and the cost pass's
//! second sweep one node ahead (helper-31, [`convert`]: emission CPU
//! 63.2 / 67.2 → 52.5 / 55.0 ms on 2 threads); PLOC's leaf gather prefetches
//! the triangles in Morton order ([`ploc`]). Huge pages for PLOC's buffers
//! were measured and not kept (`ploc.rs`, "Huge pages": ≈ 12 % faster warm,
//! 30–40 % slower cold). `render info` build_seconds, the session's first
//! binary against the last, 20 alternating rounds on a quiet host: best
//! 183.8 → 169.2 ms, median 229.8 → 210.8 ms (16 of 20, −26.5 ms); bunny
//! 13.2 → 12.4 / 16.6 → 14.2 ms (19 of 20). `build_vs_embree.py --rounds 8`
//! (04:45–04:47, load ≈ 1): sphere warm 1.29× / 1.05×, 1.05× / 0.83×,
//! 1.07× / 1.08× (ours 0.161–0.179 s best, Embree 0.138–0.157 s), cold
//! 0.85× / 1.17×; bunny warm 1.00× / 1.00×, 0.97× / 0.97×, 0.90× / 0.94×,
//! cold 1.26× / 1.20×. The sphere still misses best to best, by 5–29 %.
//!
//! 2026-12-25, third session (phases on the sphere, 2 threads, temporary
//! `Instant`s and `/proc/self/stat` fault counts, quiet host): `Medium`'s
//! reinsertion runs at batch ratio 0.03 ([`MEDIUM_REINSERTION_RATIO`]: the
//! same traversal work, 40 % less reinsertion; `render rays` checks 0 bad
//! against Embree on all six sets); PLOC keeps its Morton codes and cluster
//! lists in the node array's free slots (helper-32, [`ploc`], "the node array
//! as scratch": PLOC's faults 33.1 k → 19.2 k, the same trees) and takes the
//! union of its boxes from the padding's pass. Phases now: PLOC 63–80 ms
//! (codes 10–12, sort 15–18, leaf gather 11–15, merge passes 26–32),
//! reinsertion 17–24 (was 31–44), conversion 62–91 (cost pass 32–34,
//! emission 31–33, and the fill of its output arrays 4–24 ms: the huge pages
//! `bvh.rs` advises for the traversal cost 3–5 ms each when the host must
//! back them anew). `render info` build_seconds against the previous
//! session's last binary, alternating (06:28, load ≈ 1.2): sphere best
//! 211.6 → 177.1 ms, median 250.1 → 215.0 ms (15 of 16 faster, median paired
//! difference −38.8 ms); bunny 15.5 → 14.7 / 18.3 → 15.7 ms (19 of 20).
//! `build_vs_embree.py --rounds 8` (06:29–06:48, load 0.6–1.5), eight warm
//! blocks, best to best / median to median: sphere 0.92× / 0.66×, 1.32× /
//! 0.95×, 1.05× / 0.84×, 1.13× / 0.93×, 0.97× / 0.87×, 1.02× / 0.86×, 1.14×
//! / 0.87×, 0.81× / 0.72× (ours 0.159–0.250 s best, Embree 0.153–0.307 s:
//! the host slowed in the last two); bunny 1.17× / 1.09×, 1.01× / 0.85×,
//! 1.02× / 1.06×, 0.93× / 0.94×, 0.95× / 0.94×, 0.88× / 0.89×, 0.87× /
//! 0.87×, 0.99× / 0.90×; cold (6 rounds) sphere 0.93× / 1.06×, 0.77× /
//! 0.91×, 0.80× / 0.76×, bunny 0.93× / 0.90×, 1.07× / 0.98×, 0.92× / 0.96×.
//! Median to median the sphere now builds faster than Embree in every warm
//! block; best to best it is at parity within the host's noise (4 of 8
//! blocks above 1.05×).
//!
//! 2026-12-25, fourth session: the conversion's cost pass counts in 21-bit
//! lanes of a `u64` below 2²¹ primitives (`convert::NarrowCounts`: its
//! per-node record 160 → 96 bytes; the sphere's pass 501 → 451 M
//! instructions, L1 misses 8.16 → 6.27 M; 37.9 / 47.2 → 36.1 / 40.3 ms best /
//! median, 10 alternating rounds). The same trees (`narrow_counts_emit_the_same_tree`).
//! Whole builds against the session's first binary (08:37, 16 alternating
//! rounds): sphere 165.6 → 165.4 ms best, 200.3 → 194.9 ms median; against
//! Embree, three warm blocks of 8 (08:39–08:41): 0.87× / 0.66×, 0.96× / 0.62×,
//! 1.12× / 0.87× best to best / median to median; cold 0.68× / 0.56×.
//!
//! # Presets: build time against tree quality
//!
//! Rays/s of `render rays` cannot separate presets on this machine (the same
//! binary and rays vary 2× between runs), so quality is compared by the CWBVH's
//! SAH (Σ child box area / root area: `N` over internal children, `T` over
//! primitives; cost ≈ N + 0.3 T, the converter's own weights), deterministic:
//!
//! | mesh | PLOC distance / threshold / reinsertion | N | T | build s (load ~5) |
//! |---|---|---|---|---|
//! | sphere-1m | 14 / 3 / 0.05 (obvhs Medium) | 14.99 | 6.40 | 1.02–1.12 |
//! | sphere-1m | 6 / 3 / 0.05 | 15.07 | 6.41 | 1.13–1.26 |
//! | sphere-1m | **6 / 5 / 0.05 (our Medium)** | 14.90 | 6.50 | 0.91 |
//! | sphere-1m | 6 / 4 / 0.03 | 15.00 | 6.47 | 0.93–0.95 |
//! | sphere-1m | 14 / 3 / 0.03 | 15.01 | 6.40 | 1.07–1.09 |
//! | sphere-1m | 2 / 0 / 0.05 | 15.15 | 6.42 | 1.05–1.08 |
//! | bunny | 14 / 3 / 0.05 (obvhs Medium) | 9.46 | 4.69 | 0.050–0.064 |
//! | bunny | **6 / 5 / 0.05 (our Medium)** | 9.46 | 4.75 | 0.036–0.059 |
//! | bunny | 6 / 3 / 0.05 | 9.39 | 4.71 | 0.045–0.050 |
//!
//! The obvhs presets (N, T): sphere-1m Fastest (16.99, 5.15; leaves of 1),
//! VeryFast (15.47, 6.48), Fast (15.03, 6.45), Medium (14.99, 6.40), Slow (14.86,
//! 6.44); bunny Fastest (10.86, 3.62), VeryFast (9.82, 4.73), Fast (9.50, 4.73),
//! Medium (9.46, 4.69), Slow (9.31, 4.72). Past VeryFast the SAH moves by < 1 %
//! while the build time doubles per step, so Medium keeps obvhs' reinsertion and
//! takes the cheaper PLOC search (its N + 0.3 T is 0.4 % below obvhs' Medium on
//! the sphere, 0.2 % above on the bunny). `tools/peers/build_presets.py` prints
//! build s and rays/s per preset next to Embree's build; its run with this file
//! (load 3.5–5.5, best of 3, 1 thread, all `check`s ok; the rays/s are within the
//! machine's noise of each other):
//!
//! | mesh | preset | build s | Embree build s | primary Mrays/s | random Mrays/s |
//! |---|---|---|---|---|---|
//! | bunny | Fastest | 0.037 | 0.017 | 8.98 | 2.57 |
//! | bunny | VeryFast | 0.033 | 0.017 | 10.12 | 3.19 |
//! | bunny | Fast | 0.035 | 0.017 | 10.03 | 3.17 |
//! | bunny | Medium | 0.034 | 0.017 | 10.17 | 3.22 |
//! | bunny | Slow | 0.053 | 0.017 | 10.14 | 3.20 |
//! | bunny | VerySlow | 0.102 | 0.017 | 10.56 | 3.41 |
//! | sphere-1m | Fastest | 0.660 | 0.409 | 6.51 | 0.68 |
//! | sphere-1m | VeryFast | 0.674 | 0.409 | 5.06 | 0.50 |
//! | sphere-1m | Fast | 1.089 | 0.409 | 4.92 | 0.56 |
//! | sphere-1m | Medium | 1.127 | 0.409 | 4.83 | 0.57 |
//! | sphere-1m | Slow | 2.422 | 0.409 | 4.81 | 0.53 |
//! | sphere-1m | VerySlow | 5.391 | 0.409 | 4.93 | 0.52 |
//!
//! (The sphere rows were taken while the load rose from 3.5 to 5.5: read the
//! build column top to bottom as an upper bound; Fastest's leaves of one
//! triangle make its tree 13 % costlier by SAH yet it traced fastest here.)

use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, leaf_collapser::collapse},
    ploc::{PlocBuilder, PlocSearchDistance, SortPrecision},
    splits::split_aabbs_preset,
    triangle::Triangle,
};
use rayon::iter::{IntoParallelRefIterator, IntoParallelRefMutIterator, ParallelIterator};

use crate::BuildPreset;

mod ploc;
mod reinsert;
mod tree;

use tree::Tree;

pub(crate) use convert::{Child, Wide};

/// The obvhs presets, except `Medium` (the default): obvhs' `medium_build` with
/// PLOC search distance 6 instead of 14 and distance 1 for the first 5 merge
/// passes instead of 3 (see the module doc: ~10 % less build time on 10⁶
/// triangles, CWBVH SAH within 0.4 % of obvhs' Medium on both test meshes),
/// and reinsertion batch ratio [`MEDIUM_REINSERTION_RATIO`] instead of 0.05.
pub(crate) fn params(preset: BuildPreset) -> BvhBuildParams {
    match preset {
        BuildPreset::Fastest => BvhBuildParams::fastest_build(),
        BuildPreset::VeryFast => BvhBuildParams::very_fast_build(),
        BuildPreset::Fast => BvhBuildParams::fast_build(),
        BuildPreset::Medium => BvhBuildParams {
            ploc_search_distance: PlocSearchDistance::Low,
            search_depth_threshold: 5,
            reinsertion_batch_ratio: MEDIUM_REINSERTION_RATIO,
            ..BvhBuildParams::medium_build()
        },
        BuildPreset::Slow => BvhBuildParams::slow_build(),
        BuildPreset::VerySlow => BvhBuildParams::very_slow_build(),
    }
}

/// The reinsertion's batch ratio in `Medium`: the reinsertion searches a new
/// place for this fraction of the BVH2's nodes (the costliest first), so its
/// time is about proportional to it (2026-12-25, the sphere, 2 threads, a
/// loaded host, 8 alternating rounds, best / median ms: 0.05 59.0 / 69.8,
/// 0.04 49.0 / 54.5, 0.03 31.2 / 37.7, 0.02 21.0 / 22.7; quiet, 0.05 took
/// 31–44 ms of a ≈ 170 ms build). 0.03 against obvhs' 0.05: the CWBVH SAH
/// (N + 0.3 T, module doc) +0.37 % on the sphere, +0.02 % on the bunny
/// (0.02: +0.48 %, +0.74 %; 0.01: +0.98 %, +1.4 %; none: +5.3 %, +3.5 %),
/// and the instructions of tracing `render rays`' ray sets (callgrind, the
/// tracing only, 1 thread) moved by less than the SAH: sphere random
/// 1,734.4 M → 1,739.9 M (+0.32 %), primary 875.6 M → 867.0 M (−0.98 %);
/// bunny random 307.6 M → 306.6 M (−0.33 %), primary 195.8 M → 195.0 M
/// (−0.36 %) (0.02: +0.66 %, +0.27 % on the bunny). Earlier sessions kept
/// 0.05 on the SAH alone (module doc); measured in traversal work, 0.03 is
/// the same tree quality for 40 % less reinsertion.
const MEDIUM_REINSERTION_RATIO: f32 = 0.03;

/// Padding of every primitive box. obvhs' slab test rounds in both directions, so
/// a ray grazing a box that is flat along an axis (an axis-aligned wall: zero
/// thickness) can miss it by one rounding — the brute-force test found such a
/// ray in the Cornell box. Each slab distance `(b − o)·(1/d)` is off by at most
/// about `ulp(b) + ulp(o) + 2u·|b − o|` in units of `|1/d|` (u = 2⁻²⁴), i.e. below
/// `4u·(C + D)` with `C` the largest coordinate magnitude and `D` the scene
/// diagonal. Padding boxes by twice that, `8u·(C + D)`, puts the true hit point
/// strictly inside every slab by more than the rounding error. Scale-aware: it
/// grows with the coordinates, as the error does. The boxes are those of
/// `triangles`, reduced as computed (none stored).
fn box_padding(triangles: &[Triangle]) -> f32 {
    padding_of(&bounds_of(triangles))
}

/// The box of all `triangles` (of their boxes: the same bits).
fn bounds_of(triangles: &[Triangle]) -> Aabb {
    triangles
        .par_iter()
        .map(Triangle::aabb)
        .reduce(Aabb::empty, |a, b| a.union(&b))
}

/// [`box_padding`] of triangles whose bounds are `bounds`.
fn padding_of(bounds: &Aabb) -> f32 {
    let c = bounds.min.abs().max(bounds.max.abs()).max_element();
    let d = bounds.diagonal().length();
    let u = f32::EPSILON / 2.0;
    8.0 * u * (c + d)
}

/// PLOC's boxes of `triangles`: each padded by [`box_padding`], their union
/// from one pass over the triangles.
fn padded_triangles(triangles: &[Triangle]) -> ploc::PaddedTriangles<'_> {
    let bounds = bounds_of(triangles);
    ploc::PaddedTriangles::new(triangles, &bounds, padding_of(&bounds))
}

/// In parallel: a read and a write of every box (32 MB for 10⁶ triangles),
/// which ran on one thread before (not timed on its own).
fn pad_all(aabbs: &mut [Aabb], pad: f32) {
    aabbs
        .par_iter_mut()
        .for_each(|aabb| *aabb = ploc::padded(aabb, pad));
}

/// Which PLOC builds the tree of the presets without pre-splits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ploc {
    /// [`ploc::build`]: every pass parallel.
    Ours,
    /// obvhs' `PlocBuilder`: the same tree (tests compare them).
    #[cfg(test)]
    Obvhs,
}

/// Which reinsertion optimizer improves the PLOC tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Reinsert {
    /// [`reinsert::optimize`]: no per-search allocation, fewer serial passes.
    Ours,
    /// obvhs' `ReinsertionOptimizer`: the same tree (tests compare them).
    #[cfg(test)]
    Obvhs,
}

/// Reinsertion of `bvh` at batch ratio `ratio` with obvhs' ratio sequence.
fn reinsert_with(bvh: &mut Tree, ratio: f32, which: Reinsert) {
    match which {
        Reinsert::Ours => reinsert::optimize(bvh, ratio),
        #[cfg(test)]
        Reinsert::Obvhs => {
            let mut theirs = bvh.to_obvhs();
            obvhs::bvh2::reinsertion::ReinsertionOptimizer::default().run(&mut theirs, ratio, None);
            *bvh = Tree::from_obvhs(&theirs);
        }
    }
}

/// PLOC + reinsertion: the binary tree both layouts start from.
fn ploc_bvh2(triangles: &[Triangle], config: &BvhBuildParams) -> Tree {
    ploc_bvh2_with(triangles, config, Ploc::Ours)
}

fn ploc_bvh2_with(triangles: &[Triangle], config: &BvhBuildParams, which: Ploc) -> Tree {
    let mut bvh2 = ploc_only(triangles, config, which);
    reinsert_with(&mut bvh2, config.reinsertion_batch_ratio, Reinsert::Ours);
    bvh2
}

/// The PLOC tree (with pre-splits if `config` asks), before reinsertion.
fn ploc_only(triangles: &[Triangle], config: &BvhBuildParams, which: Ploc) -> Tree {
    if !config.pre_split
        && matches!(config.sort_precision, SortPrecision::U64)
        && which == Ploc::Ours
    {
        // obvhs' tree, node for node, with every pass parallel, from boxes
        // computed as read.
        let boxes = padded_triangles(triangles);
        return ploc::build(
            &boxes,
            config.ploc_search_distance,
            config.search_depth_threshold,
            config.reinsertion_batch_ratio > 0.0,
        );
    }
    let mut aabbs: Vec<Aabb> = triangles.par_iter().map(Triangle::aabb).collect();
    let pad = box_padding(triangles);
    if config.pre_split {
        let (mut largest_half_area, mut avg_area) = (0.0f32, 0.0f32);
        for aabb in &aabbs {
            let half_area = aabb.half_area();
            largest_half_area = half_area.max(largest_half_area);
            avg_area += half_area;
        }
        let mut indices: Vec<u32> = (0..triangles.len() as u32).collect();
        avg_area /= triangles.len().max(1) as f32;
        split_aabbs_preset(
            &mut aabbs,
            &mut indices,
            triangles,
            avg_area,
            largest_half_area,
        );
        pad_all(&mut aabbs, pad);
        Tree::from_obvhs(&PlocBuilder::with_capacity(aabbs.len()).build(
            config.ploc_search_distance,
            &aabbs,
            indices,
            config.sort_precision,
            config.search_depth_threshold,
        ))
    } else {
        pad_all(&mut aabbs, pad);
        Tree::from_obvhs(&PlocBuilder::with_capacity(triangles.len()).build(
            config.ploc_search_distance,
            &aabbs,
            (0..triangles.len() as u32).collect(),
            config.sort_precision,
            config.search_depth_threshold,
        ))
    }
}

/// The most primitives in a wide BVH leaf: one 4-wide packet (`Tri4`).
///
/// The CWBVH node's 3-bit unary count stops at 3; the conversion
/// (`build/convert.rs`) emits our leaves directly, so leaves of 4 need no
/// count there. Measured against 3 (`render rays`, best of 5, one thread, same minute, load ~2.3): the 10⁶-triangle sphere's nodes fall
/// from 98,833 to 69,143 and its memory by 3 %; random rays +13–15 % (1.20–1.24
/// → 1.38–1.39 Mrays/s), primary +6 %; bunny random +17 % (4.34–4.37 →
/// 5.08), primary +1.5 %; the instructions per ray fell by only 1–2 %
/// (callgrind), so the gain is fewer cache misses in a smaller tree.
const MAX_LEAF: u32 = 4;

/// The wide BVH (a CWBVH, Ylitie et al. 2017, with exact boxes: see `bvh.rs`)
/// of `triangles`, leaves of at most [`MAX_LEAF`] primitives.
pub(crate) fn wide(triangles: &[Triangle], preset: BuildPreset) -> Wide {
    let config = params(preset);
    let bvh2 = ploc_bvh2(triangles, &config);
    convert::bvh2_to_wide(
        &bvh2,
        triangles,
        config.max_prims_per_leaf.clamp(1, MAX_LEAF),
        convert::LeafCost::PACKET,
    )
}

/// The binary BVH of `triangles` with leaves collapsed by SAH.
pub(crate) fn bvh2(triangles: &[Triangle], preset: BuildPreset) -> Bvh2 {
    bvh2_with(triangles, preset, Reinsert::Ours)
}

fn bvh2_with(triangles: &[Triangle], preset: BuildPreset, which: Reinsert) -> Bvh2 {
    let config = params(preset);
    let mut tree = ploc_only(triangles, &config, Ploc::Ours);
    reinsert_with(&mut tree, config.reinsertion_batch_ratio, which);
    // obvhs' leaf collapser works on its own layout: this path (the binary
    // layout, not the default) pays two copies of the tree for it.
    let mut bvh2 = tree.to_obvhs();
    drop(tree);
    collapse(
        &mut bvh2,
        config.max_prims_per_leaf.clamp(1, 255),
        config.collapse_traversal_cost,
    );
    let ratio =
        config.reinsertion_batch_ratio * config.post_collapse_reinsertion_batch_ratio_multiplier;
    if ratio > 0.0 {
        let mut tree = Tree::from_obvhs(&bvh2);
        reinsert_with(&mut tree, ratio, which);
        bvh2 = tree.to_obvhs();
    }
    bvh2.uses_spatial_splits = config.pre_split;
    bvh2.nodes.shrink_to_fit();
    bvh2
}

mod convert;

#[cfg(test)]
mod tests {
    use glam::Vec3A;
    use obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh;

    use super::convert::cwbvh::{self, Converted, Emission, PRIM_COST};
    use super::*;

    /// The Stanford bunny's triangles, or `None` (with the reason printed)
    /// when the assets are absent (`$RENDER_ASSETS`, else `../shared/assets`).
    pub(super) fn bunny() -> Option<Vec<Triangle>> {
        let dir = std::env::var_os("RENDER_ASSETS")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| {
                std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets")
            });
        let path = dir.join("gltf/stanford/bunny.glb");
        if !path.is_file() {
            eprintln!("skipping: {} not found (set RENDER_ASSETS)", path.display());
            return None;
        }
        let loaded = crate::load::load(&path, &crate::LoadOptions::default()).unwrap();
        let p = &loaded.geometry.positions;
        Some(
            loaded
                .geometry
                .triangles
                .iter()
                .map(|r| {
                    let v = |i: usize| Vec3A::from(p[r.vertices[i] as usize]);
                    Triangle {
                        v0: v(0),
                        v1: v(1),
                        v2: v(2),
                    }
                })
                .collect(),
        )
    }

    /// The padded union PLOC reads ([`padded_triangles`]) is the union of the
    /// padded boxes, bit for bit, also where the padding rounds (a mesh far
    /// from the origin, on both sides of it) and for the bunny.
    #[test]
    fn padded_bounds_are_the_union_of_padded_boxes() {
        use super::ploc::Boxes;
        let base = mesh(40, 500);
        let mut meshes = vec![base.clone()];
        for offset in [Vec3A::new(-1e3, 3.7e4, -0.1), Vec3A::splat(-12345.678)] {
            let moved = base.iter().map(|t| Triangle {
                v0: t.v0 * 3.3 + offset,
                v1: t.v1 * 3.3 + offset,
                v2: t.v2 * 3.3 + offset,
            });
            meshes.push(moved.collect());
        }
        meshes.extend(bunny());
        for tris in &meshes {
            let boxes = padded_triangles(tris);
            assert!(boxes.pad > 0.0);
            let union = (0..tris.len())
                .map(|i| boxes.get(i))
                .fold(Aabb::empty(), |a, b| a.union(&b));
            let bits = |b: Aabb| [b.min.to_array(), b.max.to_array()].map(|v| v.map(f32::to_bits));
            assert_eq!(bits(boxes.bounds()), bits(union));
        }
    }

    /// A bumpy grid of 2·n² triangles plus `soup` random ones (fixed LCG seed):
    /// coherent surface and overlapping clutter.
    pub(super) fn mesh(n: usize, soup: usize) -> Vec<Triangle> {
        let h = |x: f32, z: f32| 0.2 * (7.0 * x).sin() * (5.0 * z).cos();
        let p = |i: usize, j: usize| {
            let (x, z) = (i as f32 / n as f32, j as f32 / n as f32);
            Vec3A::new(x, h(x, z), z)
        };
        let mut tris = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let (a, b, c, d) = (p(i, j), p(i + 1, j), p(i, j + 1), p(i + 1, j + 1));
                tris.push(Triangle {
                    v0: a,
                    v1: b,
                    v2: c,
                });
                tris.push(Triangle {
                    v0: b,
                    v1: d,
                    v2: c,
                });
            }
        }
        let mut s = 7u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        for _ in 0..soup {
            let o = Vec3A::new(r(), r(), r());
            let mut v = || o + 0.1 * Vec3A::new(r() - 0.5, r() - 0.5, r() - 0.5);
            tris.push(Triangle {
                v0: v(),
                v1: v(),
                v2: v(),
            });
        }
        tris
    }

    /// The exact child boxes sit inside the CWBVH's quantized ones, at most two
    /// grid steps (the node's `e`) inside each plane, and exactly the empty
    /// slots are empty: they are the boxes the quantization rounded outward.
    /// The leaf ranges of [`Children::leaves`] are the CWBVH's own (its count
    /// saturating at 3).
    fn exact_boxes_inside_quantized(c: &Converted) {
        assert_eq!(c.children.len(), c.cwbvh.nodes.len());
        for (n, children) in c.cwbvh.nodes.iter().zip(&c.children) {
            let (p, e) = (n.p, n.compute_extent());
            for (k, b) in children.boxes.iter().enumerate() {
                let (offset, count) = children.leaves[k];
                if n.is_leaf(k) && !n.is_child_empty(k) {
                    // The CWBVH's count saturates at 3 (leaves of 4).
                    let (first, len) = n.child_primitives(k);
                    assert_eq!(
                        (first, len),
                        (n.primitive_base_idx + offset as u32, count.min(3) as u32)
                    );
                } else {
                    assert_eq!((offset, count), (0, 0));
                }
                if n.is_child_empty(k) {
                    assert!(b.min.x > b.max.x, "slot {k} empty but its box is not");
                    continue;
                }
                let q = [
                    [n.child_min_x[k], n.child_min_y[k], n.child_min_z[k]],
                    [n.child_max_x[k], n.child_max_y[k], n.child_max_z[k]],
                ];
                for a in 0..3 {
                    let lo = p[a] as f64 + e[a] as f64 * q[0][a] as f64;
                    let hi = p[a] as f64 + e[a] as f64 * q[1][a] as f64;
                    let (bl, bh) = (b.min[a] as f64, b.max[a] as f64);
                    let step = 2.0 * e[a] as f64;
                    assert!(lo <= bl && bl - lo <= step, "axis {a}: {lo} vs min {bl}");
                    assert!(hi >= bh && hi - bh <= step, "axis {a}: {hi} vs max {bh}");
                }
            }
        }
    }

    /// Our converter reproduces obvhs' `bvh2_to_cwbvh` exactly (nodes, quantized
    /// boxes, child order, primitive order) for every leaf size, with and without
    /// pre-splits, on meshes big enough for the parallel passes to fork and on
    /// the degenerate sizes 1–3.
    #[test]
    fn matches_obvhs_converter() {
        for tris in [mesh(90, 3000), mesh(1, 1), mesh(0, 1), mesh(0, 3)] {
            for preset in [BuildPreset::Fastest, BuildPreset::Medium, BuildPreset::Slow] {
                let bvh2 = ploc_bvh2(&tris, &params(preset));
                for max_prims in 1..=3 {
                    let converted = cwbvh::bvh2_to_cwbvh(
                        &bvh2,
                        max_prims,
                        convert::LeafCost::PerPrimitive(PRIM_COST),
                        Emission::Cwbvh,
                    );
                    exact_boxes_inside_quantized(&converted);
                    let ours = converted.cwbvh;
                    let theirs = bvh2_to_cwbvh(&bvh2.to_obvhs(), max_prims, true, false);
                    let what = format!("{} tris, {preset:?}, ≤ {max_prims}", tris.len());
                    assert_eq!(ours.nodes.len(), theirs.nodes.len(), "{what}");
                    assert!(ours.nodes == theirs.nodes, "{what}: nodes differ");
                    assert_eq!(ours.primitive_indices, theirs.primitive_indices, "{what}");
                    assert_eq!(ours.total_aabb, theirs.total_aabb, "{what}");
                    assert_eq!(ours.uses_spatial_splits, theirs.uses_spatial_splits);
                }
            }
        }
        let empty = cwbvh::bvh2_to_cwbvh(
            &Tree::default(),
            3,
            convert::LeafCost::PACKET,
            Emission::Wide,
        );
        assert!(empty.cwbvh.nodes.is_empty() && empty.cwbvh.primitive_indices.is_empty());
        assert!(empty.children.is_empty());
    }

    /// The wide layout, emitted in place from the counts of the bottom-up
    /// pass, is the tree of the CWBVH emission (itself obvhs' tree but for the
    /// child order and quantization, `matches_obvhs_converter`): the same nodes
    /// at the same indices, the same exact child boxes, the same inner
    /// children, the same slots (`prims`) and leaves; every leaf referenced
    /// once; the leaves' triangles those of `prims`. On meshes big enough for the
    /// emission to fork, with and without pre-splits, every leaf size, and on
    /// the degenerate sizes 0–3.
    #[test]
    fn wide_emission_is_the_cwbvh_emission() {
        for tris in [
            mesh(90, 3000),
            mesh(1, 1),
            mesh(0, 1),
            mesh(0, 3),
            Vec::new(),
        ] {
            for preset in [BuildPreset::Fastest, BuildPreset::Medium, BuildPreset::Slow] {
                let bvh2 = ploc_bvh2(&tris, &params(preset));
                for max_prims in 1..=MAX_LEAF {
                    let what = format!("{} tris, {preset:?}, ≤ {max_prims}", tris.len());
                    let leaf_cost = convert::LeafCost::PACKET;
                    let wide = convert::bvh2_to_wide(&bvh2, &tris, max_prims, leaf_cost);
                    let c = cwbvh::bvh2_to_cwbvh(&bvh2, max_prims, leaf_cost, Emission::Wide);
                    same_as_cwbvh(&wide, &c, &tris, &what);
                }
            }
        }
    }

    /// The bottom-up pass counts the same in [`convert::NarrowCounts`] (what
    /// meshes below 2²¹ triangles use) as in full-width `Counts`: the same
    /// arrays, node for node, leaf for leaf.
    #[test]
    fn narrow_counts_emit_the_same_tree() {
        let key = |w: &Wide| {
            let nodes: Vec<_> = (0..w.nodes.len())
                .map(|j| (0..8).map(|k| w.nodes[j].child(k)).collect::<Vec<_>>())
                .collect();
            let singles: Vec<_> = w.singles.iter().map(|s| format!("{s:?}")).collect();
            let packets: Vec<_> = w.packets.iter().map(|p| format!("{p:?}")).collect();
            (nodes, singles, packets, w.prims.clone(), w.depth)
        };
        let mut meshes = vec![mesh(90, 3000), mesh(1, 1), mesh(0, 3)];
        meshes.extend(bunny());
        for tris in &meshes {
            for preset in [BuildPreset::Fastest, BuildPreset::Medium] {
                let bvh2 = ploc_bvh2(tris, &params(preset));
                for max_prims in [1, MAX_LEAF] {
                    let leaf_cost = convert::LeafCost::PACKET;
                    let narrow = convert::convert_with(&bvh2, tris, max_prims, leaf_cost, true);
                    let full = convert::convert_with(&bvh2, tris, max_prims, leaf_cost, false);
                    let what = format!("{} tris, {preset:?}, ≤ {max_prims}", tris.len());
                    assert!(key(&narrow) == key(&full), "{what}");
                    assert!(!narrow.nodes.is_empty(), "{what}");
                }
            }
        }
    }

    fn same_as_cwbvh(wide: &Wide, c: &Converted, tris: &[Triangle], what: &str) {
        assert_eq!(wide.prims, c.cwbvh.primitive_indices, "{what}: slots");
        assert_eq!(wide.nodes.len(), c.cwbvh.nodes.len(), "{what}: nodes");
        let (mut singles, mut packets) = (0, 0);
        let mut depth = vec![0; wide.nodes.len()];
        if let Some(d) = depth.first_mut() {
            *d = 1;
        }
        for (j, (n, children)) in c.cwbvh.nodes.iter().zip(&c.children).enumerate() {
            for k in 0..8 {
                let (lo, hi, child) = wide.nodes[j].child(k);
                let (offset, count) = children.leaves[k];
                let first = n.primitive_base_idx + offset as u32;
                match child {
                    Child::Empty => {
                        assert!(n.is_child_empty(k), "{what}: node {j} child {k}");
                        continue;
                    }
                    Child::Node(i) => {
                        assert!(!n.is_leaf(k) && !n.is_child_empty(k), "{what}");
                        assert_eq!(i, n.child_node_index(k), "{what}: node {j} child {k}");
                        depth[i as usize] = depth[j] + 1;
                    }
                    Child::Single(i) => {
                        assert_eq!(count, 1, "{what}: node {j} child {k}");
                        assert_eq!(wide.singles[i as usize].first, first, "{what}");
                        singles += 1;
                    }
                    Child::Packet(i) => {
                        let p = &wide.packets[i as usize];
                        assert_eq!((p.first, p.count), (first, count as u32), "{what}");
                        packets += 1;
                    }
                }
                let b = &children.boxes[k];
                assert_eq!(lo.map(f32::to_bits), b.min.to_array().map(f32::to_bits));
                assert_eq!(hi.map(f32::to_bits), b.max.to_array().map(f32::to_bits));
            }
        }
        // Each leaf once: as many references as leaves, each to its own
        // (consecutive leaves start at increasing slots).
        assert_eq!((singles, packets), (wide.singles.len(), wide.packets.len()));
        assert!(wide.singles.windows(2).all(|w| w[0].first < w[1].first));
        assert!(wide.packets.windows(2).all(|w| w[0].first < w[1].first));
        assert_eq!(
            wide.depth,
            depth.iter().copied().max().unwrap_or(1),
            "{what}"
        );
        // Each leaf holds its slots' triangles, the input triangles of `prims`.
        let slots: Vec<_> = wide
            .prims
            .iter()
            .map(|&p| {
                let t = &tris[p as usize];
                crate::triangle::SoaTriangle::new([t.v0, t.v1, t.v2])
            })
            .collect();
        for s in &wide.singles {
            let expected = &slots[s.first as usize];
            assert_eq!(format!("{:?}", s.tri), format!("{expected:?}"), "{what}");
        }
        for p in &wide.packets {
            let (first, count) = (p.first as usize, p.count as usize);
            let expected = crate::triangle::Tri4::new(&slots[first..first + count], p.first);
            assert_eq!(format!("{p:?}"), format!("{expected:?}"), "{what}");
        }
    }

    /// Leaves of 4 (beyond the CWBVH's 3-bit count): the leaves' slot ranges
    /// tile the slots exactly, in order, every triangle once, each leaf inside
    /// its box; and leaves of 4 do occur.
    #[test]
    fn leaves_of_four_tile_the_primitives() {
        let tris = mesh(90, 3000);
        let w = wide(&tris, BuildPreset::Medium);
        let mut ranges = Vec::new();
        for n in &w.nodes {
            for k in 0..8 {
                let (lo, hi, child) = n.child(k);
                let (first, count) = match child {
                    Child::Empty | Child::Node(_) => continue,
                    Child::Single(i) => (w.singles[i as usize].first, 1),
                    Child::Packet(i) => (w.packets[i as usize].first, w.packets[i as usize].count),
                };
                assert!((1..=MAX_LEAF).contains(&count));
                let (lo, hi) = (Vec3A::from(lo), Vec3A::from(hi));
                for &i in &w.prims[first as usize..(first + count) as usize] {
                    let t = tris[i as usize].aabb();
                    assert!(lo.cmple(t.min).all() && t.max.cmple(hi).all());
                }
                ranges.push((first as usize, count as usize));
            }
        }
        ranges.sort_unstable();
        let mut next = 0;
        for &(first, count) in &ranges {
            assert_eq!(first, next, "leaf ranges leave a gap or overlap");
            next += count;
        }
        assert_eq!(next, tris.len());
        let mut seen = w.prims.clone();
        seen.sort_unstable();
        assert!(seen.iter().copied().eq(0..tris.len() as u32));
        assert!(ranges.iter().any(|&(_, n)| n == 4), "no leaf of 4");
    }
}

#[cfg(test)]
mod ploc_tests {

    use glam::Vec3A;

    use super::tests::mesh;
    use super::*;

    /// The wide BVH's SAH of the module doc: (N, T) = (Σ internal child box
    /// half areas, Σ leaf child half area × primitives), both over the root's.
    fn sah(w: &Wide) -> (f64, f64) {
        let half_area = |lo: [f32; 3], hi: [f32; 3]| {
            Aabb::new(Vec3A::from(lo), Vec3A::from(hi)).half_area() as f64
        };
        let mut root = Aabb::empty();
        for k in 0..8 {
            if let (lo, hi, Child::Node(_) | Child::Single(_) | Child::Packet(_)) =
                w.nodes[0].child(k)
            {
                root = root.union(&Aabb::new(Vec3A::from(lo), Vec3A::from(hi)));
            }
        }
        let (mut n, mut t) = (0.0, 0.0);
        for node in &w.nodes {
            for k in 0..8 {
                let (lo, hi, child) = node.child(k);
                match child {
                    Child::Empty => {}
                    Child::Node(_) => n += half_area(lo, hi),
                    Child::Single(_) => t += half_area(lo, hi),
                    Child::Packet(i) => t += half_area(lo, hi) * w.packets[i as usize].count as f64,
                }
            }
        }
        let root = root.half_area() as f64;
        (n / root, t / root)
    }

    fn wide_with(tris: &[Triangle], preset: BuildPreset, which: Ploc) -> Wide {
        let config = params(preset);
        convert::bvh2_to_wide(
            &ploc_bvh2_with(tris, &config, which),
            tris,
            config.max_prims_per_leaf.clamp(1, MAX_LEAF),
            convert::LeafCost::PACKET,
        )
    }

    /// `a` and `b` are the same wide BVH, bit for bit.
    fn same(a: &Wide, b: &Wide, what: &str) {
        let bits = |w: &Wide| {
            let nodes: Vec<_> = w
                .nodes
                .iter()
                .flat_map(|n| (0..8).map(|k| n.child(k)))
                .map(|(lo, hi, child)| (lo.map(f32::to_bits), hi.map(f32::to_bits), child))
                .collect();
            nodes
        };
        assert!(bits(a) == bits(b), "{what}: nodes differ");
        assert_eq!(a.prims, b.prims, "{what}");
        assert_eq!(a.depth, b.depth, "{what}");
        // The leaves hold f32s only, printed exactly by Debug.
        let text = |w: &Wide| format!("{:?} {:?}", w.singles, w.packets);
        assert!(text(a) == text(b), "{what}: leaves differ");
    }

    /// The whole build (our PLOC, obvhs' reinsertion, our conversion) gives the
    /// same wide BVH, bit for bit, with 1 and 3 rayon threads (the renderer
    /// promises the same image for any thread count), and the same as with
    /// obvhs' PLOC: hence the same SAH (printed for the module doc). 220 k
    /// triangles: every parallel path of the builder forks.
    #[test]
    fn same_tree_for_any_thread_count_and_as_obvhs_ploc() {
        let tris = mesh(300, 40_000);
        let pool = |t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
        };
        let one = pool(1).install(|| wide_with(&tris, BuildPreset::Medium, Ploc::Ours));
        let three = pool(3).install(|| wide_with(&tris, BuildPreset::Medium, Ploc::Ours));
        same(&one, &three, "1 vs 3 threads");
        let bvh2_one =
            pool(1).install(|| ploc_bvh2(&tris, &params(BuildPreset::Medium)).to_obvhs());
        let bvh2_three =
            pool(3).install(|| ploc_bvh2(&tris, &params(BuildPreset::Medium)).to_obvhs());
        assert_eq!(bvh2_one.nodes.len(), bvh2_three.nodes.len());
        for (a, b) in bvh2_one.nodes.iter().zip(&bvh2_three.nodes) {
            assert_eq!(
                ploc::tests::bits(a),
                ploc::tests::bits(b),
                "BVH2, 1 vs 3 threads"
            );
        }
        for preset in [BuildPreset::Fastest, BuildPreset::Fast, BuildPreset::Medium] {
            let theirs = wide_with(&tris, preset, Ploc::Obvhs);
            let ours = wide_with(&tris, preset, Ploc::Ours);
            same(&ours, &theirs, &format!("{preset:?}: ours vs obvhs' PLOC"));
            eprintln!("{preset:?} mesh(300, 40000): (N, T) = {:?}", sah(&ours));
        }
    }

    /// The same on the Stanford bunny (69 k triangles), if the assets exist.
    #[test]
    fn bunny_same_tree_as_obvhs_ploc() {
        let Some(tris) = super::tests::bunny() else {
            return;
        };
        let ours = wide_with(&tris, BuildPreset::Medium, Ploc::Ours);
        let theirs = wide_with(&tris, BuildPreset::Medium, Ploc::Obvhs);
        same(&ours, &theirs, "bunny");
        eprintln!("Medium bunny: (N, T) = {:?}", sah(&ours));
    }
}
