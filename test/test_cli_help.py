"""Every command's --help: defaults shown for options, never for flags."""

from __future__ import annotations

from vehicle_state_estimator.cli_help import parser


def _help(*arguments: tuple[tuple[str, ...], dict]) -> str:
    ap = parser("prog", "Description.")
    for names, options in arguments:
        ap.add_argument(*names, **options)
    return " ".join(ap.format_help().split())


def test_option_defaults_are_shown() -> None:
    text = _help((("--rate-hz",), {"type": float, "default": 1000.0, "help": "sensor rate"}))
    assert "sensor rate (default: 1000.0)" in text


def test_flags_show_no_default() -> None:
    # a store_false flag's default (True) would read as if the flag were on by default
    text = _help(
        (("--no-camber-thrust",), {"dest": "camber", "action": "store_false", "help": "plain"}),
        (("--quiet",), {"action": "store_true", "help": "quiet"}),
    )
    assert "--no-camber-thrust plain" in text
    assert "--quiet quiet" in text
    assert "default" not in text.split("options:")[1]


def test_simulator_help_does_not_say_no_camber_is_the_default() -> None:
    from vehicle_state_estimator.simulation.cli import build_parser

    text = " ".join(build_parser().format_help().split())
    start = text.index("--no-camber-thrust diagnostic plant")
    assert "(default: True)" not in text[start : start + 200]
