"""What the options say, as the library's records: learning settings (``--config``),
operator rules (``--pin``, ``--exclude``, ``--relax``, ``--workspace-*``) and the objective
(``--objective``, ``--start``, ``--base``, ``--weight``)."""

from __future__ import annotations

import argparse
import json

from ..config import LearningConfig
from ..errors import KfsemError, ObjectiveError
from ..io.inputs import _read_json
from ..records import point
from ..reproduce.objectives import BaseDistance, NotInGoal, Travel, Weights
from ..reproduce.rules import Rules


def _config(setting: str | None) -> LearningConfig | None:
    """A LearningConfig from a JSON object given inline or in a file (unknown keys: error)."""
    if setting is None:
        return None
    inline = setting.lstrip().startswith("{")
    where = "the learning settings given to --config" if inline else f"learning settings '{setting}'"
    try:  # a file is read as every input is: bounded, strict JSON or YAML
        settings = json.loads(setting) if inline else _read_json(setting)[0]
    except (ValueError, RecursionError) as error:  # InputFormatError is a ValueError
        raise KfsemError(f"cannot read {where}: {error}; give a JSON object such as "
                         "'{\"range_rule\": \"min_max\"}' or the path of a file holding one"
                         ) from None
    if not isinstance(settings, dict):
        raise KfsemError(f"{where} must be a JSON object of settings, "
                         "e.g. {\"range_rule\": \"min_max\"}")
    try:
        return LearningConfig.from_dict(settings)
    except TypeError as error:
        raise KfsemError(f"{where}: {error}") from None


def _rules(args: argparse.Namespace) -> Rules | None:
    """The operator's rules from --pin, --exclude, --relax and --workspace-*; None if none."""
    rules = Rules.from_text(pins=args.pin, exclude=args.exclude, relax=args.relax,
                            box=args.workspace_box, sphere=args.workspace_sphere)
    return None if rules == Rules() else rules


def _point(text: str, option: str) -> tuple[float, float, float]:
    try:
        return point([float(v) for v in text.split(",")], option, ObjectiveError)
    except ValueError:  # a word, or not three finite numbers (a KfsemError is a ValueError)
        raise ObjectiveError(f"{option} {text!r}: write X,Y,Z in metres, e.g. 0,0,0.3") from None


_ORIGIN = "0,0,0"


def _objective(args: argparse.Namespace) -> list | None:
    """The objective terms of --objective (summed) and --weight; None if none."""
    terms: list = []
    for name in args.objective or ():
        if name == "travel":
            terms.append(Travel(_point(args.start or _ORIGIN, "--start")))
        elif name == "base-distance":
            terms.append(BaseDistance(_point(args.base or _ORIGIN, "--base")))
        else:
            terms.append(NotInGoal())
    if args.weight:
        weights: dict[str, float] = {}
        for text in args.weight:
            obj, sign, cost = text.partition("=")
            if obj.strip() in weights:
                raise ObjectiveError(f"--weight {text!r}: {obj.strip()} has a weight already; "
                                     "give each object one --weight")
            try:
                weights[obj.strip()] = float(cost)
            except ValueError:
                raise ObjectiveError(f"--weight {text!r}: write OBJECT=COST, e.g. "
                                     "--weight O3=0.5 (metres of travel)") from None
            if not sign or not obj.strip():
                raise ObjectiveError(f"--weight {text!r}: write OBJECT=COST")
        terms.append(Weights(objects=weights))
    return terms or None
