"""Train the shipped 2D step blue-noise filter ``step-d2`` (Heck et al. 2013: P = 0 below
0.55 sqrt(N), 1 above; the analytic ``step`` target of :mod:`e2e_apps.core.losses`).

    python scripts/train_step_d2.py            # about 5 minutes on one CPU core; rerun to resume
"""
from recipes import run

STAGES = [dict(program="bn(s)", target="step", dim=2, n=1024, kernel="radial", init="stratified",
               iterations=12, rbfs=20, reach=[3.0], steps=600, batch=4, lr=3e-3, lr_final=3e-4, seed=0)]

if __name__ == "__main__":
    run("step-d2", STAGES, "analytic step target (Heck, Schlömer, Deussen 2013), defined in e2e_apps.core.losses")
