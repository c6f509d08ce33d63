"""Train the shipped 2D blue-noise filter ``blue-d2`` against the BNOT radial spectrum.

Stage 1 learns the spectrum at N = 1024 with a Poisson-disk hinge (``separation``) that keeps
pairs apart; stage 2 fine-tunes at N = 4096, where the rare close pairs that limit ρ_min at large N
are four times as frequent per batch.

    python scripts/train_blue_d2.py            # about 8 minutes on one CPU core; rerun to resume
"""
from recipes import BNOT_SOURCE, run

PROGRAM = "bn(s) + 100*separation(s, radius=0.85)"
COMMON = dict(program=PROGRAM, target="bnot", dim=2, kernel="radial", init="stratified", iterations=12,
              rbfs=20, reach=[3.0], seed=0)
STAGES = [dict(COMMON, n=1024, batch=4, steps=600, lr=3e-3, lr_final=3e-4),
          dict(COMMON, n=4096, batch=2, steps=150, lr=1e-3, lr_final=3e-4)]

if __name__ == "__main__":
    run("blue-d2", STAGES, BNOT_SOURCE)
