"""The options of a run (issue 28): checked when built, the command line's one binding of them, and the
variants' seeds."""

from __future__ import annotations

import pytest

from engine.common.errors import InputError
from engine.generation.options import CANDIDATES, COPY_CANDIDATES, GenerationOptions


@pytest.mark.parametrize("changes, message", [
    ({"method": "magic"}, "unknown method"), ({"schedule": "cubic"}, "unknown schedule"),
    ({"codes_from": "hat"}, "unknown code source"), ({"prior_fraction": 1.5}, "prior fraction"),
    ({"steps": 0}, "--steps must be at least 1"), ({"candidates": 0}, "--candidates must be at least 1"),
    ({"variants": 51}, "--variants must be at most 50"), ({"seed": -1}, "--seed must be at least 0"),
    ({"temperature": 0.0}, "temperature"), ({"typical_height": 1.5}, "typical height must be from 2 to 150 m"),
    ({"typical_height": 151.0}, "typical height")])
def test_a_wrong_option_is_refused_when_built(changes, message):
    with pytest.raises(InputError, match=message):
        GenerationOptions(**changes)
    with pytest.raises(InputError, match=message):
        GenerationOptions().but(**changes)


def test_defaults_that_depend_on_other_options():
    assert GenerationOptions().pool_candidates == CANDIDATES
    assert GenerationOptions(method="copy").pool_candidates == COPY_CANDIDATES
    assert GenerationOptions(method="copy", candidates=7).pool_candidates == 7
    assert GenerationOptions().code_source(steered=False) == "pool"
    assert GenerationOptions().code_source(steered=True) == "bins"
    assert GenerationOptions(codes_from="pool").code_source(steered=True) == "pool"
    assert [GenerationOptions(seed=5, variants=3).for_variant(k).seed for k in range(3)] == [5, 6, 7]


def test_the_command_line_builds_the_options_from_its_arguments():
    from engine.cli.layouts import generation_options
    from engine.cli import parser
    parse = parser("generate").parse_args
    defaults = generation_options(parse(["generate", "city.gpkg", "-o", "out.gpkg", "--workers", "1"]))
    assert defaults == GenerationOptions()
    args = parse(["generate", "city.gpkg", "-o", "out.gpkg", "--workers", "2", "--steps", "5", "--schedule", "log",
                  "--seed", "3", "--method", "copy", "--codes-from", "bins", "--candidates", "6", "--raw",
                  "--model-heights", "--no-height-fill", "--adapt", "--fill-open-space", "--prior-fraction", "0.25",
                  "--variants", "2", "--choice-noise", "1.5"])
    assert generation_options(args) == GenerationOptions(
        keep_existing=False, prior_fraction=0.25, fill_open_space=True, method="copy", steps=5, schedule="log",
        seed=3, codes_from="bins", candidates=6, choice_noise=1.5, adapt=True, tidy=False, calibrate_heights=False,
        fill_kept_heights=False, variants=2, workers=2)
    typical = parse(["generate", "city.gpkg", "-o", "out.gpkg", "--workers", "1", "--typical-height", "18.5"])
    assert generation_options(typical) == GenerationOptions(typical_height=18.5)
    styled = parse(["generate", "city.gpkg", "-o", "out.gpkg", "--workers", "1", "--style-from", "other.gpkg"])
    assert generation_options(styled).style_strength == 4
