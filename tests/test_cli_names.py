"""Learner flags are named as their config fields, with their earlier spellings still read,
and a config written before a field's rename keeps its setting."""

from __future__ import annotations

from svmix.algos.registry import LearnerConfig
from svmix.cli import build_parser
from svmix.commands.train import _learner_flags


def _flags(argv):
    return _learner_flags(build_parser().parse_args(["train", *argv]))


def test_flags_are_the_fields_and_the_old_spellings_still_work():
    assert _flags(["--batch-size", "8", "--num-filters", "16"]) == \
        {"batch_size": 8, "num_filters": 16}
    assert _flags(["--batch", "8", "--filters", "16"]) == {"batch_size": 8, "num_filters": 16}
    assert _flags(["--normalise-advantages"]) == {"normalise_advantages": True}
    assert _flags(["--normalize-advantages", "off"]) == {"normalise_advantages": False}


def test_an_old_config_key_is_read_as_the_renamed_field():
    lc = LearnerConfig.from_dict({"algo": "qmix", "normalize_advantages": True})
    assert lc.normalise_advantages is True
    assert LearnerConfig.from_dict({"algo": "qmix"}).normalise_advantages is False
