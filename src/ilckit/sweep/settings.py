"""One sweep setting: its configuration, its learning session (run in a worker), and its results row."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import resource
import time
from collections.abc import Sequence
from typing import NamedTuple

from ilckit.controllers import CONTROLLERS, canonical, franka_names
from ilckit.errors import ConfigError, DivergenceError
from ilckit.franka import PROFILES
from ilckit.gains import PAPER_DAMPING, PAPER_STIFFNESS
from ilckit.learning.irlc import PAPER_SETTINGS, RECOMMENDED_SETTINGS
from ilckit.learning.laws import names as law_names
from ilckit.scenarios.registry import JOINT_SUCCESS_RMS_MRAD, SCENARIOS
from ilckit.spec import RunSpec
from ilckit.sweep.grid import PAPER_SCENARIOS, Axis, option_flag, scenario_names


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """What every setting of a sweep shares; :meth:`for_scenario` fills the defaults.

    Attributes:
        scenario: ``peg-in-hole``, ``snap-fit`` or ``joint-tracking``.
        iterations: Trials per setting at most.
        seed: Plant seed of every setting unless ``seed`` is a grid axis.
        base: IRLC scenarios: the law the grid varies, ``recommended`` or ``paper``.
        contact_mode: IRLC scenarios: ``leak`` or ``freeze`` above the contact threshold.
        controller: IRLC scenarios: a Cartesian controller of :mod:`ilckit.controllers` (a Franka profile,
            ``franka_ros``, ``franka_ros2-jazzy``, ``franka_ros2-stream``); None: the paper's (eq. 8).
        method: joint-tracking: ``ctrl-ilc`` or ``cmd-ilc``.
        duration: joint-tracking: trial length [s].
        success_rms_mrad: joint-tracking: success when the RMS joint-error norm is at most this [mrad].
        divergence_factor: A session stops as diverged when its error norm grows this much over its best.
        stop_on_success: Stop each session at its first success.
    """

    scenario: str
    iterations: int
    seed: int = 0
    base: str | None = None
    contact_mode: str | None = None
    controller: str | None = None
    method: str | None = None
    duration: float | None = None
    success_rms_mrad: float | None = None
    divergence_factor: float = 3.0
    stop_on_success: bool = False

    def __post_init__(self) -> None:
        if self.scenario not in scenario_names():
            raise ConfigError(f"--scenario '{self.scenario}' is unknown; choose one of {', '.join(scenario_names())}")
        if self.iterations < 1:
            raise ConfigError(f"--iterations {self.iterations}: run at least 1 trial per setting")
        if self.seed < 0:
            raise ConfigError(f"--seed {self.seed}: must be an integer >= 0")
        if not self.divergence_factor > 1:
            raise ConfigError(f"--divergence-factor {self.divergence_factor}: must be > 1")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 1.0):
            raise ConfigError(f"--duration {self.duration}: must exceed 1 s (the trajectory ramps in and out 0.5 s)")
        if self.success_rms_mrad is not None and not self.success_rms_mrad > 0:
            raise ConfigError(f"--success-rms {self.success_rms_mrad}: must be > 0 [mrad]")
        choices = {
            "base": ("recommended", "paper"),
            "contact_mode": ("leak", "freeze"),
            "method": ("ctrl-ilc", "cmd-ilc") if self.scenario in PAPER_SCENARIOS else law_names(self.space),
        }
        if self.controller is not None:
            if self.controller not in franka_names():
                choices = " or ".join(franka_names())
                raise ConfigError(f"{option_flag('controller')} {self.controller}: choose {choices}")
        for name, allowed in choices.items():
            value = getattr(self, name)
            if value is not None and value not in allowed:
                raise ConfigError(f"{option_flag(name)} {value}: choose {' or '.join(allowed)}")

    @classmethod
    def for_scenario(cls, scenario: str, *, iterations: int | None = None, **options: object) -> SweepConfig:
        """A configuration with the scenario's defaults; options of the other scenarios are refused."""
        if scenario not in scenario_names():
            raise ConfigError(f"--scenario '{scenario}' is unknown; choose one of {', '.join(scenario_names())}")
        if scenario not in PAPER_SCENARIOS:  # a registered scenario: its own law unless --method, its own iterations
            papers_only = ("base", "contact_mode", "controller", "duration", "success_rms_mrad")
            for name in papers_only:
                if options.get(name) is not None:
                    raise ConfigError(f"{option_flag(name)} applies to the papers' scenarios, not to {scenario}")
            entry = SCENARIOS[scenario]
            rest = {k: v for k, v in options.items() if k not in (*papers_only, "method")}
            method = options.get("method") or entry.method
            return cls(scenario, entry.iterations if iterations is None else iterations, method=method, **rest)  # type: ignore[arg-type]
        joint_only, irlc_only = ("method", "duration", "success_rms_mrad"), ("base", "contact_mode", "controller")
        wrong = irlc_only if scenario == "joint-tracking" else joint_only
        where = "the IRLC scenarios (peg-in-hole, snap-fit)" if scenario == "joint-tracking" else "joint-tracking"
        for name in wrong:
            if options.get(name) is not None:
                raise ConfigError(f"{option_flag(name)} applies to --scenario {where}, not to {scenario}")
        if scenario == "joint-tracking":
            defaults = {"method": "ctrl-ilc", "duration": 10.0, "success_rms_mrad": JOINT_SUCCESS_RMS_MRAD}
        else:
            base = options.get("base") or "recommended"
            defaults = {"base": base, "contact_mode": "leak" if base == "recommended" else "freeze"}
        resolved = {**options, **{k: v for k, v in defaults.items() if options.get(k) is None}}
        return cls(scenario, SCENARIOS[scenario].iterations if iterations is None else iterations, **resolved)  # type: ignore[arg-type]

    def identity(self) -> dict[str, object]:
        """What a resumed sweep must share with the sweep in its folder (all but the seed).

        ``controller`` appears only when set, so a sweep folder from before that option resumes.
        """
        fields = dataclasses.asdict(self)
        if fields["controller"] is not None:  # one name per controller: franka-example is franka_ros
            fields["controller"] = canonical(str(fields["controller"]))
        return {k: v for k, v in fields.items() if k != "seed" and not (k == "controller" and v is None)}

    @property
    def space(self) -> str:
        """``cartesian`` or ``joint``: what the scenario's controller follows."""
        return SCENARIOS[self.scenario].space

    @property
    def error_column(self) -> str:
        """``final_error_mm`` (position) or ``final_error_mrad`` (joints)."""
        return "final_error_mm" if self.space == "cartesian" else "final_error_mrad"

    def result_columns(self) -> list[str]:
        """The columns after the parameters and the seed."""
        return ["iterations_to_success", "successes", self.error_column, "mean_delta_force_N", "diverged",
                "peak_force_N", "iterations", "stop_reason", "seconds"]  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Setting:
    """One point of the grid: the parameter values (grid order, without the seed) and the plant seed."""

    parameters: tuple[tuple[str, float], ...]
    seed: int

    @property
    def key(self) -> tuple[object, ...]:
        """What identifies the setting's row in ``results.csv``."""
        return (*self.parameters, ("seed", self.seed))

    def label(self) -> str:
        """``beta=0.5 R=3 seed=0``."""
        return " ".join(f"{k}={v:g}" for k, v in self.key)  # type: ignore[str-format]


def settings_of(axes: Sequence[Axis], seed: int) -> list[Setting]:
    """Every setting of the grid, the first axis varying slowest."""
    out = []
    for values in itertools.product(*(axis.values for axis in axes)):
        chosen = dict(zip((axis.name for axis in axes), values, strict=True))
        setting_seed = int(chosen.pop("seed", seed))
        out.append(Setting(tuple(chosen.items()), setting_seed))
    return out


class Outcome(NamedTuple):
    """What a worker returns: the row, its process id, its peak resident memory [MiB], the setting's CPU time [s]."""

    row: dict[str, object]
    pid: int
    peak_rss_mib: float
    cpu_seconds: float


def run_setting(config: SweepConfig, setting: Setting) -> Outcome:
    """Run one setting's learning session (in a worker) and summarize it as a results row."""
    from ilckit.assembly import build  # the worker's set-up: the sweep's parent process loads no simulator
    from ilckit.session import Session

    start, cpu = time.perf_counter(), time.process_time()
    run = build(setting_spec(config, setting))
    try:
        result = Session(run.plant, run.controller, run.law, run.desired, rules=run.rules, q0=run.q0).run()  # type: ignore[arg-type]
        rows, reason = result.rows, result.stop_reason
    except DivergenceError as exc:  # trial 0 itself diverged: a row that says so (a rerun would diverge again)
        rows, reason = [], f"diverged: trial 0: {exc}"
    row = summarize(config, setting, rows, reason, time.perf_counter() - start)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB
    return Outcome(row, os.getpid(), peak, time.process_time() - cpu)


def summarize(
    config: SweepConfig, setting: Setting, rows: Sequence[dict[str, object]], stop_reason: str, seconds: float
) -> dict[str, object]:
    """A results row from a session's summary rows (see the README's column list)."""
    norms = [float(r["error_norm"]) for r in rows]  # type: ignore[arg-type]
    if not rows:  # nothing ran to the end
        empty: dict[str, object] = dict.fromkeys(config.result_columns())
        return {**dict(setting.parameters), "seed": setting.seed, **empty, "successes": "", "diverged": True,
                "iterations": 0, "stop_reason": stop_reason, "seconds": round(seconds, 3)}  # fmt: skip
    first = next((i for i, r in enumerate(rows) if r["success"]), None)
    final = first if first is not None else len(rows) - 1
    cartesian = SCENARIOS[config.scenario].space == "cartesian"
    forces = [float(r["peak_contact_force_N"]) for r in rows if r.get("peak_contact_force_N") is not None]  # type: ignore[arg-type]
    row: dict[str, object] = {**dict(setting.parameters), "seed": setting.seed}
    row.update({
        "iterations_to_success": first,
        "successes": "".join("x" if r["success"] else "." for r in rows),
        config.error_column: 1000 * norms[-1],
        "mean_delta_force_N": float(rows[final].get("mean_force_change_from_0_N", 0.0)) if cartesian else None,  # type: ignore[arg-type]
        "diverged": stop_reason.startswith("diverged") or not all(math.isfinite(n) for n in norms),
        "peak_force_N": max(forces) if cartesian and forces else None,
        "iterations": len(rows),
        "stop_reason": stop_reason,
        "seconds": round(seconds, 3),
    })  # fmt: skip
    return row


def setting_spec(config: SweepConfig, setting: Setting) -> RunSpec:
    """The run specification of one setting: the scenario, its plant seed, and the law the grid varies."""
    chosen = dict(setting.parameters)
    if config.scenario not in PAPER_SCENARIOS:  # a registered scenario: its options and its law's, as declared
        entry = SCENARIOS[config.scenario]
        own = {o.name for o in entry.options}
        return RunSpec(
            scenario=config.scenario, seed=setting.seed, iterations=config.iterations, method=config.method,
            divergence_factor=config.divergence_factor, stop_on_success=config.stop_on_success,
            scenario_options={k: v for k, v in chosen.items() if k in own},
            law={k: v for k, v in chosen.items() if k not in own},
        )  # fmt: skip
    common = {
        "scenario": config.scenario, "seed": setting.seed, "iterations": config.iterations,
        "divergence_factor": config.divergence_factor, "stop_on_success": config.stop_on_success,
    }  # fmt: skip
    if config.scenario == "joint-tracking":
        law: dict[str, object] = {"lead": int(chosen.get("lead", 1))}
        if "q_cutoff" in chosen:
            law["q_cutoff"] = [chosen["q_cutoff"]]
        options = {"success_rms": config.success_rms_mrad or JOINT_SUCCESS_RMS_MRAD}
        return RunSpec(**common, method=config.method, law=law, duration=config.duration or 10.0,  # type: ignore[arg-type]
                       scenario_options=options)  # fmt: skip
    controller_name = canonical(config.controller or "impedance")
    gains: dict[str, object] = {}
    if "stiffness" in chosen or "damping" in chosen:
        profile = CONTROLLERS[controller_name].profile
        if profile is None:  # the paper's K and D, translation swept
            gains["stiffness"] = [chosen.get("stiffness", PAPER_STIFFNESS[0])] * 3 + list(PAPER_STIFFNESS[3:])
            gains["damping"] = [chosen.get("damping", PAPER_DAMPING[0])] * 3 + list(PAPER_DAMPING[3:])
        else:  # the profile's K, translation swept; D = 2 sqrt(K) as the stack sets it unless swept
            published = PROFILES[profile].stiffness
            gains["stiffness"] = [chosen.get("stiffness", published[0])] * 3 + list(published[3:])
            if "damping" in chosen:
                gains["damping"] = [chosen["damping"]] * 3 + [2.0 * math.sqrt(k) for k in published[3:]]
    scenario_options = {"clearance": chosen["clearance"] / 1000} if "clearance" in chosen else {}
    law = dict(RECOMMENDED_SETTINGS if config.base == "recommended" else PAPER_SETTINGS)
    r_gain = list(law.pop("r_gain"))  # type: ignore[call-overload]
    r_gain[:3] = [chosen.get("R", r_gain[0])] * 3
    r_gain[3:] = [chosen.get("R_rot", r_gain[3])] * 3
    law.update(R=r_gain, contact_mode=config.contact_mode)
    for name in ("beta", "leak"):
        if name in chosen:
            law[name] = chosen[name]
    if "contact_threshold" in chosen:
        law["contact_threshold"] = chosen["contact_threshold"] or None
    law = {k: v for k, v in law.items() if v is not None}
    return RunSpec(**common, controller=controller_name, gains=gains, scenario_options=scenario_options,  # type: ignore[arg-type]
                   method="irlc", law=law)  # fmt: skip
