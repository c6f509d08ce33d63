"""Train the shipped projective blue-noise filter ``blue-proj-d5``: 5D blue noise (the full-dimensional
BNOT target ``bnot-powspec-radialmean-d5-n*.txt``) plus, summed over all 2D projections, the 2D BNOT
target over its dark band — the seed's "our BNOT" in higher dimensions (recipe and its limits:
``recipes.projective_stages``).

v2 (the default): v1's local iterations with a global stage before their last 3 (4 Gauss–Newton
steps of half size on the modes |k| <= min(16, 0.5 √N) of every 2D projection,
``recipes.PROJECTIVE_STAGE``); nothing to train.

    python scripts/train_blue_proj_d5.py       # v2: builds and evaluates it in seconds
    python scripts/train_blue_proj_d5.py --v1  # the v1 recipe: about 2 minutes on one CPU core; rerun to resume
"""
import sys

from recipes import PROJECTIVE_STAGE, add_stage, projection_metrics, projective_source, projective_stages, run

if __name__ == "__main__":
    if "--v1" in sys.argv:
        sys.argv.remove("--v1")
        run("blue-proj-d5", projective_stages(5, reach=1.6), projective_source(5), metrics=projection_metrics)
    else:
        add_stage("blue-proj-d5", "blue-proj-d5.v1", PROJECTIVE_STAGE, 2, before_last=3, metrics=projection_metrics)
