"""The accuracy curve of a match against ground truth: the share of vertices matched within a geodesic error
(relative to √area of the target), for the default recipe (shot + functional_map) and for nearest neighbours of the
same features, drawn with matplotlib.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/accuracy_curve.py            # the shipped bull pair
    ... accuracy_curve.py --source a.off --target b.off --source-truth a.vts --target-truth b.vts --out curve.png
"""
import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import twosquared as tsq  # noqa: E402

data = pathlib.Path(__file__).resolve().parent.parent / "data"
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--source", default=data / "bull_s0.off")
parser.add_argument("--target", default=data / "bull_s1.off")
parser.add_argument("--source-truth", default=data / "bull.vts", help="one-based vertex ids, one per line")
parser.add_argument("--target-truth", default=data / "bull.vts", help="the true partners of the same rows")
parser.add_argument("--out", default="accuracy_curve.png")
args = parser.parse_args()

V0, F0, _ = tsq.read_mesh(args.source)
V1, F1, _ = tsq.read_mesh(args.target)
features0, features1 = tsq.describe(V0, F0, "shot"), tsq.describe(V1, F1, "shot")
thresholds = np.linspace(0.0, 0.25, 26)
plt.figure(figsize=(5, 4))
for name, plugin in (("shot + functional_map", "functional_map"), ("shot + nearest neighbours", "nearest_neighbour")):
    matches = tsq.match(V0, F0, V1, F1, features0, features1, plugin=plugin, progress=False)
    e = tsq.metric("correspondence_error", V0=V0, F0=F0, V1=V1, F1=F1, matches=matches,
                   source_truth=args.source_truth, target_truth=args.target_truth, one_based=True,
                   thresholds=list(thresholds))
    curve = sorted((float(k[len("accuracy_at_"):]), v) for k, v in e.summary.items() if k.startswith("accuracy_at_"))
    plt.plot([t for t, _ in curve], [a for _, a in curve], label=f"{name} (mean {e['mean_error']:.4f})")
    print(f"{name}: mean geodesic error {e['mean_error']:.4f}, accuracy at 0.05: {e['accuracy_at_0.05']:.3f}")
plt.xlabel("geodesic error / √area")
plt.ylabel("share of vertices")
plt.ylim(0, 1)
plt.grid(alpha=0.3)
plt.legend(loc="lower right")
plt.tight_layout()
plt.savefig(args.out, dpi=120)
print(f"wrote {args.out}")
