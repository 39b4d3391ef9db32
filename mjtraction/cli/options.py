"""What every command shares: the case options and the usage error (exit status 2)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mjtraction.case import Case
from mjtraction.engines import ENGINES
from mjtraction.friction import FRICTION_MODELS
from mjtraction.studies.cluster import CONNECT_TIMEOUT, WORKER_TIMEOUT

__all__ = [
    "UsageError",
    "add_case_options",
    "add_scheduler_options",
    "case_and_options",
    "check_scheduler_options",
    "given_options",
    "vehicle_options",
]

# The case options a Case does not show (the engine, the vehicle) or always holds (the step,
# the run length): an analysis learns from given_options whether the command line set them.
RUN_OPTIONS = (
    "engine",
    "contact",
    "physics-dt",
    "dt",
    "vehicle",
    "drive",
    "step",
    "duration",
    "output-dt",
)


class UsageError(Exception):
    """Bad input found after parsing; reported with exit status 2."""


# --------------------------------------------------------------------------- shared options
def add_case_options(p: argparse.ArgumentParser, *, duration: float) -> None:
    g = p.add_argument_group("plant and engine")
    g.add_argument(
        "--engine",
        default="analytic",
        metavar="ENGINE",
        help="analytic: eqs. (15)-(17) with SciPy; mujoco: the MJCF cart; or an engine "
        "plug-in's name or module:Name (docs/extending.md) (default: %(default)s)",
    )
    g.add_argument(
        "--contact",
        choices=("injected", "native"),
        default=None,
        help="mujoco only: 'injected' (default) applies --friction through a passive "
        "callback; 'native' uses MuJoCo's contact friction (mu from --g-mu-max) "
        "and refuses --friction",
    )
    g.add_argument(
        "--c",
        type=float,
        default=1.0,
        metavar="C",
        help="inertia ratio c = 1 + m r²/J, >= 1 (default: %(default)s)",
    )
    g.add_argument(
        "--g-mu-max",
        type=float,
        default=1.0,
        metavar="A",
        help="friction-limited acceleration g·μmax [m/s²] (default: %(default)s)",
    )
    g.add_argument(
        "--u-max",
        type=float,
        default=None,
        metavar="U",
        help="saturation |u| <= U of the drive u = rτ/J [m/s²] (default: none)",
    )
    g = p.add_argument_group("models (SPEC = name or name:key=value,...)")
    g.add_argument(
        "--friction",
        default=None,
        metavar="SPEC",
        help=f"plant friction: {', '.join(FRICTION_MODELS.known())}, a plug-in or module:Name; "
        "every SPEC takes scale "
        "(× g·μmax); soft-coulomb takes sharpness (default: coulomb)",
    )
    g.add_argument(
        "--controller",
        default="pd",
        metavar="SPEC",
        help="pd (G1, G2; eq. 18), slip (G1, G2, G3; eq. 22), torque (u: an open-loop "
        "drive [m/s²]), brake (u: an open-loop dry-friction brake's capacity [m/s²]), and, "
        "sampled (need --control-dt): tcs, abs, abs-rules, smc, es (see "
        "docs/controllers.md) (default: pd with G1=1, G2=1.414; slip G1=1, G2=4, G3=25)",
    )
    g.add_argument(
        "--observer",
        default=None,
        metavar="SPEC",
        help="slip observer (24)-(25): a static friction SPEC plus K1, K2, e.g. "
        "soft-coulomb:scale=0.8,K2=1; the controller then uses the estimate",
    )
    g = p.add_argument_group("road and vehicle (default: the paper's flat, uniform road)")
    g.add_argument(
        "--road",
        default="uniform",
        metavar="SPEC",
        help="friction along the road: uniform, patch:start=X0,length=L,scale=S (an ice "
        "patch), step:at=X0,scale=S (a mu jump), table:file=road.csv (columns x [m], scale)",
    )
    g.add_argument(
        "--grade",
        type=float,
        default=0.0,
        metavar="PERCENT",
        help="road slope [%%], positive uphill in +x, within ±100 (default: 0)",
    )
    g.add_argument(
        "--rolling",
        type=float,
        default=0.0,
        metavar="CRR",
        help="rolling-resistance coefficient C_rr [-] (default: 0)",
    )
    g.add_argument(
        "--drag",
        type=float,
        default=0.0,
        metavar="K",
        help="aerodynamic drag per unit mass ρ C_d A/(2m) [1/m]: F/m = K v|v| (default: 0)",
    )
    g.add_argument(
        "--v0",
        type=float,
        default=0.0,
        metavar="V",
        help="initial speed [m/s], wheels rolling (default: 0, at rest)",
    )
    g.add_argument(
        "--vehicle",
        default="cart",
        metavar="SPEC",
        help="cart (the paper's, default) or cart4[:key=value,...], the four-wheel cart with "
        "load transfer (keys: see docs/vehicles.md); --road split:left=SL,right=SR is its "
        "split-mu road",
    )
    g.add_argument(
        "--drive",
        choices=("front", "rear", "all"),
        default=None,
        help="cart4 only: the driven axle(s), an open differential each (default: rear)",
    )
    g.add_argument(
        "--sensors",
        default=None,
        metavar="SPEC",
        help="what the law reads: noise_x, noise_v, noise_wheel (std [m], [m/s]), counts "
        "(encoder counts/rev), radius [m], delay [s], seed; e.g. noise_v=0.01,seed=1 "
        "(needs --control-dt on the analytic engine; default: ideal)",
    )
    g.add_argument(
        "--actuator",
        default=None,
        metavar="SPEC",
        help="what the law drives through: lag (first-order time constant [s]), rate "
        "(rate limit [m/s³]); e.g. lag=0.02 (default: ideal)",
    )
    g.add_argument(
        "--estimator",
        default=None,
        metavar="SPEC",
        help="online friction estimator, logged as column mu_hat: friction[:window=W,tau=T,"
        "informative=P,level0=A] (needs a sampled law; docs/controllers.md)",
    )
    g = p.add_argument_group("run")
    g.add_argument(
        "--step",
        type=float,
        default=1.0,
        metavar="XR",
        help="step command x_r [m] (default: %(default)s)",
    )
    g.add_argument(
        "--duration",
        type=float,
        default=duration,
        metavar="T",
        help="simulated time [s] (default: %(default)s)",
    )
    g.add_argument(
        "--output-dt",
        type=float,
        default=None,
        metavar="DT",
        help="output sampling interval [s] (default: "
        + ", ".join(f"{e.name} {e.output_dt:g}" for e in map(ENGINES.__getitem__, ENGINES.known()))
        + ")",
    )
    g.add_argument(
        "--physics-dt",
        type=float,
        default=None,
        metavar="DT",
        help="mujoco only: physics time step [s], dividing --output-dt and --control-dt "
        "(default: 0.001)",
    )
    g.add_argument(
        "--control-dt",
        type=float,
        default=None,
        metavar="DT",
        help="the controller's sample period [s] with zero-order hold (default: continuous "
        "on the analytic engine, every physics step on mujoco)",
    )
    g.add_argument(
        "--dt",
        type=float,
        default=None,
        metavar="DT",
        help="deprecated: --output-dt, and on mujoco --physics-dt too (the old meaning)",
    )
    p.set_defaults(
        case_option_defaults={k: p.get_default(k.replace("-", "_")) for k in RUN_OPTIONS}
    )


def given_options(args: argparse.Namespace) -> list[str]:
    """The :data:`RUN_OPTIONS` set away from their defaults on this command line (keys of
    :data:`mjtraction.analysis.scope.FEATURES`; the others an analysis reads from the Case)."""
    defaults = args.case_option_defaults
    return [k for k in RUN_OPTIONS if getattr(args, k.replace("-", "_")) != defaults[k]]


def add_scheduler_options(p: argparse.ArgumentParser, instead: str) -> None:
    """--scheduler and the two waits that bound it (mjtraction.studies.cluster)."""
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help=f"Dask scheduler address (tcp://host:8786) instead of {instead}",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=CONNECT_TIMEOUT,
        metavar="S",
        help="how long to try to reach --scheduler [s]; then exit 2 (default: %(default)s)",
    )
    p.add_argument(
        "--worker-timeout",
        type=float,
        default=WORKER_TIMEOUT,
        metavar="S",
        help="how long to wait for a worker on --scheduler, at the start or after all were "
        "lost [s]; then exit 1 (default: %(default)s)",
    )


def check_scheduler_options(args: argparse.Namespace) -> None:
    """UsageError naming --connect-timeout or --worker-timeout unless finite and > 0."""
    for name in ("connect_timeout", "worker_timeout"):
        value = getattr(args, name)
        if not 0 < value < float("inf"):
            flag = "--" + name.replace("_", "-")
            raise UsageError(f"{flag} must be a finite number > 0 [s], got {value}")


def vehicle_options(args: argparse.Namespace) -> tuple[Any, dict]:
    """(Cart4Params or None, the four-wheel engine's options) from --vehicle, --drive and a
    split road; UsageError for what the four-wheel cart does not run."""
    from mjtraction.specstrings import parse_spec
    from mjtraction.vehicles import parse_vehicle

    params = parse_vehicle(args.vehicle)
    split = str(args.road).strip().startswith("split")
    if params is None:
        if split:
            raise UsageError("--road split:... is for the four-wheel cart: add --vehicle cart4")
        if args.drive is not None:
            raise UsageError("--drive applies only to --vehicle cart4")
        return None, {}
    options: dict = {"drive": args.drive or "rear"}
    if split:
        name, keys = parse_spec(args.road, "road")
        if name != "split" or set(keys) != {"left", "right"}:
            raise UsageError(f"a split road is split:left=SL,right=SR, got {args.road!r}")
        options["split"] = (keys["left"], keys["right"])
        args.road = "uniform"
    for flag, value, default in (
        ("--grade", args.grade, 0.0),
        ("--rolling", args.rolling, 0.0),
        ("--drag", args.drag, 0.0),
        ("--sensors", args.sensors, None),
        ("--actuator", args.actuator, None),
        ("--estimator", args.estimator, None),
        ("--road", args.road, "uniform"),
    ):
        if value != default:
            raise UsageError(f"{flag} is not supported on --vehicle cart4 yet")
    if args.controller.startswith("brake"):
        raise UsageError("the brake controller is not supported on --vehicle cart4 yet")
    return params, options


def case_and_options(args: argparse.Namespace) -> tuple[Case, dict]:
    options: dict = {}
    friction = args.friction
    if args.engine == "mujoco":
        options["contact"] = args.contact or "injected"
        if options["contact"] == "native" and friction is not None:
            raise UsageError(
                "--friction cannot be used with --contact native: MuJoCo's own contact "
                "friction applies (set its level with --g-mu-max); use --contact injected "
                "to apply a friction model"
            )
    elif args.contact is not None:
        raise UsageError("--contact applies only to --engine mujoco")
    engine = ENGINES.lookup(args.engine)
    output_dt = args.output_dt
    if args.dt is not None:
        if args.output_dt is not None or args.physics_dt is not None:
            raise UsageError("--dt is the old name of --output-dt: give one of them")
        print("mjtraction: --dt is deprecated; use --output-dt (and --physics-dt)", file=sys.stderr)
        output_dt = args.dt
        if args.engine == "mujoco":
            options["physics_dt"] = args.dt
    if args.physics_dt is not None:
        if args.engine != "mujoco":
            raise UsageError("--physics-dt applies only to --engine mujoco")
        options["physics_dt"] = args.physics_dt
    case = Case.from_specs(
        c=args.c,
        g_mu_max=args.g_mu_max,
        friction=friction or "coulomb",
        controller=args.controller,
        observer=args.observer,
        u_max=args.u_max,
        x_r=args.step,
        duration=args.duration,
        output_dt=engine.output_dt if output_dt is None else output_dt,
        control_dt=args.control_dt,
        road=args.road,
        grade=args.grade,
        rolling=args.rolling,
        drag=args.drag,
        v0=args.v0,
        sensors=args.sensors,
        actuator=args.actuator,
        estimator=args.estimator,
    )
    return case, options


# --------------------------------------------------------------------------- subcommands
