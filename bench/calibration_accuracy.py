"""Calibration results against the true simulated parameters, over several plants.

    python -m aharobot.bench.calibration_accuracy [--joint elbow] [--more]

SIMULATED: each plant is the default STS3215 model with the overrides printed; the
"true" breakaway is each servo's static friction in PWM, the true dead band its gap.
"""

from __future__ import annotations

import argparse
import time

from aharobot.units import RAD_PER_COUNT

from .calibrate import run_calibration
from .session import Session, SimSetup

PLANTS = {
    "default": SimSetup(),
    "flip 9, seed 3, gap 1.2 deg": SimSetup(flip_servos=(9,), seed=3, backlash_deg=1.2),
    "seed 1, gap 0.7 deg, friction x0.85": SimSetup(seed=1, backlash_deg=0.7, friction_scale=0.85),
    "flip 10 11, seed 5, friction x1.2": SimSetup(flip_servos=(10, 11), seed=5, friction_scale=1.2),
}


# Plants the procedure was not tuned on.
MORE_PLANTS = {
    "seed 7": SimSetup(seed=7),
    "seed 11, friction x0.9": SimSetup(seed=11, friction_scale=0.9),
    "seed 13, friction x1.1, gap 1.1 deg": SimSetup(seed=13, friction_scale=1.1, backlash_deg=1.1),
    "seed 21": SimSetup(seed=21),
    "seed 33, friction x1.3": SimSetup(seed=33, friction_scale=1.3),
}


def measure(name: str, setup: SimSetup, joint: str) -> None:
    t0 = time.perf_counter()
    with Session.sim(setup) as session:
        result = run_calibration(session, joint)
        plant = session.sil.sim.plant
        params = setup.params()
        print(f"\n{name}: {setup.label()}  ({time.perf_counter() - t0:.1f} s wall)")
        print("  servo  mount found/true  dead band found/true (counts)  breakaway true (PWM)")
        breakaways = []
        for r in result.motors:
            i = plant.index(r.servo_id)
            gap = plant.gap_rad[i] / RAD_PER_COUNT
            b = params.torque_to_pwm(params.friction.static_Nm * plant.friction_scale[i])
            breakaways.append(b)
            band = r.dead_band_mean_counts
            band_text = f"{band:5.1f}" if band is not None else "  n/a"
            print(
                f"  {r.servo_id:5d}  {r.mount:+d}/{int(plant.mount[i]):+d}"
                f"            {band_text} / {gap:5.2f}                  {b:5.1f}"
            )
        b_min = min(breakaways)
        print(
            f"  u_s {result.u_s} (breakaway samples {result.breakaway_pwm}); smallest "
            f"servo breakaway {b_min:.1f}: u_s = {result.u_s / b_min:.2f} of it"
        )
        trials = ", ".join(f"{u}: {pp:.0f}" for u, pp in result.bias_trials)
        print(f"  u_b {result.u_b} (trials, u_b: limit cycle p-p counts: {trials})")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--joint", default="elbow")
    p.add_argument("--more", action="store_true", help="also five plants it was not tuned on")
    a = p.parse_args()
    plants = {**PLANTS, **MORE_PLANTS} if a.more else PLANTS
    for name, setup in plants.items():
        measure(name, setup, a.joint)


if __name__ == "__main__":
    main()
