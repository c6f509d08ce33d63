"""Train the shipped projective blue-noise filter ``blue-proj-d3``: 3D blue noise (the full-dimensional
BNOT target ``bnot-powspec-radialmean-d3-n*.txt``) plus, summed over all 2D projections, the 2D BNOT
target over its dark band — the seed's "our BNOT" in higher dimensions (recipe and its limits:
``recipes.projective_stages``).

v2 (the default): v1's local iterations with a global stage before their last 3 (4 Gauss–Newton
steps of half size on the modes |k| <= min(16, 0.5 √N) of every 2D projection,
``recipes.PROJECTIVE_STAGE``); nothing to train.

    python scripts/train_blue_proj_d3.py       # v2: builds and evaluates it in seconds
    python scripts/train_blue_proj_d3.py --v1  # the v1 recipe: about 2 minutes on one CPU core; rerun to resume
"""
import sys

from recipes import PROJECTIVE_STAGE, add_stage, projection_metrics, projective_source, projective_stages, run

if __name__ == "__main__":
    if "--v1" in sys.argv:
        sys.argv.remove("--v1")
        run("blue-proj-d3", projective_stages(3, reach=2.0), projective_source(3), metrics=projection_metrics)
    else:
        add_stage("blue-proj-d3", "blue-proj-d3.v1", PROJECTIVE_STAGE, 2, before_last=3, metrics=projection_metrics)
