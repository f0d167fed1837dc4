"""The declarative task model, a networkx graph.

The graph is the contract between learning and reproduction: reproduction
reads nothing else. Its schema is documented in ``docs/model-schema.md``.
Nodes are keyframe groups (``c1``, ``c2``, ...) in order; every constraint is
either a node's unary domain entry or an edge of a ``MultiDiGraph`` whose key
is the constraint's id, so that every constraint has one name that an
explanation can refer to. All attribute values are JSON types (lists, not
tuples), so a saved model loads back equal.
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import networkx as nx

from ..config import LearningConfig
from ..errors import ModelFileError
from .constraints import Constraint, ObjectConstraint, domain_kind, edge_kind
from .constraints.base import frozen
from .groups import Group

__all__ = ["TaskModel", "MODEL_FORMAT"]

K = TypeVar("K", bound=Constraint)

MODEL_FORMAT = "kfsem.model/1"


class TaskModel:
    """A learned task: the graph plus read-only views of it.

    The model is immutable: it keeps its own copy of the graph it is given,
    and every accessor returns a copy or a read-only view, so that changing
    what a caller got never changes the model. Two models are equal when
    their graphs hold the same nodes, edges and attributes (what
    :func:`~kfsem_csp.save_model` writes). Build one from a file or a dict with
    :func:`~kfsem_csp.load_model` / :func:`~kfsem_csp.model_from_dict`, which
    validate it completely.
    """

    def __init__(self, graph: nx.MultiDiGraph) -> None:
        self._adopt(copy.deepcopy(graph))

    @classmethod
    def adopting(cls, graph: nx.MultiDiGraph) -> TaskModel:
        """A model that takes ``graph`` itself, not a copy: for a graph just built that no
        one else holds (a learned one), whose copy costs as much as building it."""
        model = cls.__new__(cls)
        model._adopt(graph)
        return model

    def _adopt(self, graph: nx.MultiDiGraph) -> None:
        self._graph = graph
        self._nodes = {name: frozen(data) for name, data in self._graph.nodes(data=True)}
        # A hand-built graph is checked only when saved or validated: do not fail here.
        self._order = sorted(self._graph.nodes, key=lambda n: self._graph.nodes[n].get("order", 0))

    @property
    def graph(self) -> nx.MultiDiGraph:
        """A copy of the networkx graph (nodes: groups, edges keyed by constraint id)."""
        return copy.deepcopy(self._graph)

    @property
    def frame(self) -> str:
        return self._graph.graph["frame"]

    @property
    def attributes(self) -> dict[str, str]:
        """The attribute schema learned from: name -> "discrete" | "continuous"."""
        return dict(self._graph.graph["attributes"])

    @property
    def demonstration_names(self) -> list[str]:
        """The names of the demonstrations the model was learned from, in file order."""
        return [d["name"] for d in self._graph.graph.get("demonstrations", [])]

    @functools.cached_property
    def config(self) -> LearningConfig:
        """The settings learned with (built once: every mask of every solve asks for them)."""
        return LearningConfig.from_stored(self._graph.graph["config"])

    @property
    def groups(self) -> list[str]:
        """Every group name in order (c1 first)."""
        return list(self._order)

    def group(self, name: str) -> Group:
        """A group as a frozen record (``KeyError`` for an unknown group)."""
        return self._groups[name]

    @functools.cached_property
    def _groups(self) -> dict[str, Group]:
        domains: dict[str, list[ObjectConstraint]] = {name: [] for name in self._order}
        for constraint in self._constraints:
            if isinstance(constraint, ObjectConstraint):
                domains[constraint.group].append(constraint)
        return {name: Group.from_node(name, self._nodes[name], tuple(domains[name]))
                for name in self._order}

    @property
    def keyframe_groups(self) -> list[str]:
        """Groups with a robot pose, in keyframe order (c1 excluded)."""
        return [g for g in self._order if self._nodes[g]["kind"] == "keyframe"]

    @property
    def object_groups(self) -> list[str]:
        """Groups that select a scene object (one CP-SAT variable each)."""
        return [g for g in self._order if self._nodes[g].get("frame") == "object"
                or self._nodes[g]["kind"] == "situational"]

    @functools.cached_property
    def _constraints(self) -> tuple[Constraint, ...]:
        return tuple(self._all_constraints())

    def _all_constraints(self) -> Iterator[Constraint]:
        for name in self._order:
            for attribute, entry in self._nodes[name].get("unary", {}).items():
                kind = self._kind(domain_kind, entry.get("kind"), f"unary:{name}:{attribute}")
                yield kind.from_json((name,), {"attribute": attribute, **entry})
        for u, v, key, data in self._graph.edges(keys=True, data=True):
            yield self._kind(edge_kind, data.get("kind"), key).from_json((u, v), data)

    @staticmethod
    def _kind(find: Callable[[str], type[K]], tag: Any, where: str) -> type[K]:
        try:
            return find(tag)
        except (KeyError, TypeError):
            raise ModelFileError(
                f"constraint '{where}' has kind {tag!r}, which no registered constraint kind "
                "has; register the kind (kfsem_csp.model.constraints.register) or fix the "
                "model") from None

    def constraints(self) -> Iterator[Constraint]:
        """Every constraint: unary ones in group order, then edges in file order."""
        return iter(self._constraints)

    def constraint(self, constraint_id: str) -> Constraint:
        for constraint in self._constraints:
            if constraint.id == constraint_id:
                return constraint
        raise KeyError(constraint_id)

    def to_dict(self) -> dict[str, Any]:
        """The JSON document :func:`~kfsem_csp.save_model` writes."""
        data = nx.node_link_data(self._graph, edges="edges")
        data["nodes"].sort(key=lambda node: node["order"])
        return {"format": MODEL_FORMAT, **data}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TaskModel):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __repr__(self) -> str:
        return (f"TaskModel(groups={self.groups}, "
                f"constraints={sum(1 for _ in self.constraints())})")
