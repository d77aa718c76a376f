"""The gains file of ``ilckit update``: its commented templates, its checks, and the law it describes.

A template (``ilckit init-config --method NAME``) is built from the presets, never restated:
K and D and the PD gains from :mod:`ilckit.gains`, IRLC's beta and R from
:data:`ilckit.learning.irlc.PAPER_SETTINGS`, the robust-filter cut-offs from
:data:`ilckit.learning.joint_ilc.PAPER_Q_CUTOFFS`, the safety bounds from :mod:`ilckit.update.safety`.
"""

from __future__ import annotations

import numpy as np

from ilckit.analysis.identify import PAPER_GC, SecondOrderFit
from ilckit.errors import ConfigError
from ilckit.gains import PAPER_DAMPING, PAPER_KD, PAPER_KP, PAPER_STIFFNESS
from ilckit.learning.base import LearningLaw
from ilckit.learning.laws import LAWS, Gains, build_law
from ilckit.learning.laws import names as law_names
from ilckit.learning.ql_ilc import DEFAULTS as QL_DEFAULTS
from ilckit.update.safety import CARTESIAN_LIMITS, JOINT_STEP_DEFAULTS
from ilckit.validate import per_dof, read_toml

#: The papers' laws, each with its own template and sections; any other Cartesian law of
#: :data:`ilckit.learning.LAWS` runs too, its settings in ``[law]`` (:func:`methods`).
METHODS = ("irlc", "ilc", "ctrl-ilc", "cmd-ilc")
#: A registered Cartesian law's sections: K and D, IRLC's beta and R for V (eq. 21), its own, the bounds.
OTHER_SECTIONS = {"impedance", "irlc", "law", "safety"}
SECTIONS = {
    "irlc": {"impedance", "irlc", "safety"},
    "ilc": {"impedance", "irlc", "ilc", "safety"},
    "ctrl-ilc": {"controller", "ilc", "safety"},
    "cmd-ilc": {"controller", "ilc", "safety"},
}
IRLC_KEYS = {"beta", "R", "upsilon", "error_rate", "contact_threshold", "contact_mode", "leak", "max_offset"}
ILC_KEYS = {"h_cutoff_hz", "q_cutoff_hz", "zero_radius", "model", "identified"}
JOINT_ILC_KEYS = {"q_cutoff", "lead"}
COMMENT_COLUMN = 45


#: Keys written as floats (1.0, 0.03: bounds and cut-offs); gains are written as ``%g`` (150, 0.92).
DECIMAL_KEYS = {"max_step", "workspace_min", "workspace_max", "h_cutoff_hz", "q_cutoff_hz", "zero_radius"}


def _toml(value: object, decimal: bool) -> str:
    """A TOML value: a list, a (basic, escaped) string, a bool, a float (``decimal``: full precision) or ``%g``."""
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml(v, decimal) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(value)) if decimal else f"{value:g}"  # type: ignore[arg-type]


def _line(key: str, value: object, comment: str = "") -> str:
    text = f"{key} = {_toml(value, key in DECIMAL_KEYS)}"
    return f"{text:<{COMMENT_COLUMN - 1}} # {comment}".rstrip() if comment else text


def _header(section: str, comment: str) -> str:
    return f"{f'[{section}]':<{COMMENT_COLUMN - 1}} # {comment}"


def methods() -> tuple[str, ...]:
    """Every law ``update`` runs: the papers' four, then every other registered Cartesian law.

    A registered law's options are the gains file's ``[law]`` (its template: ``init-config --method NAME``).
    """
    return (*METHODS, *(name for name in law_names("cartesian") if name not in METHODS))


def sections(method: str) -> set[str]:
    """The sections a gains file of ``method`` may have."""
    return SECTIONS.get(method, OTHER_SECTIONS)


def template(method: str) -> str:
    """The commented gains template of ``method`` (one of :func:`methods`), filled from the presets."""
    if method not in methods():
        raise ConfigError(f"--method {method!r}: choose one of {', '.join(methods())}")
    if method in ("ctrl-ilc", "cmd-ilc"):
        return _joint_template(method)
    from ilckit.learning.irlc import PAPER_SETTINGS

    beta, r_gain = PAPER_SETTINGS["beta"], PAPER_SETTINGS["r_gain"]
    impedance = [
        _header("impedance", "the robot's Cartesian impedance (eq. 8)"),
        _line("stiffness", PAPER_STIFFNESS, "K [N/m, N m/rad]"),
        _line("damping", PAPER_DAMPING, "D [N s/m, N m s/rad]"),
    ]
    safety = [
        _header("safety", "refuse (or --clip) corrections beyond these"),
        _line("max_step", CARTESIAN_LIMITS["max_step"], "per iteration [m, rad]"),
        _line("workspace_min", CARTESIAN_LIMITS["workspace_min"], "[m], base frame"),
        _line("workspace_max", CARTESIAN_LIMITS["workspace_max"]),
    ]
    if method not in METHODS:  # a registered law: its declared options
        entry = LAWS[method]
        head = [
            f"# ilckit gains for `ilckit update --method {method}` ({entry.description})",
            "# Vector values are per DOF in base-frame order x, y, z, rx, ry, rz; one number applies to all.",
        ]
        law = [
            _header("irlc", "only for the performance index V (eq. 21) in the summary"),
            _line("beta", beta),
            _line("R", r_gain),
            "",
            _header("law", f"{method}'s settings, as `ilckit learn --help` lists them"),
        ]
        for option in entry.options:
            unit = f" [{option.unit}]" if option.unit else ""
            if option.default is None:
                law.append(f"{'# ' + option.name + ' = ...':<{COMMENT_COLUMN - 1}} # {option.help}{unit}")
            else:
                law.append(_line(option.name, option.default, f"{option.help}{unit}"))
    elif method == "irlc":
        head = [
            "# ilckit gains for `ilckit update --method irlc` (values: the IRLC paper, Panda peg-in-hole)",
            "# Vector values are per DOF in base-frame order x, y, z, rx, ry, rz; one number applies to all.",
        ]
        law = [
            _header("irlc", "the update law (eq. 16)"),
            _line("beta", beta, "learning gain"),
            _line("R", r_gain, "[1/s]; or give upsilon = [...] (R = D^-1 (K - Upsilon))"),
            _line("error_rate", "paper", '"paper": e_dot = -xi_dot; "full": xi_dot_R - xi_dot'),
            f"{'# contact_threshold = 3.0':<{COMMENT_COLUMN - 1}} # [N] freeze/leak the update where the measured "
            "force exceeds it",
            '# contact_mode = "leak"',
        ]
    else:
        head = [
            "# ilckit gains for `ilckit update --method ilc` (the IRLC paper's Q/L-filter ILC, eqs. 37-40)",
            "# The per-DOF model G_c(s) (eq. 38) is identified from the first trial and kept in the output's",
            "# sidecar: pass it to the next call with --state NEXT.json.",
        ]
        law = [
            _header("irlc", "only for the performance index V (eq. 21) in the summary"),
            _line("beta", beta),
            _line("R", r_gain),
            "",
            "[ilc]",
            _line("h_cutoff_hz", QL_DEFAULTS["h_cutoff_hz"], "high-pass H(z) cut-off: the convergence rate"),
            _line("q_cutoff_hz", QL_DEFAULTS["q_cutoff_hz"], "low-pass Q(z), zero phase (the paper's 50 Hz)"),
            _line(
                "zero_radius", QL_DEFAULTS["zero_radius"], "zeros of G(z) beyond this radius are replaced by their gain"
            ),
            _line("model", "identified", 'G_c fitted to this log; flagged fits are refused. Or "paper"'),
            f"{'':<{COMMENT_COLUMN - 1}} # (the paper's G_c) or \"identified+paper\" (paper's for flagged DOFs)",
            "# `ilckit identify TRIAL0 --config gains.toml` writes [ilc.identified]: the model fitted to trial 0",
            "# (per DOF, before its first contact), which update then uses instead of fitting this log.",
        ]
    return "\n".join([*head, "", *impedance, "", *law, "", *safety]) + "\n"


def _joint_template(method: str) -> str:
    from ilckit.learning.joint_ilc import PAPER_Q_CUTOFFS

    unit = "rad/s^2" if method == "ctrl-ilc" else "rad"
    lines = [
        f"# ilckit gains for `ilckit update --method {method}` (values: the DOB paper, RA605)",
        "# Vector values are per joint; one number applies to all.",
        "",
        _header("controller", "the robot's computed-torque PD gains (eq. 4)"),
        _line("kp", PAPER_KP, "[1/s^2]"),
        _line("kd", PAPER_KD, "[1/s]"),
        "",
        "[ilc]",
        _line("q_cutoff", PAPER_Q_CUTOFFS, "robust filter cut-offs [Hz], zero phase"),
        _line("lead", 1, "samples of lead on the error"),
        "",
        "[safety]",
        _line("max_step", JOINT_STEP_DEFAULTS[method], f"per iteration, per joint [{unit}]"),
    ]
    return "\n".join(lines) + "\n"


def load_config(path: str, method: str) -> dict[str, dict[str, object]]:
    """The TOML gains file ``path`` for ``method``, its sections and ``[safety]`` keys checked.

    Raises:
        ConfigError: Missing, not TOML, a non-table section, or an unknown section or key.
    """
    config = read_toml(path, "--config", f"write one with: ilckit init-config --method {method} > gains.toml")
    for name, section in config.items():
        if not isinstance(section, dict):
            raise ConfigError(f"--config '{path}': '{name}' must be a [table]; see ilckit init-config")
    unknown = sorted(set(config) - sections(method))
    if unknown:
        raise ConfigError(
            f"--config '{path}': unknown section(s) {unknown} for --method {method}; allowed: "
            f"{sorted(sections(method))}"
        )
    keys = set(config.get("safety", {})) - ({"max_step"} if method in JOINT_STEP_DEFAULTS else set(CARTESIAN_LIMITS))
    if keys:
        raise ConfigError(f"--config '{path}': unknown key(s) {sorted(keys)} in [safety]; see ilckit init-config")
    return config


def vector(section: dict[str, object], key: str, n: int, where: str) -> np.ndarray | None:
    """``section[key]`` as ``n`` finite numbers (one number applies to all), or None if absent."""
    return per_dof(f"{where}.{key}", section[key], n) if key in section else None


def number(section: dict[str, object], key: str, default: float, where: str) -> float:
    """``section[key]`` (or ``default``) as one finite number."""
    value = section.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise ConfigError(f"{where}.{key}: give a finite number, got {value!r}")
    return float(value)


def _unknown_keys(section: dict[str, object], allowed: set[str], where: str) -> None:
    unknown = sorted(set(section) - allowed)
    if unknown:
        raise ConfigError(f"--config {where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def irlc_law(config: dict[str, dict[str, object]], lowpass: float | None) -> LearningLaw:
    """The IRLC law of ``[impedance]`` and ``[irlc]`` (also the Q/L ILC's performance index)."""
    impedance = config.get("impedance", {})
    stiffness = vector(impedance, "stiffness", 6, "[impedance]")
    damping = vector(impedance, "damping", 6, "[impedance]")
    if stiffness is None or damping is None:
        raise ConfigError("--config [impedance] needs stiffness and damping (the robot's K and D)")
    irlc = config.get("irlc", {})
    _unknown_keys(irlc, IRLC_KEYS, "[irlc]")
    if ("R" in irlc) == ("upsilon" in irlc):  # the gains file names its R (the command line defaults to the paper's)
        raise ConfigError("--config [irlc]: give exactly one of R and upsilon (R = D^-1 (K - Upsilon))")
    gains = Gains("cartesian", 6, stiffness=tuple(stiffness), damping=tuple(damping))
    return build_law("irlc", {**irlc, "lowpass": lowpass}, gains)  # only what the file gives: the law's defaults stand


#: The DOFs of ``[ilc.identified]``, and each one's keys (wn, delta, gain, fit_error absent where not identified).
IDENTIFIED_KEYS = {
    "wn", "delta", "gain", "fit_error", "excited", "at_bound", "flagged", "problem", "excursion", "unit", "reason",
}  # fmt: skip
IDENTIFIED_HEAD = ("source", "window_s", "contact_at_s", "force_threshold_N", "input")


def identified_section(ident, source: str, newline: str = "\n") -> str:  # type: ignore[no-untyped-def]
    """``[ilc.identified]`` of a gains file: the model :func:`ilckit.analysis.identify.identify_trial` fitted.

    One inline table per DOF (wn [rad/s], delta, gain, fit_error, excited, flagged and why; a DOF
    not identified has no numbers), the log it came from, and the window fitted [s].
    ``update --method ilc`` takes it as the law's model.
    """
    from ilckit.geometry import DOFS

    lines = [
        "[ilc.identified]  # by `ilckit identify`: G_c (eq. 38) per DOF of this trial, before its first contact",
        f"source = {_toml(source, True)}",
        f"input = {_toml(ident.source['input'], True)}",
        f"window_s = {_toml(list(ident.window), True)}",
        f"force_threshold_N = {_toml(ident.force_threshold, True)}",
    ]
    if ident.contact_at is not None:
        lines.append(f"contact_at_s = {_toml(ident.contact_at, True)}")
    for dof, row in zip(DOFS, ident.rows(), strict=True):
        keys = ("wn", "delta", "gain", "fit_error", "excited", "flagged", "excursion", "unit")
        fields = {k: row[k] for k in keys}
        fields["at_bound"] = row["at_bound"]
        if row["problem"]:
            fields["problem"] = row["problem"]
        body = ", ".join(f"{k} = {_toml(v, True)}" for k, v in fields.items() if v is not None)
        lines.append(f"{dof} = {{{body}}}")
    return newline.join(lines) + newline


def identified_text(path: str, ident, source: str) -> tuple[str, bool]:  # type: ignore[no-untyped-def]
    """The gains file ``path`` with ``[ilc.identified]`` written or replaced (absent: the ``ilc`` template with it).

    Everything else stays as it was: comments (those before the next table stay with it), the
    other tables, the file's line endings. Returns (the text, whether the file is new).

    Raises:
        ConfigError: The file is not valid TOML (or not UTF-8), is not an ``ilc`` gains file, or the
            section cannot be added to it.
    """
    import tomllib
    from pathlib import Path

    file = Path(path)
    created = not file.exists()
    if created:
        text = template("ilc")
    else:
        load_config(path, "ilc")  # refused before anything changes: not TOML, or not the Q/L law's sections
        text = file.read_bytes().decode("utf-8")
    newline = "\r\n" if "\r\n" in text else "\n"
    section = identified_section(ident, source, newline)
    lines = text.splitlines(keepends=True)
    start = next((i for i, line in enumerate(lines) if line.split("#")[0].strip() == "[ilc.identified]"), None)
    if start is None:
        new = text + ("" if text.endswith("\n") or not text else newline) + newline + section
    else:
        end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")), len(lines))
        while end > start + 1 and (not lines[end - 1].strip() or lines[end - 1].lstrip().startswith("#")):
            end -= 1  # the comments and blank lines before the next table are that table's
        new = "".join(lines[:start]) + section + "".join(lines[end:])
    try:
        tomllib.loads(new)
    except tomllib.TOMLDecodeError as exc:  # e.g. a dotted ilc.identified.x = ... elsewhere in the file
        raise ConfigError(
            f"--config '{path}': cannot add [ilc.identified] to it ({exc}); remove the file's own ilc.identified keys"
        ) from None
    return new, created


def write_identified(path: str, ident, source: str) -> bool:  # type: ignore[no-untyped-def]
    """Write :func:`identified_text` into ``path`` whole or not at all; True if the file was created.

    Raises:
        ConfigError: As :func:`identified_text`, or the file cannot be written; it is left as it was.
    """
    from pathlib import Path

    from ilckit.io.outputs import commit_files

    text, created = identified_text(path, ident, source)
    commit_files([(Path(path), lambda p: p.write_bytes(text.encode("utf-8")))])
    return created


def identified_fits(section: object, where: str = "[ilc.identified]") -> list[SecondOrderFit]:
    """The six per-DOF models of a gains file's ``[ilc.identified]``.

    Raises:
        ConfigError: A DOF missing, or a value of the wrong kind.
    """
    import math

    from ilckit.geometry import DOFS

    if not isinstance(section, dict):
        raise ConfigError(f"--config {where} must be a table; write it with ilckit identify LOG --config FILE")
    unknown = sorted(set(section) - set(DOFS) - set(IDENTIFIED_HEAD))
    if unknown:
        raise ConfigError(f"--config {where}: unknown key(s) {unknown}; allowed: {[*DOFS, *IDENTIFIED_HEAD]}")
    fits = []
    for dof in DOFS:
        row = section.get(dof)
        if not isinstance(row, dict):
            raise ConfigError(f"--config {where}.{dof} is missing; write the section with ilckit identify LOG --config")
        extra = sorted(set(row) - IDENTIFIED_KEYS)
        if extra:
            raise ConfigError(f"--config {where}.{dof}: unknown key(s) {extra}; allowed: {sorted(IDENTIFIED_KEYS)}")
        numbers = {}
        excited = row.get("excited", True)
        fallback = dict(zip(("wn", "delta", "gain"), (*PAPER_GC[dof in DOFS[3:]], 1.0), strict=True))
        for key, low in (("wn", 0.0), ("delta", 0.0), ("gain", 0.0)):
            v = row.get(key, None if excited else fallback[key])  # a DOF not identified: the paper's, flagged
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= low:
                raise ConfigError(f"--config {where}.{dof}.{key} = {v!r}: give a finite number > 0")
            numbers[key] = float(v)
        error = row.get("fit_error", float("nan"))
        at_bound = row.get("at_bound", [])
        if not isinstance(excited, bool) or (excited and "fit_error" not in row):
            raise ConfigError(f"--config {where}.{dof}: give excited = true or false (identified: a fit_error)")
        if isinstance(error, bool) or not isinstance(error, int | float) or not (error >= 0 or math.isnan(error)):
            raise ConfigError(f"--config {where}.{dof}.fit_error = {error!r}: give a number >= 0")
        if not isinstance(at_bound, list) or not all(b in ("wn", "delta", "gain") for b in at_bound):
            raise ConfigError(f"--config {where}.{dof}.at_bound = {at_bound!r}: give a list of wn, delta, gain")
        reason = str(row.get("reason", ""))
        wn, delta, gain = numbers["wn"], numbers["delta"], numbers["gain"]
        fits.append(SecondOrderFit(wn, delta, gain, float(error), excited, at_bound, reason))
    return fits


def ql_law(config: dict[str, dict[str, object]], state: dict[str, object] | None, warnings: list[str]) -> LearningLaw:
    """The Q/L ILC of ``[ilc]``.

    Its model: the state's (a previous update's), else the file's ``[ilc.identified]``, else fitted to this log.
    """
    ilc = dict(config.get("ilc", {}))
    _unknown_keys(ilc, ILC_KEYS, "[ilc]")
    from_file = identified_fits(ilc.pop("identified")) if "identified" in ilc else None
    if from_file is not None and ilc.get("model") == "paper":
        warnings.append('Q/L ILC: model = "paper": the paper\'s G_c for every DOF; [ilc.identified] is not used')
        from_file = None
    fits = None
    if state and state.get("identified"):
        try:
            fits = [  # strict JSON stores an unexcited DOF's NaN fit error as null
                SecondOrderFit(**{**f, "fit_error": float("nan") if f["fit_error"] is None else f["fit_error"]})
                for f in state["identified"]  # type: ignore[union-attr]
            ]
        except (TypeError, KeyError) as exc:
            raise ConfigError(
                f"--state: the identified model is damaged ({exc}); start again without --state"
            ) from None
        if (
            from_file is not None
            and len(from_file) == len(fits)
            and not all(
                (a.wn, a.delta, a.gain, a.excited) == (b.wn, b.delta, b.gain, b.excited)
                for a, b in zip(from_file, fits, strict=True)
            )
        ):
            warnings.append("Q/L ILC: --state's model differs from the file's [ilc.identified]: --state's is used")
    elif from_file is not None:
        fits = from_file
        warnings.append("Q/L ILC: the model is the gains file's [ilc.identified] (written by ilckit identify)")
    elif ilc.get("model") != "paper":
        warnings.append(
            "Q/L ILC: model identified from this log (a first iteration); later calls keep it via --state NEXT.json"
        )
    options = dict(ilc)
    if fits is not None and options.get("model", "identified") == "paper":
        options["model"] = "identified"  # the state keeps its model
    return build_law("ilc", options, fits=fits)


def other_law(config: dict[str, dict[str, object]], method: str, irlc: LearningLaw) -> LearningLaw:
    """A registered Cartesian law of ``[law]``, with the robot's K and D (those of ``irlc``, from ``[impedance]``)."""
    gains = Gains("cartesian", 6, stiffness=tuple(irlc.stiffness), damping=tuple(irlc.damping))  # type: ignore[attr-defined]
    try:
        return build_law(method, config.get("law", {}), gains)
    except ConfigError as exc:
        raise ConfigError(f"--config [law]: {exc}") from None


def joint_law(config: dict[str, dict[str, object]], method: str, n: int, dt: float) -> LearningLaw:
    """The control- (``ctrl-ilc``) or command-based (``cmd-ilc``) ILC of ``[controller]`` and ``[ilc]``, n joints."""
    controller, ilc = config.get("controller", {}), config.get("ilc", {})
    kp, kd = vector(controller, "kp", n, "[controller]"), vector(controller, "kd", n, "[controller]")
    if kp is None or kd is None:
        raise ConfigError(f"--config [controller] needs kp and kd ({n} values, the robot's PD gains)")
    _unknown_keys(ilc, JOINT_ILC_KEYS, "[ilc]")
    lead = ilc.get("lead", 1)
    if lead not in (0, 1) or isinstance(lead, bool):
        raise ConfigError(f"[ilc].lead = {lead!r}: give 0 or 1 samples")
    gains = Gains("joint", n, dt, kp=tuple(kp), kd=tuple(kd))
    try:
        return build_law(method, ilc, gains)
    except ConfigError as exc:
        raise ConfigError(f"--config [ilc]: {exc}") from None
