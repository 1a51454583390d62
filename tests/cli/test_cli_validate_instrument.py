"""``validate``'s real instrument: model, port, --timeout and connection options reach the driver."""

import pytest

from colorstation.cli import build_parser
from colorstation.cli import validate as validate_cli


def test_validate_opens_the_instrument_with_the_command_lines_options(monkeypatch):
    opened = []

    def fake_open(model, port, *, timeout_s=None, **options):
        opened.append((model, port, timeout_s, options))
        return "driver"

    monkeypatch.setattr("colorstation.instruments.models.open_instrument", fake_open)
    argv = "validate s.toml --variant v --projector p --out d --instrument pr670 --port /dev/ttyACM0"
    args = build_parser("validate").parse_args([*argv.split(), "--eol", "lf", "--baud", "19200", "--timeout", "7"])
    instrument, aimer = validate_cli._real_instrument(args)
    assert instrument == "driver" and isinstance(aimer, validate_cli._AskEngineer)
    ((model, port, timeout_s, options),) = opened
    assert (model, port) == ("pr670", "/dev/ttyACM0") and timeout_s == pytest.approx(7.0)
    assert options == {"baudrate": 19200, "eol": "lf"}
