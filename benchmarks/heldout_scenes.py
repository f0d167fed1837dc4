"""Held-out scenes for the bundled models, written from the task description alone.

This generator shares no code and no layout with the project's own generators
(``instances/generate.py``, the other ``benchmarks/`` scripts): it was written from the
scene format (docs/formats.md), the bundled models' constraints and the shapes of issue 26,
so that its scenes do not share their blind spots. It needs numpy only.

``scene(task, n_objects, variant, seed)`` gives a ``kfsem.scene/1`` document for
``models/<task>.json`` (task: ``sorting``, ``serving``, ``stacking``) with exactly
``n_objects`` objects, ids ``O1`` ... ``On`` (natural order), and ``expected(...)`` the
number of groupings it has by construction. Every scene is deterministic for a seed; the
seed shuffles which object gets which id and where it stands, never what the count is.

The models, in short:

- **sorting**: three toys c2, c4, c6 (category toy, instance geometric) of one shape, each
  1 cm smaller than the one before within 3 mm (``linear:c2-c4:size``,
  ``linear:c4-c6:size``, slope 1, intercept -0.01, tolerance 0.003), and one red table
  (furniture, table, red, rectangle, size 0.295-0.305) that c3, c5 and c7 share. No spatial
  relation.
- **serving**: a fruit c2 on or in a light brown box c4, a sphere fruit c5 on or in c4
  too, a sphere fruit c6 on a green plate c3; c5 and c6 of the same instance and colour and
  sizes within 3 mm; all five objects different. (When this generator was written c5 stood
  *next to* c2 instead; the model now learns the box's other fruit, its container mate.
  Every count below is for the model as it is: only ``crowded`` changed, from 5 to 3.)
- **stacking**: a cube c2 (toy, geometric, size 0.035-0.045) and a cylinder c3 (toy,
  geometric, size 0.025-0.035) of the same colour.

Variants (``VARIANTS``), and why each is hard for an engine that searches the groups in
model order and narrows with each learned constraint on its own (arc consistency per
constraint):

``none``
    The joint failure of issue 26. Between one pair of groups every constraint on its own
    leaves every object a partner, and only their conjunction leaves none, so arc
    consistency per constraint prunes nothing and every first choice is a dead end.
    Sorting: shape A (octagon) only at 8/6/4 cm, shape B (rectangle prism) only at
    7/5/3 cm (within 0.4 mm): each toy has a same-shape partner and one 1 cm smaller (or
    larger), never one toy that is both. Serving: box fruits and plate fruits take
    instance (apple, peach), colour (red, yellow) and size (7, 6 cm) so that box kinds have
    an odd and plate kinds an even number of "second" values: every box fruit shares each
    attribute, and two at a time, with some plate fruit, never all three. Stacking has one
    pair constraint, so the conjunction is of the unary size ranges with the colour:
    in-range cubes share colours only with cylinders too large, in-range cylinders only
    with cubes too large. 0 groupings.
``highest``
    ``none`` plus exactly one grouping, made of the objects with the highest ids, so a
    search in id order meets it last (sorting: the red table and three stars of 6/5/4 cm,
    c2 = On; serving: a box holding a banana (On, c2) and a lemon (c5), and a plate with a
    lemon (c6); stacking: a gold cylinder and a gold cube, c2 = On). 1 grouping.
``near_miss``
    Every wrong pair misses a tolerance by 0.5 mm, on both sides, and every right pair
    passes it by 0.5 mm, on both sides: a test of the float comparisons at the bounds, and
    no pruning from coarse bounds. Sorting: shape ladders whose same-shape sizes differ by
    6.5 or 13.5 mm (3.5 mm off the 10 mm step) and differ from the other shape's by 7.5 or
    12.5 mm, plus a star chain 80/67.5/60 mm and a heart chain 80/72.5/60 mm: 2 groupings.
    Serving: box apples of 65 mm against plate apples of 61.5 and 68.5 mm (peaches
    likewise), plus a lime (50 against 52.5 mm) and a plum (55 against 52.5 mm), each in a
    box of four fruits, so 3 choices of c2 each: 6 groupings. Stacking: cubes at 35.5 and
    44.5 mm and cylinders at 25.5 and 34.5 mm whose colour partners lie at 34.5/45.5 and
    24.5/35.5 mm, plus a gold and a silver pair just inside the ranges: 2 groupings.
``triple``
    Each pair of groups (or of constraints) has solutions; only three together fail.
    Sorting: per shape the sizes come in separated pairs one step apart (A: 8,7 | 5,4;
    B: 7,6 | 4,3; C: 6,5 | 3,2 cm), so c2-c4 and c4-c6 each have many solutions but no
    shape has three consecutive steps; every size level exists in some shape, so per
    constraint nothing is pruned, and each choice of c2 dies one group deeper. (The chain
    is a tree, so arc consistency on the pairs' conjunctions does decide it.) Serving:
    the box fruits are the joint-failure kinds above, and sphere fruits lying loose on the
    table, far from every box, are exactly the plate kinds: c5 has a c2 neighbour or a c6
    match, never both, and each pair (c2, c5) and (c5, c6) is satisfiable. Stacking: the
    core spans three constraints whose every pair is satisfiable: in-range geometric cubes
    share colours only with wooden cylinders, geometric cylinders only with cubes too
    large. 0 groupings.
``crowded``
    Many identical objects, clutter of other categories, and (serving) spatial relations
    that hold for many pairs. Sorting: identical joint-failure toys packed 2 mm apart,
    plush toys of the sizes that would close the chains, tables of other colours and a red
    table of the wrong size, and three identical stars of each of 6/5/4 cm at the highest
    ids: 27 groupings. Serving: boxes side by side in rows 1 cm apart, so fruits in
    neighbouring boxes are next to each other too, all of joint-failure kinds, except one
    lemon in the second box of the first row (against the first box) matched by one plate
    lemon: c2 is one of the 3 other fruits in the lemon's box (the 2 of the first box across
    the gap are its neighbours, but not in its box), so 3 groupings, placed at the highest
    ids. Stacking: cubes stacked on cylinders (towers),
    4 colours drawn at random, sugar cubes and wooden cylinders as clutter: every pair of
    an in-range cube and an in-range cylinder of one colour is a grouping, counted per
    colour.

Also ``repetitions_scene(n, seed)``, a stacking scene of many colours whose largest number
of disjoint repetitions, ``expected_repetitions(n, seed)``, is the sum over colours of the
fewer of its in-range cubes and cylinders (every same-colour pair is a grouping, so that
per-colour bound is reached); and ``spatial_failure_scene(n, seed)``, a serving scene with
no grouping because no box holds a second fruit: each box holds one fruit of a plate
fruit's kind, and a matching fruit lies outside the box wall, 8 cm from it (not in the box,
and beyond the reach of "next to", 5 cm plus 3 x 5 mm of sensor noise).

Poses: metres on a table top at z = 0, every object resting on the table or on or in the
object the layout puts it on or in; bounding boxes never overlap otherwise. Run as a script
(``python benchmarks/heldout_scenes.py``) it prints, per task and variant at 100 and 1,000
objects, the expected count, what ``kf.enumerate_groupings`` found and how long it took.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

TASKS = ("sorting", "serving", "stacking")
VARIANTS = ("none", "highest", "near_miss", "triple", "crowded")
MIN_OBJECTS = 30

_TOY_COLORS = ("red", "blue", "green", "yellow", "orange", "purple", "pink", "dark green", "white", "black")
_STACK_COLORS = (
    "red", "blue", "green", "yellow", "orange", "purple", "pink", "white", "black", "brown", "grey", "cyan",
)
_MANY_COLORS = _STACK_COLORS + (
    "magenta", "navy", "olive", "teal", "maroon", "beige", "lime", "turquoise", "violet", "indigo",
    "coral", "salmon", "khaki", "lavender", "mint", "ochre", "rust", "cream", "charcoal", "ivory",
)


@dataclass(frozen=True)
class _Objects:
    """Objects as columns. ``position`` is absolute where ``cell`` is -1, else an offset
    from the centre of the object's cell (objects of one cell stand together)."""

    category: np.ndarray
    instance: np.ndarray
    color: np.ndarray
    shape: np.ndarray
    size: np.ndarray
    position: np.ndarray
    extent: np.ndarray
    yaw: np.ndarray
    cell: np.ndarray

    def __len__(self) -> int:
        return len(self.size)

    def take(self, index: np.ndarray) -> _Objects:
        return _Objects(*(getattr(self, name)[index] for name in _FIELDS))


_FIELDS = ("category", "instance", "color", "shape", "size", "position", "extent", "yaw", "cell")


def _objects(
    count: int,
    *,
    category: object,
    instance: object,
    color: object,
    shape: object,
    size: object,
    extent: object,
    position: object = (0.0, 0.0, 0.0),
    cell: object = -1,
) -> _Objects:
    """``count`` objects, every column broadcast from a scalar, a row or one value each."""

    def text(value: object) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, dtype=object), (count,)).copy()

    def rows(value: object) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, dtype=float), (count, 3)).copy()

    return _Objects(
        text(category), text(instance), text(color), text(shape),
        np.broadcast_to(np.asarray(size, dtype=float), (count,)).copy(),
        rows(position), rows(extent), np.zeros(count),
        np.broadcast_to(np.asarray(cell, dtype=np.int64), (count,)).copy(),
    )


def _concat(*parts: _Objects) -> _Objects:
    return _Objects(*(np.concatenate([getattr(part, name) for part in parts]) for name in _FIELDS))


def _cycle(values: tuple, count: int) -> np.ndarray:
    """``count`` values repeating ``values`` in order (each value count // len times or one more)."""
    return np.asarray(values, dtype=object)[np.arange(count) % len(values)]


# ---------------------------------------------------------------- layout


def _jitter(rng: np.random.Generator, width: float, count: int) -> np.ndarray:
    """Size noise, in whole hundredths of a millimetre, so that stacked heights add up exactly as written."""
    return np.round(rng.uniform(-width, width, count), 5)



def _arrange(objects: _Objects, pitch: tuple[float, float], rng: np.random.Generator) -> _Objects:
    """Puts each cell at its own place of a grid (seeded order) in front of the robot."""
    cells = np.unique(objects.cell[objects.cell >= 0])
    columns = max(1, math.ceil(math.sqrt(len(cells))))
    slot = rng.permutation(len(cells))
    centres = np.column_stack([0.3 + pitch[0] * (slot // columns), pitch[1] * (slot % columns)])
    which = np.searchsorted(cells, objects.cell)
    placed = objects.cell >= 0
    position = objects.position.copy()
    position[placed, :2] += centres[which[placed]]
    return replace(objects, position=position)


def _with_yaw(objects: _Objects, rng: np.random.Generator, largest: float) -> _Objects:
    """Small turns about z for free-standing toys; the grid pitch leaves room for them."""
    return replace(objects, yaw=rng.uniform(-largest, largest, len(objects)))


def _front_row(objects: _Objects) -> _Objects:
    """Tables in a row in front of the toys' grid (y < 0), 5 cm apart."""
    x = 0.5 + np.cumsum(objects.extent[:, 0] + 0.05) - objects.extent[:, 0] / 2
    position = np.column_stack([x, np.full(len(objects), -0.3), objects.extent[:, 2] / 2])
    return replace(objects, position=position, cell=np.full(len(objects), -1))


# ---------------------------------------------------------------- sorting


def _table(count: int = 1, color: str = "red", size: float = 0.3, instance: str = "table") -> _Objects:
    return _objects(
        count, category="furniture", instance=instance, color=color, shape="rectangle", size=size,
        extent=(size, 0.12, 0.005),
    )


def _toys(
    sizes: np.ndarray, shapes: np.ndarray, instance: object = "geometric", colors: object = None
) -> _Objects:
    sizes = np.asarray(sizes, dtype=float)
    count = len(sizes)
    color = _cycle(_TOY_COLORS, count) if colors is None else colors
    return _objects(
        count, category="toy", instance=instance, color=color, shape=shapes, size=sizes,
        extent=np.repeat(sizes[:, None], 3, axis=1),
        position=np.column_stack([np.zeros((count, 2)), sizes / 2]),
    )


def _classes(table: tuple[tuple[str, float], ...], count: int) -> tuple[np.ndarray, np.ndarray]:
    """Shapes and sizes (m) of ``count`` toys, the (shape, size in cm) classes in turn."""
    shapes = _cycle(tuple(shape for shape, _ in table), count)
    sizes = np.asarray([size for _, size in table])[np.arange(count) % len(table)] / 100
    return shapes, sizes


_JOINT = (("octagon", 8), ("octagon", 6), ("octagon", 4), ("rectangle prism", 7), ("rectangle prism", 5),
          ("rectangle prism", 3))
_NEAR = tuple(("octagon", size) for size in (8.0, 6.65, 6.0, 4.65, 4.0)) + tuple(
    ("rectangle prism", size) for size in (7.25, 5.9, 5.25, 3.9, 3.25)
)
_TRIPLE = tuple(("octagon", size) for size in (8, 7, 5, 4)) + tuple(
    ("rectangle prism", size) for size in (7, 6, 4, 3)
) + tuple(("cylinder", size) for size in (6, 5, 3, 2))
_NOISE = 0.0004  # sizes within 0.4 mm of their class: 1 cm steps stay well inside 3 mm


def _sorting(n: int, variant: str, rng: np.random.Generator) -> tuple[_Objects, _Objects, int]:
    """(shuffled objects, objects that keep the highest ids in order, groupings)."""
    if variant == "none":
        shapes, sizes = _classes(_JOINT, n - 1)
        return _concat(_table(), _toys(sizes + _jitter(rng, _NOISE, n - 1), shapes)), _empty(), 0
    if variant == "highest":
        shapes, sizes = _classes(_JOINT, n - 4)
        body = _toys(sizes + _jitter(rng, _NOISE, n - 4), shapes)
        stars = _toys(np.array([0.04, 0.05, 0.06]) + _jitter(rng, _NOISE, 3), np.array(["star"] * 3))
        return body, _concat(_table(), stars), 1
    if variant == "near_miss":
        chain_sizes = np.array([0.08, 0.0675, 0.06, 0.08, 0.0725, 0.06])
        chains = _toys(chain_sizes, np.array(["star"] * 3 + ["heart"] * 3))
        shapes, sizes = _classes(_NEAR, n - 7)
        return _concat(_table(), chains, _toys(sizes, shapes)), _empty(), 2
    if variant == "triple":
        shapes, sizes = _classes(_TRIPLE, n - 1)
        return _concat(_table(), _toys(sizes + _jitter(rng, _NOISE, n - 1), shapes)), _empty(), 0
    # crowded: identical toys, lookalikes of another instance, tables of other kinds.
    copies = 3
    stars = _toys(np.repeat([0.04, 0.05, 0.06], copies), np.array(["star"] * 3 * copies))
    clutter_tables = _concat(_table(2, "blue"), _table(1, "green"), _table(1, "red", 0.25))
    rest = n - 1 - len(stars) - len(clutter_tables)
    plush_count = rest // 5
    plush_shapes, plush_sizes = _classes((("octagon", 7), ("octagon", 5), ("rectangle prism", 6),
                                          ("rectangle prism", 4)), plush_count)
    shapes, sizes = _classes(_JOINT, rest - plush_count)
    body = _concat(clutter_tables, _toys(plush_sizes, plush_shapes, instance="plush"), _toys(sizes, shapes))
    return body, _concat(_table(), stars), copies**3


def _empty() -> _Objects:
    return _toys(np.zeros(0), np.zeros(0, dtype=object))


def _lay_out_sorting(objects: _Objects, variant: str, rng: np.random.Generator) -> _Objects:
    tables = objects.category == "furniture"
    toys = objects.take(~tables)
    toys = replace(toys, cell=np.arange(len(toys)))
    if variant == "crowded":
        toys = _arrange(toys, (0.082, 0.082), rng)  # 8 cm toys, unturned, 2 mm apart
    else:
        toys = _arrange(_with_yaw(toys, rng, 0.2), (0.1, 0.1), rng)  # turned by 0.2 rad they need 9.5 cm
    out = _concat(_front_row(objects.take(tables)), toys)
    order = np.concatenate([np.flatnonzero(tables), np.flatnonzero(~tables)])
    return out.take(np.argsort(order, kind="stable"))


# ---------------------------------------------------------------- stacking


def _stack_toys(shape: str, sizes: np.ndarray, colors: np.ndarray, instance: str = "geometric") -> _Objects:
    return _toys(sizes, np.array([shape] * len(sizes), dtype=object), instance=instance, colors=colors)


def _stacking(n: int, variant: str, rng: np.random.Generator) -> tuple[_Objects, _Objects, int]:
    first, second = _STACK_COLORS[:6], _STACK_COLORS[6:]
    quarter = [(n - k + 3) // 4 for k in range(4)]  # four classes, sizes summing to n
    if variant in ("none", "highest"):
        if variant == "highest":
            quarter = [(n - 2 - k + 3) // 4 for k in range(4)]
        body = _concat(
            _stack_toys("cube", 0.04 + _jitter(rng, 0.003, quarter[0]), _cycle(first, quarter[0])),
            _stack_toys("cylinder", 0.03 + _jitter(rng, 0.003, quarter[1]), _cycle(second, quarter[1])),
            _stack_toys("cylinder", 0.045 + _jitter(rng, 0.002, quarter[2]), _cycle(first, quarter[2])),
            _stack_toys("cube", 0.055 + _jitter(rng, 0.003, quarter[3]), _cycle(second, quarter[3])),
        )
        if variant == "none":
            return body, _empty(), 0
        gold = np.array(["gold"], dtype=object)
        return body, _concat(_stack_toys("cylinder", np.array([0.03]), gold),
                             _stack_toys("cube", np.array([0.04]), gold)), 1
    if variant == "near_miss":
        quarter = [(n - 4 - k + 3) // 4 for k in range(4)]
        inside_cube = np.resize([0.0355, 0.0445], quarter[0])
        inside_cylinder = np.resize([0.0255, 0.0345], quarter[1])
        body = _concat(
            _stack_toys("cube", inside_cube, _cycle(first, quarter[0])),
            _stack_toys("cylinder", np.resize([0.0245, 0.0355], quarter[2]), _cycle(first, quarter[2])),
            _stack_toys("cylinder", inside_cylinder, _cycle(second, quarter[1])),
            _stack_toys("cube", np.resize([0.0345, 0.0455], quarter[3]), _cycle(second, quarter[3])),
            _stack_toys("cube", np.array([0.0355, 0.0445]), np.array(["gold", "silver"], dtype=object)),
            _stack_toys("cylinder", np.array([0.0345, 0.0255]), np.array(["gold", "silver"], dtype=object)),
        )
        return body, _empty(), 2
    if variant == "triple":
        body = _concat(
            _stack_toys("cube", 0.04 + _jitter(rng, 0.003, quarter[0]), _cycle(first, quarter[0])),
            _stack_toys("cylinder", 0.03 + _jitter(rng, 0.003, quarter[1]), _cycle(first, quarter[1]),
                        instance="wooden"),
            _stack_toys("cylinder", 0.03 + _jitter(rng, 0.003, quarter[2]), _cycle(second, quarter[2])),
            _stack_toys("cube", 0.055 + _jitter(rng, 0.003, quarter[3]), _cycle(second, quarter[3])),
        )
        return body, _empty(), 0
    return _towers(n, rng)


def _towers(n: int, rng: np.random.Generator) -> tuple[_Objects, _Objects, int]:
    """Cubes on cylinders, of 4 colours drawn at random, among sugar cubes and wooden cylinders."""
    colors = np.asarray(_STACK_COLORS[:4], dtype=object)
    clutter = n // 10
    towers = (n - clutter) // 2
    clutter = n - 2 * towers
    cube_color = colors[rng.integers(0, 4, towers)]
    cylinder_color = colors[rng.integers(0, 4, towers)]
    cylinder_size = 0.03 + _jitter(rng, 0.004, towers)
    cube_size = 0.04 + _jitter(rng, 0.004, towers)
    cylinders = _stack_toys("cylinder", cylinder_size, cylinder_color)
    cubes = _stack_toys("cube", cube_size, cube_color)
    on_top = cubes.position.copy()
    on_top[:, 2] = cylinder_size + cube_size / 2
    cubes = replace(cubes, position=on_top, cell=np.arange(towers))
    cylinders = replace(cylinders, cell=np.arange(towers))
    sugar_count = clutter // 2
    sugar = _objects(
        sugar_count, category="food", instance="sugar", color="white", shape="cube", size=0.02,
        extent=(0.02, 0.02, 0.02), position=(0.0, 0.0, 0.01), cell=towers + np.arange(sugar_count),
    )
    wooden_count = clutter - sugar_count
    wooden = _stack_toys(
        "cylinder", np.full(wooden_count, 0.03), cylinder_color[:wooden_count], instance="wooden"
    )
    wooden = replace(wooden, cell=towers + sugar_count + np.arange(len(wooden)))
    count = sum(int(np.sum(cube_color == c)) * int(np.sum(cylinder_color == c)) for c in colors)
    return _concat(cubes, cylinders, sugar, wooden), _empty(), count


def _lay_out_toys(objects: _Objects, rng: np.random.Generator) -> _Objects:
    """Each toy (or tower: its cell) on its own place of a 10 cm grid, turned by up to 0.2 rad."""
    free = objects.cell < 0
    cell = objects.cell.copy()
    cell[free] = cell.max(initial=-1) + 1 + np.arange(int(free.sum()))
    return _arrange(_with_yaw(replace(objects, cell=cell), rng, 0.2), (0.1, 0.1), rng)


# ---------------------------------------------------------------- serving

# (instance, colour, size): box kinds have an odd number of "second" values, plate kinds an even one.
_BOX_KINDS = (
    ("peach", "red", 0.07), ("apple", "yellow", 0.07), ("apple", "red", 0.06), ("peach", "yellow", 0.06),
)
_PLATE_KINDS = (
    ("apple", "red", 0.07), ("apple", "yellow", 0.06), ("peach", "red", 0.06), ("peach", "yellow", 0.07),
)
_BOX_SLOTS = np.array([(-0.05, -0.037), (-0.05, 0.037), (0.05, -0.037), (0.05, 0.037)])
_PLATE_SLOTS = np.array([(-0.06, -0.06), (-0.06, 0.06), (0.06, -0.06), (0.06, 0.06)])
_CELL = 0.4  # pitch of boxes and plates: fruits of different cells are 20 cm or more apart


def _fruits(kinds: list[tuple[str, str, float]], slots: np.ndarray, bottom: float, cell: np.ndarray,
            shape: str = "sphere") -> _Objects:
    instance, color, size = (np.asarray([kind[k] for kind in kinds], dtype=object) for k in range(3))
    size = size.astype(float)
    return _objects(
        len(kinds), category="fruit", instance=instance, color=color, shape=shape, size=size,
        extent=np.repeat(size[:, None], 3, axis=1), cell=cell,
        position=np.column_stack([slots, bottom + size / 2]),
    )


_BOX = dict(category="furniture", instance="box", color="light brown", shape="rectangle", size=0.21,
            extent=(0.21, 0.15, 0.08))
_PLATE = dict(category="kitchen tool", instance="plate", color="green", shape="rectangle", size=0.26,
              extent=(0.26, 0.26, 0.02))
_CUP = dict(category="kitchen tool", instance="cup", color="white", shape="cylinder", size=0.08,
            extent=(0.08, 0.08, 0.08))


def _standing(kind: dict, cells: np.ndarray, offsets: np.ndarray | None = None) -> _Objects:
    """Objects of one kind standing on the table, one per cell (at ``offsets`` within it)."""
    position = np.zeros((len(cells), 3))
    position[:, 2] = kind["extent"][2] / 2
    if offsets is not None:
        position[:, :2] = offsets
    return _objects(len(cells), **kind, position=position, cell=cells)


def _shuffled_kinds(kinds: tuple, cells: int, rng: np.random.Generator) -> list[tuple[str, str, float]]:
    """Every cell gets each of the four kinds once, in a seeded order."""
    order = np.argsort(rng.random((cells, len(kinds))), axis=1).ravel()
    return [kinds[k] for k in order]


def _stations(
    n: int, rng: np.random.Generator, box_kinds: tuple = _BOX_KINDS, plate_kinds: tuple = _PLATE_KINDS,
    loose: bool = False,
) -> _Objects:
    """Boxes of four fruits, plates of four fruits (and, with ``loose``, four fruits lying on the
    table), one per cell, in turn; what is left over is cups. Exactly ``n`` objects."""
    per_round = 14 if loose else 10  # a box and a plate of four fruits each, four loose fruits
    rounds = n // per_round
    boxes_n = plates_n = rounds
    spare = n - per_round * rounds
    if spare >= 5:
        boxes_n += 1
        spare -= 5
    if spare >= 5 and not loose:
        plates_n += 1
        spare -= 5
    loose_n = rounds if loose else 0
    box_cells = np.arange(boxes_n)
    plate_cells = boxes_n + np.arange(plates_n)
    loose_cells = boxes_n + plates_n + np.arange(loose_n)
    cup_cells = boxes_n + plates_n + loose_n + np.arange(spare)
    parts = [
        _standing(_BOX, box_cells),
        _fruits(_shuffled_kinds(box_kinds, boxes_n, rng), np.tile(_BOX_SLOTS, (boxes_n, 1)), 0.01,
                np.repeat(box_cells, 4)),
        _standing(_PLATE, plate_cells),
        _fruits(_shuffled_kinds(plate_kinds, plates_n, rng), np.tile(_PLATE_SLOTS, (plates_n, 1)), 0.02,
                np.repeat(plate_cells, 4)),
        _fruits(_shuffled_kinds(plate_kinds, loose_n, rng), np.tile(_PLATE_SLOTS, (loose_n, 1)), 0.0,
                np.repeat(loose_cells, 4)),
        _standing(_CUP, cup_cells),
    ]
    return _concat(*parts)


def _serving(n: int, variant: str, rng: np.random.Generator) -> tuple[_Objects, _Objects, int]:
    if variant == "none":
        return _stations(n, rng), _empty(), 0
    if variant == "triple":
        return _stations(n, rng, loose=True), _empty(), 0
    if variant == "highest":
        body = _stations(n - 5, rng)
        cell = int(body.cell.max()) + 1
        lemon = ("lemon", "yellow", 0.05)
        tail = _concat(
            _standing(_BOX, np.array([cell])),
            _standing(_PLATE, np.array([cell + 1])),
            _fruits([lemon], np.array([(0.0, 0.0)]), 0.02, np.array([cell + 1])),
            _fruits([lemon], np.array([(0.05, 0.0)]), 0.01, np.array([cell])),
            replace(_fruits([("banana", "yellow", 0.07)], np.array([(-0.05, 0.0)]), 0.01, np.array([cell]),
                            shape="crescent"), extent=np.array([[0.07, 0.04, 0.04]])),
        )
        tail.position[-1, 2] = 0.01 + 0.02  # the banana lies on its side: 4 cm high
        return body, tail, 1
    if variant == "near_miss":
        apple, peach = ("apple", "red", 0.065), ("peach", "yellow", 0.06)
        box = (apple, apple, peach, peach)
        plate = (("apple", "red", 0.0615), ("apple", "red", 0.0685), ("peach", "yellow", 0.0565),
                 ("peach", "yellow", 0.0635))
        body = _stations(n, rng, box, plate)
        boxed = _fruits_in(body, "box")
        plated = _fruits_in(body, "plate")
        box_cells = rng.choice(np.unique(body.cell[boxed]), 2, replace=False)
        box_pick = [int(rng.choice(boxed[body.cell[boxed] == c])) for c in box_cells]
        plate_pick = rng.choice(plated, 2, replace=False)
        valid = [("lime", "green", 0.05), ("plum", "purple", 0.055), ("lime", "green", 0.0525),
                 ("plum", "purple", 0.0525)]
        for index, kind in zip(box_pick + list(plate_pick), valid):
            _set_fruit(body, int(index), kind)
        return body, _empty(), 6
    return _crowded_serving(n, rng)


def _fruits_in(objects: _Objects, instance: str) -> np.ndarray:
    """Indices of the fruits that share a cell with a box (or a plate): the ones in or on it."""
    cells = objects.cell[objects.instance == instance]
    return np.flatnonzero((objects.category == "fruit") & np.isin(objects.cell, cells))


def _set_fruit(objects: _Objects, index: int, kind: tuple[str, str, float]) -> None:
    """Gives one fruit another kind, keeping it where it rests (the arrays are this builder's own)."""
    bottom = objects.position[index, 2] - objects.size[index] / 2
    objects.instance[index], objects.color[index], objects.size[index] = kind
    objects.extent[index] = kind[2]
    objects.position[index, 2] = bottom + kind[2] / 2


def _crowded_serving(n: int, rng: np.random.Generator) -> tuple[_Objects, _Objects, int]:
    """Rows of boxes 1 cm apart (fruits of neighbouring boxes are next to each other), rows of
    plates, cups; one lemon in the second box of a row, against the first, matched on a plate."""
    row = 6
    cups = max(n // 20, n % 5)
    cups += (n - cups) % 5
    units = (n - cups) // 5  # a box or a plate, with its four fruits
    boxes_n = max(2, units // 2)
    plates_n = units - boxes_n
    box_row = np.arange(boxes_n) // row
    plate_row = np.arange(plates_n) // row
    box_offsets = np.column_stack([0.22 * (np.arange(boxes_n) % row), np.zeros(boxes_n)])
    plate_offsets = np.column_stack([0.4 * (np.arange(plates_n) % row), np.zeros(plates_n)])
    box_cells = box_row
    plate_cells = box_row.max() + 1 + plate_row
    cup_cells = plate_cells.max(initial=box_cells.max()) + 1 + np.arange(cups)
    box_fruit_offsets = np.repeat(box_offsets, 4, axis=0) + np.tile(_BOX_SLOTS, (boxes_n, 1))
    plate_fruit_offsets = np.repeat(plate_offsets, 4, axis=0) + np.tile(_PLATE_SLOTS, (plates_n, 1))
    boxes = _standing(_BOX, box_cells, box_offsets)
    box_kinds = _shuffled_kinds(_BOX_KINDS, boxes_n, rng)
    box_fruits = _fruits(box_kinds, box_fruit_offsets, 0.01, np.repeat(box_cells, 4))
    plates = _standing(_PLATE, plate_cells, plate_offsets)
    plate_fruits = _fruits(_shuffled_kinds(_PLATE_KINDS, plates_n, rng), plate_fruit_offsets, 0.02,
                           np.repeat(plate_cells, 4))
    lemon = 4 * 1 + int(rng.integers(0, 2))  # box 1, one of its two slots facing box 0
    plate_lemon = int(rng.integers(0, len(plate_fruits)))
    _set_fruit(box_fruits, lemon, ("lemon", "yellow", 0.065))
    _set_fruit(plate_fruits, plate_lemon, ("lemon", "yellow", 0.065))
    everything = _concat(boxes, box_fruits, plates, plate_fruits, _standing(_CUP, cup_cells))
    # The objects the 3 groupings use, or stand beside them, take the highest ids.
    plate_of_lemon = plate_lemon // 4
    tail = np.concatenate([
        [0, 1], boxes_n + np.arange(8), [5 * boxes_n + plate_of_lemon],
        5 * boxes_n + plates_n + 4 * plate_of_lemon + np.arange(4),
    ])
    rest = np.setdiff1d(np.arange(len(everything)), tail)
    return everything.take(rest), everything.take(tail), 3


# ---------------------------------------------------------------- public


def _check(task: str, n_objects: int, variant: str) -> None:
    if task not in TASKS:
        raise ValueError(f"task {task!r} is not one of {TASKS}")
    if variant not in VARIANTS:
        raise ValueError(f"variant {variant!r} is not one of {VARIANTS}")
    if n_objects < MIN_OBJECTS:
        raise ValueError(f"n_objects is {n_objects}; the held-out scenes need at least {MIN_OBJECTS}")


def _build(task: str, n_objects: int, variant: str, seed: int) -> tuple[_Objects, int]:
    """The scene's objects in id order, laid out, and how many groupings they have."""
    _check(task, n_objects, variant)
    rng = np.random.default_rng([seed, TASKS.index(task), VARIANTS.index(variant)])
    builder = {"sorting": _sorting, "serving": _serving, "stacking": _stacking}[task]
    body, tail, count = builder(n_objects, variant, rng)
    objects = _concat(body.take(rng.permutation(len(body))), tail)
    if len(objects) != n_objects:
        raise RuntimeError(f"{task} {variant}: built {len(objects)} objects instead of {n_objects}")
    if task == "sorting":
        objects = _lay_out_sorting(objects, variant, rng)
    elif task == "serving":
        width = np.ptp(objects.position[objects.cell >= 0, 0]) if variant == "crowded" else 0.0
        objects = _arrange(objects, (_CELL + width, _CELL), rng)
    else:
        objects = _lay_out_toys(objects, rng)
    return objects, count


def _document(objects: _Objects) -> dict:
    position = np.round(objects.position, 6).tolist()
    extent = np.round(objects.extent, 6).tolist()
    qz = np.round(np.sin(objects.yaw / 2), 6).tolist()
    qw = np.round(np.cos(objects.yaw / 2), 6).tolist()
    size = np.round(objects.size, 6).tolist()
    columns = zip(position, extent, qz, qw, objects.category.tolist(), objects.instance.tolist(),
                  objects.color.tolist(), objects.shape.tolist(), size)
    return {
        "format": "kfsem.scene/1",
        "frame": "world",
        "objects": [
            {
                "id": f"O{k}",
                "pose": {"position": {"x": p[0], "y": p[1], "z": p[2]},
                         "orientation": {"x": 0.0, "y": 0.0, "z": z, "w": w}},
                "extent": {"x": e[0], "y": e[1], "z": e[2]},
                "attributes": {"category": c, "instance": i, "color": o, "shape": s, "size": v},
            }
            for k, (p, e, z, w, c, i, o, s, v) in enumerate(columns, start=1)
        ],
    }


def scene(task: str, n_objects: int, variant: str, seed: int = 0) -> dict:
    """A ``kfsem.scene/1`` document of ``n_objects`` objects for ``models/<task>.json``."""
    return _document(_build(task, n_objects, variant, seed)[0])


def expected(task: str, n_objects: int, variant: str, seed: int = 0) -> int | None:
    """How many groupings ``scene(task, n_objects, variant, seed)`` has, by construction."""
    return _build(task, n_objects, variant, seed)[1]


def _repetitions(n_objects: int, seed: int) -> tuple[_Objects, int]:
    if n_objects < MIN_OBJECTS:
        raise ValueError(f"n_objects is {n_objects}; the held-out scenes need at least {MIN_OBJECTS}")
    rng = np.random.default_rng([seed, 99])
    colors = np.asarray(_MANY_COLORS, dtype=object)
    # Uneven colour shares, and cubes and cylinders of one colour in uneven numbers.
    share = rng.dirichlet(np.full(len(colors), 0.7))
    role = rng.choice(4, n_objects, p=[0.4, 0.4, 0.1, 0.1])
    color = colors[rng.choice(len(colors), n_objects, p=share)]
    cube = role == 0
    cylinder = role == 1
    size = np.where(cube, 0.04 + _jitter(rng, 0.004, n_objects),
                    np.where(cylinder, 0.03 + _jitter(rng, 0.004, n_objects),
                             np.where(role == 2, 0.055, 0.02)))
    shape = np.where(role % 2 == 0, "cube", "cylinder").astype(object)  # too large cubes, too small cylinders
    objects = _toys(size, shape, colors=color)
    count = sum(min(int(np.sum(cube & (color == c))), int(np.sum(cylinder & (color == c)))) for c in colors)
    return _lay_out_toys(objects, rng), count


def repetitions_scene(n_objects: int, seed: int = 0) -> dict:
    """A stacking scene of many colours with many possible repetitions (see the module's text)."""
    return _document(_repetitions(n_objects, seed)[0])


def expected_repetitions(n_objects: int, seed: int = 0) -> int:
    """The largest number of disjoint repetitions of stacking in ``repetitions_scene``."""
    return _repetitions(n_objects, seed)[1]


def spatial_failure_scene(n_objects: int, seed: int = 0) -> dict:
    """A serving scene with no grouping: no box holds a second fruit."""
    if n_objects < MIN_OBJECTS:
        raise ValueError(f"n_objects is {n_objects}; the held-out scenes need at least {MIN_OBJECTS}")
    rng = np.random.default_rng([seed, 98])
    pairs = (n_objects - 5) // 8  # each: a box with one fruit and one outside, a plate of four
    boxes_n = plates_n = max(1, pairs)
    cups = n_objects - 3 * boxes_n - 5 * plates_n
    box_cells = np.arange(boxes_n)
    plate_cells = boxes_n + np.arange(plates_n)
    kinds = [_PLATE_KINDS[k] for k in rng.integers(0, 4, boxes_n)]
    inside = _fruits(kinds, np.zeros((boxes_n, 2)), 0.01, box_cells)
    sizes = np.array([kind[2] for kind in kinds])
    # Just outside the box's +x wall, 1 cm from it: 8 cm from the fruit inside.
    outside = _fruits(kinds, np.column_stack([0.115 + sizes / 2, np.zeros(boxes_n)]), 0.0, box_cells)
    objects = _concat(
        _standing(_BOX, box_cells), inside, outside, _standing(_PLATE, plate_cells),
        _fruits(_shuffled_kinds(_PLATE_KINDS, plates_n, rng), np.tile(_PLATE_SLOTS, (plates_n, 1)), 0.02,
                np.repeat(plate_cells, 4)),
        _standing(_CUP, boxes_n + plates_n + np.arange(cups)),
    )
    objects = objects.take(rng.permutation(len(objects)))
    return _document(_arrange(objects, (_CELL + 0.1, _CELL), rng))


def _main(sizes: list[int]) -> None:
    import kfsem_csp as kf

    for task in TASKS:
        model = kf.load_model(f"models/{task}.json")
        for variant in VARIANTS:
            for n in sizes:
                started = time.perf_counter()
                document = scene(task, n, variant)
                built = time.perf_counter() - started
                loaded = kf.scene_from_dict(document)
                started = time.perf_counter()
                found = kf.enumerate_groupings(model, loaded, time_limit=60)
                rows = len(found.indices())
                took = time.perf_counter() - started
                want = expected(task, n, variant)
                verdict = "ok" if (rows == want and found.complete) else "DIFFERS"
                print(f"{task:8} {variant:9} n={n:>6}  expected {want:>6}  found {rows:>6} "
                      f"({found.status.name.lower()}, complete={found.complete})  {took:8.3f} s  "
                      f"[built in {built:.2f} s]  {verdict}", flush=True)


if __name__ == "__main__":
    _main([int(arg) for arg in sys.argv[1:]] or [100, 1000])
