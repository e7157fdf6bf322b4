"""The SDSM split depths of the sushi bar's 640x360 view (the tradeoff's camera view) for
each scheme, with the samples per cascade and the k-means objective in log depth.

    .venv/bin/python benchmarks/sdsm/splits.py
"""

from __future__ import annotations

import numpy as np

import softrice as sr
from softrice.shadows import splits as S


def main() -> None:
    frame = sr.render(sr.builtin_scene("sushi-bar"), 640, 360, shadow_filter=None)
    z = frame.gbuffer.view_depth[np.isfinite(frame.gbuffer.view_depth)]
    for m in (3, 4):
        schemes = {
            "log": S.sdsm_log_splits(z.min(), z.max(), m),
            "adaptive depth": S.sdsm_adaptive_splits(z, m).splits,
            "adaptive samples": S.sdsm_adaptive_splits(z, m, balance="samples").splits,
            "kmeans": S.sdsm_kmeans_splits(z, m).splits,
        }
        for name, splits in schemes.items():
            index = S.partition_index(z, splits)
            cost = S.kmeans_cost(np.log(z), index)
            print(f"{m} cascades, {name:16s} splits {np.round(splits, 3).tolist()} "
                  f"samples {np.bincount(index).tolist()} k-means cost {cost:.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
