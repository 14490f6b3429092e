"""`bindelta predict` on real photos with hand-drawn boxes: what a library-trained model says.

    .venv/bin/python benchmarks/predict_photos.py [--checkpoint runs/transfer/M_G+] [--photos ../shared/reference/backgrounds]

The photos are SUN scenes of ../shared/reference/backgrounds (real files made elsewhere,
beside the development checkout only); the boxes and what each object shows were judged
by eye. For each: the predicted azimuth and elevation with the first hypothesis's
probability, and the second hypothesis. Writes benchmarks/results/predict_photos.{json,md}.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import write_results  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

#: (photo, category, box x1,y1,x2,y2, what it shows, judged by eye)
PHOTOS = [
    ("sun_aruegippndskcujm.jpg", "car", "283,169,350,216", "a white pickup from its front left"),
    ("sun_amyvdsxkokkyxnft.jpg", "chair", "267,180,357,300", "an upholstered armchair from its front left, from above"),
    ("sun_amyxaanrovbdsxnk.jpg", "chair", "20,98,117,245", "an office chair seen from behind"),
    ("sun_amyxaanrovbdsxnk.jpg", "chair", "117,102,211,250", "the same, the other chair"),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "runs" / "transfer" / "M_G+"))
    ap.add_argument("--photos", default=str(ROOT.parent / "shared" / "reference" / "backgrounds"))
    args = ap.parse_args()
    from bindelta.evaluate.predict import predict_image

    t0 = time.perf_counter()
    figures, rows = [], []
    for photo, category, box, shows in PHOTOS:
        r = predict_image(Path(args.photos) / photo, category, args.checkpoint, bbox=box, top_k=2)
        first, second = r["top_k"][0], r["top_k"][1]
        figures.append({"photo": photo, "category": category, "bbox": box, "shows": shows,
                        "azimuth": round(r["azimuth"], 1), "elevation": round(r["elevation"], 1),
                        "probability": round(first["probability"], 2),
                        "second": {"azimuth": round(second["azimuth"], 1), "elevation": round(second["elevation"], 1),
                                   "probability": round(second["probability"], 2)}})
        f = figures[-1]
        rows.append((f"`{photo}`, `{box}`", shows, f"{f['azimuth']}, {f['elevation']} (p {f['probability']})",
                     f"{f['second']['azimuth']}, {f['second']['elevation']}"))
        print(rows[-1])
    write_results("predict_photos", {"checkpoint": args.checkpoint, "predictions": figures}, rows,
                  ("photo, `--bbox`", "what it shows (by eye)", "predicted (azimuth, elevation), p",
                   "second hypothesis"), time.perf_counter() - t0)


if __name__ == "__main__":
    main()
