"""The outputs of ``vse-tune``: TUNE.json, TUNED.yaml (commented config format), TUNE.png.

TUNE.json::

    {"objective", "model", "measure_velocity", "study", "storage", "sampler",
     "space": [{name, low, high, log, kind, base}],
     "train_parts": [...], "test_parts": [...],
     "base":  {"params", "train": {"score", "parts": {part: figures}}, "test": {...},
               "trial": number of the base trial or null},
     "base_with_force_delay": {"wheel_force_delay", "train", "test"}   (delay changed)
     "tuned": {... the same for the best trial ..., "trial": number},
     "sideslip_rms_deg_at_innovation_optimum": {part: deg}   (innovation, parts with truth)
     "trials": [{number, state, params, score (, base: true)}],  "warnings": [...]}

``base`` is the base configuration with its own ``wheel_force_delay``;
``base_with_force_delay`` is the same with the delay the trials run with (as the
base trial runs it), present when ``vse-tune`` changed the delay. The tuned
train score is compared with the latter: no worse when the base is a trial.
Per-part figures: steps, updates, innovation NLL (total and per update), the mean
NIS per measurement row (``nis_mean_per_dof``) and,
with truth, sideslip RMS (deg), its truth RMS and the stiffness relative RMS per
tyre. Scores: ``truth`` in deg, ``innovation`` in nats per update. Non-finite
numbers are written as null.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vehicle_state_estimator import report_json
from vehicle_state_estimator.config_file import render
from vehicle_state_estimator.diagnostics import NIS_MEAN_BAND
from vehicle_state_estimator.tune import study as st
from vehicle_state_estimator.tune.objective import Part, evaluate, score

if TYPE_CHECKING:
    import argparse

    import optuna

    from vehicle_state_estimator.tune.trial import Setup


def _scores(setup: Setup, point: dict[str, float], parts: list[Part]) -> dict[str, Any]:
    if not parts:
        return {"score": None, "parts": {}}
    _, metrics = evaluate(
        parts, setup.settings_of(point), setup.args.objective, setup.args.stiffness_weight
    )
    values = list(metrics.values())
    usable = setup.args.objective == "innovation" or any(p.has_truth for p in parts)
    value = score(setup.args.objective, values, setup.args.stiffness_weight) if usable else None
    return {"score": value, "parts": metrics}


def _worse_sideslip(base: dict[str, Any], tuned: dict[str, Any], part: str = "test") -> list[str]:
    """A warning when the innovation optimum's sideslip is worse on ``part`` bags with truth."""
    worse = [
        f"{name} {base[name]['sideslip_rms_deg']:.3f} -> {figures['sideslip_rms_deg']:.3f} deg"
        for name, figures in tuned.items()
        if "sideslip_rms_deg" in figures
        and "sideslip_rms_deg" in base.get(name, {})
        and figures["sideslip_rms_deg"] > base[name]["sideslip_rms_deg"]
    ]
    if not worse:
        return []
    advice = (
        "tune on logs with the same kind of driving"
        if part == "test"
        else "these bags have truth: --objective truth tunes the sideslip itself"
    )
    return [
        f"on {part} bags with ground truth the tuned sideslip RMS is worse than the base's ("
        + "; ".join(worse)
        + f"): the innovation likelihood does not see the sideslip's error; {advice}"
    ]


def _outside_space(setup: Setup) -> list[str]:
    """A warning when the base lies outside the ``--space`` bounds (not a trial)."""
    outside = setup.space.base_outside()
    if not outside:
        return []
    dims = "; ".join(f"{d.name} {d.base:g} not in [{d.low:g}, {d.high:g}]" for d in outside)
    return [
        f"the base configuration is outside the search space ({dims}): it is not a trial "
        "of the study, and the tuned parameters can score worse than it"
    ]


def _mass_notes(setup: Setup, base: dict[str, Any]) -> list[str]:
    """vse-replay's note per part whose wheels carry another mass than ``vehicle.mass``."""
    from vehicle_state_estimator.replay.cli import mass_note

    settings = setup.config.filter
    notes = []
    for kind in ("train", "test"):
        for name, figures in base[kind]["parts"].items():
            note = mass_note(
                {"bag": name, **figures}, settings.vehicle.mass, settings.mass_from_loads_time
            )
            if note:
                notes.append(note)
    return notes


def _test_without_truth(setup: Setup) -> list[str]:
    """A warning when ``--objective truth`` meets test parts without a ground truth."""
    if setup.args.objective != "truth":
        return []
    without = [p.name for p in setup.test if not p.has_truth]
    if not without:
        return []
    scored = (
        "the test score is the mean over the other test parts"
        if len(without) < len(setup.test)
        else "there is no test score (their innovation figures are in the report)"
    )
    return [f"test part(s) without ground truth: {', '.join(without)}; {scored}"]


def _low_nis(tuned: dict[str, Any]) -> list[str]:
    """A warning when the tuned parameters' NIS is low on training parts.

    Below the diagnostics' band: R or Q larger than the innovations need (a truth
    tuning may choose that).
    """
    low = [
        f"{name} {figures['nis_mean_per_dof']:.2f}"
        for name, figures in tuned["train"]["parts"].items()
        if figures.get("nis_mean_per_dof", math.nan) < NIS_MEAN_BAND[0]
    ]
    if not low:
        return []
    return [
        f"the tuned parameters' NIS is low on the training part ({', '.join(low)}: mean "
        f"per measurement row, below {NIS_MEAN_BAND[0]:g}): their noise (R or Q) is larger "
        "than the innovations need, so the published variances are pessimistic and the "
        "node's diagnostics will report the NIS as inconsistent (WARN); the sideslip can "
        "still be the best found (narrow the space, e.g. --space r.force=0.1:10, for a "
        "consistent filter)"
    ]


def _train_not_better(
    setup: Setup,
    best: optuna.trial.FrozenTrial,
    base_number: int | None,
    reference: float | None,
) -> list[str]:
    """A warning when the best trial does not beat the base on the training part.

    ``reference`` is the base's train score as the trials run it (the chosen delay).
    """
    args = setup.args
    tuned = best.value
    if tuned is None or reference is None or tuned < reference:
        return []
    delay = (
        f" with wheel_force_delay {setup.force_delay.chosen_s:g} s"
        if setup.delay_changed and setup.force_delay is not None
        else ""
    )
    if best.number == base_number:
        return [
            f"no trial beat the base configuration on the training part ({tuned:.6g}, "
            f"{args.objective}); {args.output} is the base{delay}"
        ]
    if tuned > reference:
        return [
            f"the tuned parameters score worse than the base{delay} on the training part "
            f"({tuned:.6g} > {reference:.6g}, {args.objective}); {args.output} is written anyway"
        ]
    return [
        f"no trial beat the base configuration{delay} on the training part ({tuned:.6g}, "
        f"{args.objective}); {args.output} (trial {best.number}) scores the same"
    ]


def write_outputs(setup: Setup, study: optuna.Study) -> dict[str, Any]:
    """Write TUNE.json, TUNED.yaml and the plot; return the report (its ``warnings`` to print).

    The returned dict is the report as written, before non-finite numbers become null.
    """
    args = setup.args
    warnings: list[str] = [setup.space_note] if setup.space_note else []
    warnings.extend(setup.log_notes)
    warnings.extend(_outside_space(setup))
    warnings.extend(_test_without_truth(setup))
    best = st.best_trial(study)
    base = st.base_trial(study)
    base_number = None if base is None else base.number
    base_point = setup.space.base_point()
    report: dict[str, Any] = {
        "objective": args.objective,
        "model": setup.config.filter.model,
        "measure_velocity": setup.config.filter.measure_velocity,
        "study": setup.worker.study_name,
        "storage": st.masked(setup.worker.storage),
        "sampler": args.sampler,
        "trials_requested": args.trials,
        "trials_completed": len(st.scored_trials(study)),
        "space": [d.as_dict() for d in setup.space.dimensions],
        "train_parts": [p.name for p in setup.train],
        "test_parts": [p.name for p in setup.test],
        "base": {
            "params": base_point,
            "train": _scores(setup, base_point, setup.base_train or setup.train),
            "test": _scores(setup, base_point, setup.base_test or setup.test),
            "trial": base_number,
        },
    }
    warnings.extend(_mass_notes(setup, report["base"]))
    searched = report["base"]
    if setup.delay_changed and setup.force_delay is not None:
        searched = report["base_with_force_delay"] = {
            "wheel_force_delay": setup.force_delay.chosen_s,
            "train": _scores(setup, base_point, setup.train),
            "test": _scores(setup, base_point, setup.test),
        }
    if setup.force_delay is not None:
        report["wheel_force_delay"] = setup.force_delay.report()
    if searched is not report["base"]:
        own, delayed = report["base"]["train"]["score"], searched["train"]["score"]
        if own is not None and delayed is not None and delayed > own:
            warnings.append(
                f"the measured wheel_force_delay {setup.force_delay.chosen_s:g} s raises the "
                f"base's training score ({own:.6g} -> {delayed:.6g}, {args.objective}); the "
                "trials and TUNED.yaml run with it, so they are compared with the latter "
                "(--force-delay keep leaves the delay out)"
            )
    if setup.force_smoothness is not None:
        report["force_smoothness"] = setup.force_smoothness.report()
    if best is None:
        warnings.append(f"no completed trial yet: {args.output} not written")
    else:
        point = dict(best.params)
        tuned = {
            "trial": best.number,
            "params": point,
            "train": _scores(setup, point, setup.train),
            "test": _scores(setup, point, setup.test),
        }
        report["tuned"] = tuned
        warnings.extend(_train_not_better(setup, best, base_number, searched["train"]["score"]))
        warnings.extend(_low_nis(tuned))
        if args.objective == "innovation":
            report["sideslip_rms_deg_at_innovation_optimum"] = {
                name: figures["sideslip_rms_deg"]
                for part in ("train", "test")
                for name, figures in tuned[part]["parts"].items()
                if "sideslip_rms_deg" in figures
            }
            for part in ("train", "test"):
                base_parts = report["base"][part]["parts"]
                warnings.extend(_worse_sideslip(base_parts, tuned[part]["parts"], part))
        base_test, tuned_test = report["base"]["test"]["score"], tuned["test"]["score"]
        if base_test is not None and tuned_test is not None and tuned_test > base_test:
            warning = (
                f"the tuned parameters score worse than the base on the test part "
                f"({tuned_test:.6g} > {base_test:.6g}, {args.objective}); "
                f"{args.output} is written anyway"
            )
            delayed = searched["test"]["score"] if searched is not report["base"] else None
            if delayed is not None and delayed > base_test:
                warning += (
                    f"; the base with the measured wheel_force_delay "
                    f"{setup.force_delay.chosen_s:g} s already scores {delayed:.6g} there: "
                    "the delay of the training bags does not hold on the test part "
                    "(--force-delay keep leaves it out)"
                )
            warnings.append(warning)
        _write_yaml(setup, point, best.number, tuned, report, args.output)
    report["trials"] = st.trial_records(study)
    report["warnings"] = warnings
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text(report_json.dumps(report))
    if args.plot is not None:
        _plot(study, args.plot, args.objective, args.stiffness_weight)
    return report


_UNITS = {"truth": "deg", "innovation": "NLL per update"}


def summary(report: dict[str, Any], args: argparse.Namespace, new_trials: int) -> list[str]:
    """The closing lines of a run: trials, best vs base scores, the files written.

    Args:
        report: what ``write_outputs`` returned.
        args: the command line (``output``, ``report``, ``plot``, ``objective``).
        new_trials: completed trials this command added to the study.
    """

    def fmt(value: Any) -> str:
        return "n/a" if value is None or not math.isfinite(value) else f"{value:.6g}"

    completed = report["trials_completed"]
    lines = [f"{completed} completed trials in study {report['study']} ({new_trials} run now)"]
    tuned = report.get("tuned")
    if tuned is None:
        return [*lines, f"no completed trial; wrote {args.report}"]
    base, searched = report["base"], report.get("base_with_force_delay")
    is_base = tuned["trial"] == base["trial"]
    lines[0] += f"; best: trial {tuned['trial']}" + (" (the base configuration)" if is_base else "")
    parts = ("train", "test") if report["test_parts"] else ("train",)
    for part in parts:
        line = (
            f"{part} score ({args.objective}, {_UNITS[args.objective]}): base "
            f"{fmt(base[part]['score'])}"
        )
        if searched is not None:
            line += (
                f", base with wheel_force_delay {searched['wheel_force_delay']:g} s "
                f"{fmt(searched[part]['score'])}"
            )
        lines.append(f"{line} -> tuned {fmt(tuned[part]['score'])}")
    written = [args.output, args.report, *([args.plot] if args.plot is not None else [])]
    lines.append("wrote " + ", ".join(str(p) for p in written))
    return lines


def _write_yaml(
    setup: Setup,
    point: dict[str, float],
    number: int,
    tuned: dict[str, Any],
    report: dict[str, Any],
    output: Path,
) -> None:
    args = setup.args
    base = report["base"]
    searched = report.get("base_with_force_delay")
    values = setup.space.values(point, setup.config)

    def fmt(value: Any) -> str:
        return "n/a" if value is None else f"{value:.6g}"

    title = [
        f"vehicle_state_estimator parameters tuned by vse-tune (objective: {args.objective}).",
        f"Training bags: {', '.join(b.name for b in args.bags)}"
        + (f" (first {args.split:g} of each)" if args.split is not None else "")
        + ".",
        f"Best of {report['trials_completed']} trials: trial {number}"
        + (" (the base configuration)" if number == base["trial"] else "")
        + f"; score train {fmt(base['train']['score'])} -> {fmt(tuned['train']['score'])}, "
        f"test {fmt(base['test']['score'])} -> {fmt(tuned['test']['score'])}.",
        "Factors on the base configuration: "
        + ", ".join(f"{name} {value:.4g}" for name, value in point.items())
        + ".",
    ]
    if setup.force_delay is not None:
        title.append(
            f"wheel_force_delay {setup.force_delay.chosen_s:g} s: {setup.force_delay.reason}."
        )
    if searched is not None:
        title.append(
            f"The base with wheel_force_delay {searched['wheel_force_delay']:g} s, as the trials "
            f"run it, scores train {fmt(searched['train']['score'])}, "
            f"test {fmt(searched['test']['score'])}."
        )
    title.append("")
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(render(values, title))


def _plot(study: optuna.Study, path: Path, objective: str, stiffness_weight: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = st.summaries(st.scored_trials(study))
    fig, ax = plt.subplots(figsize=(7, 4))
    if points:
        numbers, values = zip(*points, strict=True)
        best = [min(values[: i + 1]) for i in range(len(values))]
        ax.plot(numbers, values, ".", label="trial")
        ax.plot(numbers, best, "-", label="best so far")
        if objective == "truth":
            ax.set_yscale("log")
    ax.set_xlabel("trial")
    if objective != "truth":
        label = "innovation NLL per update"
    elif stiffness_weight > 0.0:
        label = f"sideslip RMS [deg] + {stiffness_weight:g} x stiffness rel. RMS"
    else:
        label = "sideslip RMS [deg]"
    ax.set_ylabel(label)
    ax.legend(loc="best")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
