"""``kinpractice demo dmp --out DIR``: fit a joint-space DMP to a synthetic 7-DoF demonstration and plot it.

The demonstration is what a kinesthetic recording of a point-to-point arm
movement looks like: per joint a minimum-jerk transition between two
postures (radians) plus a joint-specific sine detour, at rest at both ends,
sampled at ``--rate`` Hz. The DMP (structured-exploration paper eqs. 2-5, ``--n-basis`` weights per
joint) is fitted, rolled out at the same rate, and both are drawn per joint
into a PNG. Prints the RMS reproduction error (radians, and relative to the
mean joint range) and the PNG path.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

# Two postures of a 7-DoF arm (radians), inside typical joint limits.
_START = np.array([0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0])
_END = np.array([0.6, -0.2, 0.4, -0.5, 0.3, 0.9, -0.4])


def synthetic_demonstration(duration: float = 2.0, rate_hz: float = 500.0, seed: int = 0):
    """Times (T,) in seconds and joint angles (T, 7) in radians; see the module docstring."""
    if not duration > 0:
        raise ValueError(f"duration must be positive seconds, got {duration}")
    if not rate_hz > 0:
        raise ValueError(f"rate must be positive Hz, got {rate_hz}")
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration * rate_hz)) + 1) / rate_hz
    s = t / t[-1]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    amp = rng.uniform(0.05, 0.2, 7)
    harmonics = np.arange(1, 8) % 3 + 1
    detour = amp * np.sin(np.pi * harmonics * s[:, None]) * (np.sin(np.pi * s) ** 2)[:, None]
    return t, _START + (_END - _START) * mj[:, None] + detour


def run(args: argparse.Namespace) -> int:
    from matplotlib.figure import Figure

    from kinpractice.primitives import DMP

    from kinpractice.commands._output import check_seed, output_file, output_directory

    out = Path(args.out)
    if out.suffix.lower() == ".png":
        png = output_file(out)
    else:
        png = output_directory(out) / "dmp_demo.png"
    check_seed(args.seed)
    if args.n_basis < 1:
        raise ValueError(f"--n-basis must be a positive integer, got {args.n_basis}")
    t, y = synthetic_demonstration(args.duration, args.rate, args.seed)
    dmp = DMP.fit(t, y, n_basis=args.n_basis)
    traj = dmp.rollout(dt=1.0 / args.rate, duration=t[-1])
    n = min(len(t), len(traj.t))
    err = traj.y[:n] - y[:n]
    rms = float(np.sqrt(np.mean(err**2)))
    rel = rms / float(np.ptp(y, axis=0).mean())

    fig = Figure(figsize=(8, 12))
    axes = fig.subplots(7, 1, sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, y[:, j], color="0.3", lw=2.5, label="demonstration")
        ax.plot(traj.t, traj.y[:, j], color="tab:orange", lw=1.2, ls="--", label="DMP reproduction")
        ax.set_ylabel(f"q{j + 1} [rad]")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title(f"DMP, {args.n_basis} basis functions per joint: RMS error {rms:.2e} rad ({rel:.1e} of range)")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    png.parent.mkdir(exist_ok=True)
    fig.savefig(png, dpi=100)
    print(f"rms_error_rad {rms:.6g}")
    print(f"relative_rms_error {rel:.6g}")
    print(f"plot {png}")
    return 0


def register(subparsers) -> None:
    from kinpractice.commands._output import FILE_RULE, DIRECTORY_RULE

    parser = subparsers.add_parser("demo", help="small self-contained demonstrations",
                                   description="Small self-contained demonstrations of the library.")
    demos = parser.add_subparsers(dest="demo", metavar="DEMO")
    dmp = demos.add_parser("dmp", help="fit a DMP to a synthetic 7-DoF demonstration and plot it",
                           description=__doc__.splitlines()[0])
    dmp.add_argument("--out", required=True, help=f"output folder, {DIRECTORY_RULE} (writes dmp_demo.png), or a .png "
                     f"file ({FILE_RULE})")
    dmp.add_argument("--n-basis", type=int, default=20, help="basis functions per joint (default 20, the structured-exploration paper)")
    dmp.add_argument("--duration", type=float, default=2.0, help="demonstration length in seconds (default 2)")
    dmp.add_argument("--rate", type=float, default=500.0, help="sampling rate in Hz (default 500)")
    dmp.add_argument("--seed", type=int, default=0, help="seed of the demonstration's detours (default 0)")
    dmp.set_defaults(func=run)

    def _missing(args):
        raise ValueError("choose a demo, e.g. 'kinpractice demo dmp --out DIR'")

    parser.set_defaults(func=_missing)
