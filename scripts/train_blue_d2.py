"""Train the shipped 2D blue-noise filter ``blue-d2`` against the BNOT radial spectrum.

v1 (``STAGES_V1``): stage 1 learns the spectrum at N = 1024 with a Poisson-disk hinge
(``separation``) that keeps pairs apart; stage 2 fine-tunes at N = 4096, where the rare close pairs
that limit ρ_min at large N are four times as frequent per batch. Its lowest frequencies stay at
the initialisation's (a local filter cannot move them).

v2 (the default): v1's local iterations followed by the global stage (2 Gauss–Newton steps on the
modes ``|k| <= min(7, 0.25 √N)``, :mod:`e2e_apps.core.spectral`), which has no weights: nothing is
trained. (Fine-tuning the local iterations through the stage, 80 steps at N = 1024 with the lowest
shells weighted, ``FINE_TUNE`` below, kept every bar at N = 1024 but let rare close pairs back in
at N = 65536: ρ_min 0.645 on held-out seeds against v1's 0.734, so v2 keeps v1's weights.)

    python scripts/train_blue_d2.py            # v2: builds and evaluates it in seconds
    python scripts/train_blue_d2.py --v1       # the v1 recipe (about 8 minutes)
    python scripts/train_blue_d2.py --fine-tune --dry-run   # the fine-tuned alternative (about 2 minutes)
"""
import sys

from recipes import BNOT_SOURCE, add_stage, run

PROGRAM = "bn(s) + 100*separation(s, radius=0.85)"
COMMON = dict(program=PROGRAM, target="bnot", dim=2, kernel="radial", init="stratified", iterations=12,
              rbfs=20, reach=[3.0], seed=0)
STAGES_V1 = [dict(COMMON, n=1024, batch=4, steps=600, lr=3e-3, lr_final=3e-4),
             dict(COMMON, n=4096, batch=2, steps=150, lr=1e-3, lr_final=3e-4)]
FINE_TUNE = [dict(COMMON, program=PROGRAM + " + 10*bn(s, fmax=8)", start="blue-d2.v1", global_steps=2,
                  n=1024, batch=4, steps=80, lr=5e-4, lr_final=1e-4, seed=2)]

if __name__ == "__main__":
    if "--v1" in sys.argv:
        sys.argv.remove("--v1")
        run("blue-d2", STAGES_V1, BNOT_SOURCE)
    elif "--fine-tune" in sys.argv:  # the measured alternative (see above); writes nothing with --dry-run
        sys.argv.remove("--fine-tune")
        run("blue-d2", FINE_TUNE, BNOT_SOURCE, version=2)
    else:
        add_stage("blue-d2", "blue-d2.v1", dict(global_steps=2), 2)
