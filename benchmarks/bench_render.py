"""Benchmark of the animation encoders: a 4 s scene at 25 fps and 800x600, as GIF and as MP4.

Uses a simulated JARI T1 trajectory when the simulator is available, otherwise a synthetic one
of the same kind (two cars spinning apart from an impact and sliding to rest); either way the
animation is stretched to 4 s with ``speed_factor`` so that it has 101 frames. Each format is
encoded ``--runs`` times (one-time costs such as font loading included, as in a command-line
run) and the median is reported. The last line reads ``gif_s=<median> mp4_s=<median>``.

Run: ``python benchmarks/bench_render.py [--runs 5]``
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from render import write_animation  # noqa: E402
from sim.trajectory import ImpactEvent, Trajectory  # noqa: E402
from sim.units import G  # noqa: E402
from sim.vehicle import Pose, Vehicle  # noqa: E402

SECONDS = 4.0
FPS = 25
SIZE = (800, 600)


def simulated() -> tuple[Trajectory | None, str, dict[str, Pose | None]]:
    """JARI T1 from the simulator with its measured rest poses, or ``None`` and the reason."""
    try:
        from sim.scenario import load_scenario
        from sim.world import simulate
        scenario = load_scenario(ROOT / "scenarios" / "jari_t1.toml")
        traj = simulate(scenario, speeds_kmh={"A": 40.7, "B": 40.4},
                        wheels={"A": (True,) * 4, "B": (True,) * 4})
    except Exception as e:  # the simulator may not exist yet or may fail: fall back
        return None, f"{type(e).__name__}: {e}", {}
    if not isinstance(traj, Trajectory) or traj.duration_s <= 0:
        return None, f"simulate returned {type(traj).__name__}", {}
    return traj, "simulated JARI T1", {v.id: v.rest for v in scenario.vehicles}


def _car(vid: str) -> Vehicle:
    return Vehicle(id=vid, mass=1070.0, yaw_radius_of_gyration=1.25, cg_to_front_axle=1.12,
                   wheelbase=2.55, track=1.46, length=4.40, width=1.69, front_overhang=1.00,
                   impact=Pose(0.0, 0.0, 0.0))


def synthetic(duration_s: float = 3.2, dt_s: float = 0.001) -> Trajectory:
    """Two cars leaving a right-angle impact, spinning and sliding to rest under friction."""
    t = np.arange(0.0, duration_s + dt_s / 2, dt_s)
    n = len(t)
    decel = 0.65 * G
    starts = (((0.0, -1.6, math.radians(90.0)), (-3.0, 7.5), 2.4),
              ((-0.9, 0.56, math.radians(180.0)), (-7.0, 2.6), -3.1))
    states = np.zeros((n, 2, 6))
    sliding = np.zeros((n, 2, 4), bool)
    for c, ((x0, y0, h0), (vx0, vy0), w0) in enumerate(starts):
        v0 = math.hypot(vx0, vy0)
        t_stop = v0 / decel
        tt = np.minimum(t, t_stop)
        s = v0 * tt - 0.5 * decel * tt**2  # distance along a straight line, uniform deceleration
        ux, uy = vx0 / v0, vy0 / v0
        speed = np.maximum(v0 - decel * t, 0.0)
        w_decay = np.maximum(1.0 - t / t_stop, 0.0)
        states[:, c, 0] = x0 + ux * s
        states[:, c, 1] = y0 + uy * s
        states[:, c, 2] = h0 + w0 * (tt - 0.5 * tt**2 / t_stop)
        states[:, c, 3] = ux * speed
        states[:, c, 4] = uy * speed
        states[:, c, 5] = w0 * w_decay
        sliding[:, c, :] = (speed > 0.3)[:, None]

    def impact(index: int, time_s: float, center: tuple[float, float]) -> ImpactEvent:
        return ImpactEvent(index=index, time_s=time_s, center=center, normal=(0.0, 1.0),
                           restitution_normal=0.1, restitution_tangential=-0.2,
                           impulse=(0.0, 5000.0), pre={"A": (0.0, 11.3, 0.0), "B": (-11.2, 0.0, 0.0)},
                           post={"A": (-3.0, 7.5, 2.4), "B": (-7.0, 2.6, -3.1)},
                           energy_dissipated_j=40000.0, source="scenario")

    a, b = _car("A"), _car("B")
    oa, ob = a.outline(), b.outline()
    crushed = oa.copy()
    crushed[[0, 3], 0] -= 0.35  # A's front pushed in
    left, right = ob.copy(), ob.copy()
    left[2:, 1] = 0.0   # B's left half, its side dented by 0.2 m
    left[:2, 1] -= 0.2
    right[:2, 1] = 0.0
    return Trajectory(
        ids=("A", "B"), t=t, states=states, wheel_forces=np.zeros((n, 2, 4, 2)), sliding=sliding,
        impacts=(impact(1, 0.0, (-0.3, 0.2)), impact(2, 0.35, (-2.6, 2.1))),
        outlines=((crushed,), (left, right)), original_outlines=(oa, ob),
        wheel_positions=(a.wheel_positions(), b.wheel_positions()),
        wheels_locked=((True,) * 4, (False, False, True, True)), at_rest=(True, True), dt_s=dt_s,
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the medians; return the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="encodes per format (at least 3)")
    args = ap.parse_args(argv)
    runs = max(3, args.runs)

    traj, source, measured = simulated()
    if traj is None:
        print(f"simulator not available ({source}); using a synthetic trajectory")
        traj, source = synthetic(), "synthetic"
        measured = {"A": Pose(-4.7, 5.76, 130.0), "B": Pose(-7.1, 3.46, 353.0)}
    speed_factor = SECONDS / traj.duration_s
    print(f"trajectory: {source}, {len(traj.t)} samples over {traj.duration_s:.3f} s; "
          f"speed_factor {speed_factor:.4f} -> {SECONDS:g} s at {FPS} fps, {SIZE[0]}x{SIZE[1]}")

    medians = {}
    with tempfile.TemporaryDirectory() as tmp:
        for ext in ("gif", "mp4"):
            times = []
            for _ in range(runs):
                path = Path(tmp) / f"bench.{ext}"
                t0 = time.perf_counter()
                n = write_animation(traj, path, fps=FPS, speed_factor=speed_factor, size=SIZE,
                                    measured_rest=measured, title="JARI T1", progress=False)
                times.append(time.perf_counter() - t0)
            medians[ext] = statistics.median(times)
            size_kb = path.stat().st_size / 1024
            print(f"{ext}: {n} frames, {size_kb:.0f} KiB; runs " + ", ".join(f"{x:.3f}" for x in times)
                  + f" s; median {medians[ext]:.3f} s")
    print(f"gif_s={medians['gif']:.3f} mp4_s={medians['mp4']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
