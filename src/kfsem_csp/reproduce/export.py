"""A task model in a scene as a self-contained CP-SAT model, to solve without kfsem.

:func:`cp_model` compiles every learned constraint (and the operator's rules) over the
whole scene: each group's variable ranges over every object (no domain is cut), every
constraint is enforced by its own Boolean literal, named by the constraint's id, and
every literal is an assumption. So the model is valid for any scene, a feasible one
solves to its groupings, and an infeasible one makes CP-SAT's own
``sufficient_assumptions_for_infeasibility`` name a set of constraints no grouping
meets. The model's ``name`` is a JSON header saying which object each value stands for.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import KfsemError
from ..io.outputs import write_text_atomically
from ..model.task_model import TaskModel
from ..records import Scene
from .compiler import selecting_constraints
from .encoding import encode
from .masks import MaskCache
from .rules import Rules, apply_rules

if TYPE_CHECKING:
    from ortools.sat.python import cp_model as cp_sat

__all__ = ["cp_model", "export_cp_model", "HEADER_FORMAT"]

#: The ``format`` of the JSON header in an exported model's ``name``.
HEADER_FORMAT = "kfsem.cp-model/1"


def cp_model(model: TaskModel, scene: Scene, *, rules: Rules | None = None) -> cp_sat.CpModel:
    """The task in ``scene`` as a CP-SAT model of its own (see the module doc).

    Variables: one integer per object-selecting group, named by the group, whose value is
    an object's index in the scene (objects in natural id order, as the header lists
    them); one Boolean per constraint, named by its id, each an assumption. A search
    strategy (groups in order, smallest index first) makes a single-worker, fixed-search
    solve find the groupings in the order kfsem gives them.

    Raises
    ------
    KfsemError
        When the scene has no objects (no variable could have a value).
    """
    from ortools.sat.python import cp_model as cp_sat

    model = apply_rules(model, rules, scene)
    if scene.n_objects == 0:
        raise KfsemError(f"scene '{scene.source or '<memory>'}' has no objects, so there is "
                         "nothing for the task's groups to select; add the scene's objects")
    groups = tuple(model.object_groups)
    everything = np.arange(scene.n_objects)
    problem = encode(groups, selecting_constraints(model), {g: everything for g in groups},
                     MaskCache(model, scene))
    exported = problem.cp_model  # built for this call alone: added to, not copied
    exported.add_assumptions(problem.literals)
    exported.add_decision_strategy([problem.variables[g] for g in groups], cp_sat.CHOOSE_FIRST,
                                   cp_sat.SELECT_MIN_VALUE)
    exported.name = json.dumps({
        "format": HEADER_FORMAT, "scene": scene.source or None, "frame": scene.frame,
        "groups": list(groups), "objects": list(scene.object_ids),
        "assumptions": [guard.constraint.id for guard in problem.guards]},
        ensure_ascii=False)
    return exported


def export_cp_model(model: TaskModel, scene: Scene, path: str | Path, *,
                    rules: Rules | None = None) -> None:
    """Write :func:`cp_model` to ``path`` as protobuf text (``CpModelProto``), atomically."""
    write_text_atomically(path, str(cp_model(model, scene, rules=rules).proto))
