"""Does native contact keep a spinning wheel on the ground? (issue 24; docs/mujoco.md)

    PYTHONPATH=. python scripts/bench_native_contact.py grid     # defaults, both carts (~2 min)
    PYTHONPATH=. python scripts/bench_native_contact.py sweep    # one setting at a time
    PYTHONPATH=. python scripts/bench_native_contact.py one --mu 0.2 --demand 3 \
        --set impratio=100 --set solref=0.01,1

Each row is mjtraction.engines.contactprobe.probe: constant drive demand·c·g·μ from rest,
3 s, measured over the last 2 s: contact (share of steps with both drive wheels pushing),
normal-force RMS error / m g, peak Σ|f_t| / (μ m g), the solver's cone max |f_t|/(μ f_n),
and the slip at 3 s against the injected engine's Coulomb run (relative error).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from mjtraction.engines.cartmodel import GEOM_CONTACT, NativeContact
from mjtraction.engines.contactprobe import Variant, probe, probe4

OLD = GEOM_CONTACT  # the settings before issue 24

# (label, NativeContact, Variant, dt, integrator), each one change from the defaults
SWEEP: list[tuple[str, NativeContact, Variant, float, str]] = [
    ("defaults", NativeContact(), Variant(), 1e-3, "Euler"),
    ("before issue 24", OLD, Variant(), 1e-3, "Euler"),
    ("old + solreffriction 0.3 s", dataclasses.replace(OLD, solreffriction=(0.3, 1.0)),
     Variant(), 1e-3, "Euler"),
    ("old + solreffriction 100 s", dataclasses.replace(OLD, solreffriction=(100.0, 1.0)),
     Variant(), 1e-3, "Euler"),
    ("old + ceiling 1.2", dataclasses.replace(OLD, friction_ceiling=1.2), Variant(), 1e-3,
     "Euler"),
    ("no ceiling", NativeContact(friction_ceiling=0.0), Variant(), 1e-3, "Euler"),
    ("stiff normal (solimp 0.99)", NativeContact(solimp=(0.99, 0.999, 0.001, 0.5, 2.0)),
     Variant(), 1e-3, "Euler"),
    ("solimp 0.1", NativeContact(solimp=(0.1, 0.1, 0.001, 0.5, 2.0)), Variant(), 1e-3, "Euler"),
    ("solref 0.01", NativeContact(solref=(0.01, 1.0)), Variant(), 1e-3, "Euler"),
    ("impratio 100", NativeContact(impratio=100.0), Variant(), 1e-3, "Euler"),
    ("pyramidal", NativeContact(cone="pyramidal"), Variant(), 1e-3, "Euler"),
    ("condim 4", NativeContact(condim=4), Variant(), 1e-3, "Euler"),
    ("condim 6", NativeContact(condim=6), Variant(), 1e-3, "Euler"),
    ("noslip 10", NativeContact(noslip_iterations=10), Variant(), 1e-3, "Euler"),
    ("margin 1 mm", NativeContact(margin=1e-3), Variant(), 1e-3, "Euler"),
    ("old + margin 1 mm", dataclasses.replace(OLD, margin=1e-3), Variant(), 1e-3, "Euler"),
    ("cylinder", NativeContact(), Variant(geom="cylinder"), 1e-3, "Euler"),
    ("capsule", NativeContact(), Variant(geom="capsule"), 1e-3, "Euler"),
    ("ellipsoid", NativeContact(), Variant(geom="ellipsoid"), 1e-3, "Euler"),
    ("old, cylinder", OLD, Variant(geom="cylinder"), 1e-3, "Euler"),
    ("implicitfast", NativeContact(), Variant(), 1e-3, "implicitfast"),
    ("old, implicitfast", OLD, Variant(), 1e-3, "implicitfast"),
    ("dt 0.5 ms", NativeContact(), Variant(), 5e-4, "Euler"),
    ("dt 2 ms", NativeContact(), Variant(), 2e-3, "Euler"),
    ("old, dt 0.25 ms", OLD, Variant(), 2.5e-4, "Euler"),
    ("lift armature 10 kg", NativeContact(), Variant(lift_armature=10.0), 1e-3, "Euler"),
    ("old, lift damping 20 N s/m", OLD, Variant(lift_damping=20.0), 1e-3, "Euler"),
]  # fmt: skip

HEADER = "| {} | μ | demand | contact | N rms / mg | peak f_t / μmg | cone | slip err |"


def _row(label: str, mu: float, demand: float, **kw) -> str:
    p = probe(mu, demand, **kw)
    return (
        f"| {label} | {mu:g} | {demand:g} | {100 * p.contact:.1f} % | "
        f"{100 * p.normal_rms:.1f} % | {p.peak_traction:.3f} | {p.cone:.3f} | "
        f"{p.slip_error:+.1e} |"
    )


def _print_header(first: str) -> None:
    print(HEADER.format(first))
    print("|---" * 8 + "|")


def grid(args: argparse.Namespace) -> None:
    _print_header("cart")
    for mu in (0.1, 0.2, 0.5, 1.0):
        for demand in (1.5, 3.0, 10.0):
            print(_row("one axle", mu, demand, duration=args.duration), flush=True)
    for mu in (0.1, 0.2, 0.5, 1.0):  # rear drive; cone: Σ|F| / (μ ΣN) of the driven wheels
        for demand in (1.5, 3.0, 10.0):
            p = probe4(mu, demand, duration=args.duration4, window=args.duration4 - 0.5)
            print(
                f"| four wheels | {mu:g} | {demand:g} | {100 * p.contact:.1f} % | "
                f"{100 * p.normal_rms:.1f} % | {p.peak_traction:.3f} | {p.cone:.3f} | "
                f"{p.slip_error:+.1e} | yaw {p.extra['yaw']:.0e} |",
                flush=True,
            )


def sweep(args: argparse.Namespace) -> None:
    _print_header("setting")
    for label, native, variant, dt, integ in SWEEP:
        for mu, demand in ((0.2, 3.0), (1.0, 10.0)):
            row = _row(label, mu, demand, native=native, variant=variant, dt=dt,
                       integrator=integ, duration=args.duration)  # fmt: skip
            print(row, flush=True)


def _parse_set(items: list[str]) -> dict:
    out: dict = {}
    for item in items:
        name, _, value = item.partition("=")
        nums = tuple(float(x) for x in value.split(",")) if "," in value else value
        if name in ("solref", "solimp", "solreffriction"):
            out[name] = nums if isinstance(nums, tuple) else (float(nums),)
        elif name == "cone":
            out[name] = value
        elif name in ("condim", "noslip_iterations"):
            out[name] = int(value)
        else:
            out[name] = float(value)
    return out


def one(args: argparse.Namespace) -> None:
    native = NativeContact(**_parse_set(args.set))
    _print_header("setting")
    print(_row(" ".join(args.set) or "defaults", args.mu, args.demand, native=native,
               variant=Variant(geom=args.geom), dt=args.dt, integrator=args.integrator,
               duration=args.duration))  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("grid", "sweep", "one"))
    ap.add_argument("--duration", type=float, default=3.0, help="run length [s] (window 2 s)")
    ap.add_argument(
        "--duration4",
        type=float,
        default=1.5,
        help="four-wheel run length [s] (window: all but 0.5 s); at 3 s, μ = 1 spins out",
    )
    ap.add_argument("--mu", type=float, default=0.2)
    ap.add_argument("--demand", type=float, default=3.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--integrator", default="Euler")
    ap.add_argument("--geom", default="sphere")
    ap.add_argument("--set", action="append", default=[], help="NAME=VALUE of NativeContact")
    args = ap.parse_args(argv)
    try:
        {"grid": grid, "sweep": sweep, "one": one}[args.what](args)
    except (ValueError, TypeError) as e:
        print(f"bench_native_contact: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
