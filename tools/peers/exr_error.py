#!/usr/bin/env python3
"""Error of RGB EXR renders against a reference EXR (same metric for every engine).

    /work/peers-venv/bin/python tools/peers/exr_error.py /work/peers-out/cornell-ref.exr A.exr B.exr ...

Reads the beauty RGB of each file with Mitsuba's Bitmap (so the project's
multi-layer EXRs and Mitsuba's RGB EXRs go through one reader: the layer
without a prefix, channels R, G, B) and prints one JSON line per file:
  * rmse      = sqrt(mean over pixels and channels of (x - ref)^2);
  * rel_mse   = mean of (x - ref)^2 / (ref^2 + 0.01)  (Rousselle, Knaus & Zwicker,
                "Adaptive sampling and reconstruction using greedy error
                minimization", SIGGRAPH Asia 2011; the 0.01 keeps near-black
                reference pixels from dominating);
  * mean_rgb of the image and of the reference (a bias check: equal means within
    the noise say the two renderers compute the same integral).
"""
import json
import sys


def beauty_rgb(mi, np, path):
    bmp = mi.Bitmap(path)
    names = list(bmp.struct_()) if hasattr(bmp, "struct_") else []
    arr = np.array(bmp, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    chans = [f.name for f in names] if names else ["R", "G", "B"][: arr.shape[2]]
    try:
        idx = [chans.index(c) for c in ("R", "G", "B")]
    except ValueError:
        raise SystemExit(f"{path}: no R, G, B channels among {chans}")
    return arr[:, :, idx]


def main(argv):
    if len(argv) < 2:
        raise SystemExit(__doc__)
    import mitsuba as mi
    import numpy as np
    mi.set_variant("scalar_rgb")
    ref = beauty_rgb(mi, np, argv[0])
    for path in argv[1:]:
        img = beauty_rgb(mi, np, path)
        if img.shape != ref.shape:
            print(json.dumps({"file": path, "error": f"shape {img.shape} != reference {ref.shape}"}))
            continue
        d2 = (img - ref) ** 2
        print(json.dumps({"file": path, "rmse": float(np.sqrt(d2.mean())),
                          "rel_mse": float((d2 / (ref ** 2 + 0.01)).mean()),
                          "mean_rgb": img.reshape(-1, 3).mean(axis=0).tolist(),
                          "ref_mean_rgb": ref.reshape(-1, 3).mean(axis=0).tolist(),
                          "nonfinite": int((~np.isfinite(img)).sum())}))


if __name__ == "__main__":
    main(sys.argv[1:])
