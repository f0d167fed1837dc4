"""Learning, end to end: demonstrations -> reduced keyframes -> groups -> task model.

This module only wires the stages together and writes their results into the
task-model graph; each stage lives in its own module. It never imports ortools, and
networkx and the attribute constraints (scipy.stats) only when it learns, so that
``import kfsem_csp`` for reproducing alone does not load them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..config import LearningConfig
from ..errors import InconsistentDemonstrationsError, KfsemError
from ..model.constraints import Constraint, SpatialRelation, StoredEdge
from ..model.task_model import TaskModel
from ..precision import rounded_tree
from ..records import DemonstrationSet
from .grouping import KeyframeGroup, group_keyframes
from .reduction import reduce_demonstration
from .situational import SituationalGroup, find_situational_groups

if TYPE_CHECKING:
    import networkx as nx

    from .attribute_constraints import Observations

__all__ = ["learn"]

_EFFECTS = {"grasp": "grasping", "release": "on the table"}


def _plain(value: Any) -> Any:
    """numpy scalars to Python ones, so the graph holds JSON types only."""
    return value.item() if isinstance(value, np.generic) else value


def _observations(demos: DemonstrationSet, objects: dict[str, tuple[str, ...]]) -> Observations:
    table: dict[str, dict[str, tuple]] = {}
    for group, ids in objects.items():
        row = {}
        for name in demos.attributes:
            row[name] = tuple(
                _plain(demo.attribute(name, 0, demo.object_ids.index(oid)))
                for demo, oid in zip(demos.demonstrations, ids))
        table[group] = row
    return table


def _pose_entry(pose: dict) -> dict:
    return {"position": pose["position"].tolist(), "orientation": pose["orientation"].tolist(),
            "position_std": pose["position_std"].tolist(),
            "angular_std_deg": pose["angular_std_deg"]}


def _keyframe_node(group: KeyframeGroup, order: int, names: list[str],
                   observations: Observations) -> dict:
    effect: dict[str, Any] = {}
    if group.action in _EFFECTS:
        effect["grasp"] = _EFFECTS[group.action]
    if group.action == "change":
        effect["changed"] = sorted({a for m in group.members for a in m.changed_attributes})
    evidence = {
        "demonstrations": names,
        "keyframes": [m.keyframe + 1 for m in group.members],
        "objects": list(group.references),
        "relations": [m.relation for m in group.members],
        "actors": [m.actor for m in group.members],
        "poses": [{"position": p, "orientation": q} for p, q in group.samples],
    }
    if any(m.adopted for m in group.members):  # by the others' agreement (see grouping)
        evidence["adopted"] = [m.adopted for m in group.members]
    if any(m.reconsidered for m in group.members):  # likeness among neighbours (grouping)
        evidence["reconsidered"] = [m.reconsidered for m in group.members]
    if any(m.overruled for m in group.members):  # the majority's relation (grouping)
        evidence["overruled"] = [None if m.overruled is None else list(m.overruled)
                                 for m in group.members]
    if group.name in observations:
        evidence["values"] = {k: list(v) for k, v in observations[group.name].items()}
    assert group.pose is not None  # only the initial group has no pose
    return {"kind": "keyframe", "order": order, "action": group.action,
            "gripper": group.gripper, "frame": group.frame, "pose": _pose_entry(group.pose),
            "effect": effect, "unary": {}, "evidence": evidence}


def _situational_node(group: SituationalGroup, order: int, observations: Observations) -> dict:
    evidence: dict[str, Any] = {"objects": list(group.objects),
                                "alternatives": [list(a) for a in group.alternatives]}
    if any(group.adopted):  # by the other demonstrations' agreement (see situational)
        evidence["adopted"] = list(group.adopted)
    evidence["values"] = {k: list(v) for k, v in observations[group.name].items()}
    return {"kind": "situational", "order": order, "anchor": group.anchor,
            "relation": group.relation, "unary": {}, "evidence": evidence}


def _rounded(graph: nx.MultiDiGraph) -> nx.MultiDiGraph:
    """Every float of the graph to the stored precision, so that a CPU's last-bit
    differences in the linear algebra never reach the model (``precision``)."""
    graph.graph.update(rounded_tree(graph.graph))
    for _, data in graph.nodes(data=True):
        data.update(rounded_tree(data))
    for _, _, data in graph.edges(data=True):
        data.update(rounded_tree(data))
    return graph


def _build_graph(demos: DemonstrationSet, config: LearningConfig, groups: list[KeyframeGroup],
                 situational: list[SituationalGroup]) -> nx.MultiDiGraph:
    import networkx as nx  # on learning only (see the module's docstring)

    names = [d.name for d in demos.demonstrations]
    # An object-frame group has a reference object in every demonstration (grouping checks it).
    objects = {g.name: cast(tuple[str, ...], g.references) for g in groups if g.frame == "object"}
    objects.update({s.name: s.objects for s in situational})
    observations = _observations(demos, objects)
    # the tool frame only when recorded, so that a model without one is written as before
    tool = {} if demos.tool_frame is None else {"tool_frame": demos.tool_frame}
    graph = nx.MultiDiGraph(
        format_version=1, frame=demos.frame, **tool, attributes=dict(demos.attributes),
        config=config.to_dict(),
        demonstrations=[{"name": d.name, "keyframes": d.n_keyframes,
                         "kept": len(groups)} for d in demos.demonstrations])
    initial = groups[0]
    graph.add_node(initial.name, kind="initial", order=1, evidence={
        "demonstrations": names,
        "objects": [list(d.object_ids) for d in demos.demonstrations]})
    for order, group in enumerate(groups[1:], start=2):
        graph.add_node(group.name, **_keyframe_node(group, order, names, observations))
    for order, found in enumerate(situational, start=len(groups) + 1):
        graph.add_node(found.name, **_situational_node(found, order, observations))
        _add_edge(graph, SpatialRelation(
            groups=(found.anchor, found.name), relation=found.relation,
            evidence={"objects": [[objects[found.anchor][i], o]
                                  for i, o in enumerate(found.objects)]}))
    learned = _add_constraints(graph, demos, config, objects, observations)
    from .chance import doubtful_constraints  # on learning only, like the constraints

    doubtful = doubtful_constraints(demos, observations, learned, situational, config)
    if doubtful:  # a model with nothing doubtful is written as before
        graph.graph["doubtful"] = [{"about": what, "chance": chance} for what, chance in doubtful]
    return _rounded(graph)


def _spreads(demos: DemonstrationSet) -> dict[str, float]:
    """Per continuous attribute, the standard deviation of its values over every object of
    every demonstration's first keyframe (what a group's own spread is judged against)."""
    spreads = {}
    for name in demos.continuous_attributes:
        values = np.concatenate([d.continuous[name][0] for d in demos.demonstrations
                                 if name in d.continuous])
        values = values[~np.isnan(values)]
        spreads[name] = float(values.std()) if values.size > 1 else 0.0
    return spreads


def _add_constraints(graph: nx.MultiDiGraph, demos: DemonstrationSet, config: LearningConfig,
                     objects: dict[str, tuple[str, ...]], observations: Observations
                     ) -> list[Constraint]:
    """Write the attribute and identity constraints into the graph; returns them (domains
    first, then edges, as the model lists them)."""
    from .attribute_constraints import (  # on learning only: it loads scipy.stats and networkx
        equality_constraints,
        identity_constraints,
        linear_constraints,
        order_constraints,
        unary_constraints,
    )

    unary = unary_constraints(observations, demos.attributes, config, _spreads(demos))
    for domain in unary:
        graph.nodes[domain.group]["unary"][domain.attribute] = domain.to_json()
    identities = identity_constraints(objects)
    linear = linear_constraints(observations, demos.attributes, identities, config)
    pairs = [*equality_constraints(observations, demos.attributes, unary, identities, config),
             *linear, *order_constraints(observations, demos.attributes, identities, linear, config,
                                         unary),
             *identities]
    for pair in pairs:
        _add_edge(graph, pair)
    return [*unary, *pairs]


def _add_edge(graph: nx.MultiDiGraph, constraint: StoredEdge) -> None:
    graph.add_edge(constraint.source, constraint.target, key=constraint.id,
                   **constraint.to_json())


def learn(demonstrations: DemonstrationSet, *, config: LearningConfig | None = None) -> TaskModel:
    """Learn a task model from keyframe demonstrations (paper sections 3.1-3.5).

    Parameters
    ----------
    demonstrations
        As returned by :func:`~kfsem_csp.load_demonstrations`.
    config
        Thresholds; ``LearningConfig()`` (the paper's defaults) when omitted.

    Returns
    -------
    TaskModel
        The declarative task model; ``model.graph`` is its networkx graph.

    Raises
    ------
    InconsistentDemonstrationsError
        When the demonstrations keep different numbers of object-centric
        keyframes, a group does not play one role in every demonstration, or
        no demonstration has any object-centric keyframe.
    """
    if not isinstance(demonstrations, DemonstrationSet):
        raise KfsemError(
            f"learn() takes a DemonstrationSet, got {type(demonstrations).__name__}; "
            "read a file with kfsem_csp.load_demonstrations(path) first")
    config = config or LearningConfig()
    try:
        kept = [reduce_demonstration(demo, i, config)
                for i, demo in enumerate(demonstrations.demonstrations)]
        if all(len(frames) == 1 for frames in kept):
            raise InconsistentDemonstrationsError(
                "no demonstration changes anything: in every one, each keyframe after the "
                "first grasps, releases and changes no object, so there is no task to learn. "
                "Record the keyframes where the robot grasps or releases an object (gripper "
                "closed or open, or objects marked held) or where an attribute changes.")
        groups = group_keyframes(demonstrations, kept, config)
    except InconsistentDemonstrationsError as error:
        if demonstrations.source is None:
            raise
        # The reasons name demonstrations and keyframes; the file they are in comes first.
        raise InconsistentDemonstrationsError(
            f"file '{demonstrations.source}': {error}",
            place=error.place.at(file=demonstrations.source)) from None
    situational = find_situational_groups(demonstrations, groups, config)
    return TaskModel(_build_graph(demonstrations, config, groups, situational))
