"""Train the shipped 2D blue-noise filter ``blue-d2`` against the BNOT radial spectrum.

    python scripts/train_blue_d2.py            # about 5 minutes on 2 CPU cores; rerun to resume
"""
from recipes import BNOT_SOURCE, run

RECIPE = dict(program="bn(s) + 10*separation(s, radius=0.85)", target="bnot", dim=2, n=1024, kernel="radial", init="stratified",
              iterations=12, rbfs=20, reach=[3.0], steps=600, batch=4, lr=3e-3, lr_final=3e-4, seed=0)

if __name__ == "__main__":
    run("blue-d2", RECIPE, BNOT_SOURCE)
