"""Facts the docs state about the code, checked against the code: the module table of
docs/architecture.md, which modules ask a constraint its kind, which import OR-Tools, who
imports whom, the suite's size in docs/testing.md, and the README's example repair."""

import ast
import re
from pathlib import Path

import pytest

import kfsem_csp as kf
from kfsem_csp.model.constraints import registry

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "src" / "kfsem_csp"
ARCHITECTURE = (ROOT / "docs" / "architecture.md").read_text()


def module_table() -> dict[str, tuple[str, str]]:
    """package ("" for the top level) -> (modules cell, imports-ortools cell)."""
    rows = re.findall(r"^\| (top level|`[a-z_/]+`) \| (.*) \| (.*) \|$", ARCHITECTURE, re.M)
    return {("" if package == "top level" else package.strip("`").rstrip("/")): (modules, ortools)
            for package, modules, ortools in rows if package != "`schemas/`"}


def named(cell: str) -> set[str]:
    """The modules a cell names: each backticked word not inside parentheses."""
    outside = re.sub(r"\([^()]*\)", "", cell)
    return {name.rstrip("/") for name in re.findall(r"`([a-z_0-9/]+)`", outside)}


def modules_of(package: str) -> set[str]:
    folder = PACKAGE / package
    found = {p.stem for p in folder.glob("*.py") if p.stem != "__init__"}
    found |= {p.parent.name for p in folder.glob("*/__init__.py")
              if package or p.parent.name not in ("io", "learn", "model", "reproduce",
                                                 "schemas", "service", "verify")}
    return found


def test_the_module_table_lists_every_module():
    table = module_table()
    assert set(table) == {"", "io", "learn", "model", "reproduce", "service", "verify"}
    for package, (modules, _) in table.items():
        assert named(modules) == modules_of(package), package or "top level"


def top_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found


def test_the_table_says_which_modules_import_ortools_when_loaded():
    for package, (_, ortools) in module_table().items():
        importing = {p.stem for p in (PACKAGE / package).glob("*.py")
                     if "ortools" in top_level_imports(p)}
        stated = set() if ortools == "no" else named(ortools.split(" and the modules")[0])
        assert importing == stated, package or "top level"


def asks_kind(path: Path, kinds: set[str]) -> bool:
    """Whether the module calls isinstance(..., K) for a registered constraint kind K."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance":
            classes = node.args[1]
            names = classes.elts if isinstance(classes, ast.Tuple) else [classes]
            if any(getattr(n, "id", None) in kinds for n in names):
                return True
    return False


def test_the_modules_that_ask_a_constraint_its_kind_are_the_ones_named():
    kinds = {k.__name__ for k in (*registry.domain_kinds().values(),
                                  *registry.edge_kinds().values())}
    assert len(kinds) == 8
    asking = {str(p.relative_to(PACKAGE).with_suffix("")) for p in PACKAGE.rglob("*.py")
              if "constraints" not in p.parts and asks_kind(p, kinds)}
    (sentence,) = re.findall(r"Outside it, only these modules ask a constraint which kind it "
                             r"is[^:]*:([^.]*)\.", ARCHITECTURE)
    assert asking == named(sentence)


def test_the_stated_size_of_the_suite_is_the_suite_s(request):
    """Checked when the whole suite runs (none deselected), as CI runs it."""
    items = request.session.items
    every = {p.name for p in (ROOT / "tests").glob("test_*.py")}
    if {Path(str(i.fspath)).name for i in items} != every or request.config.option.keyword \
            or request.config.option.markexpr:
        pytest.skip("only part of the suite was collected")
    (stated,) = re.findall(r"The suite \(about ([\d,]+) tests[;)]",
                           (ROOT / "docs" / "testing.md").read_text())
    stated_count = int(stated.replace(",", ""))
    assert abs(len(items) - stated_count) <= 0.05 * stated_count, len(items)


def test_the_readme_repair_of_stacking_case1_is_the_one_repairs_returns():
    readme = (ROOT / "README.md").read_text()
    (quoted,) = re.findall(r"stacking's `case1`: relax\s+the colour rule, or \"([^\"]+)\"",
                           readme)
    model = kf.load_model(ROOT / "models" / "stacking.json")
    scene = kf.load_scene(ROOT / "instances" / "stacking" / "scenes" / "case1.json")
    (repair,) = kf.repairs(model, scene).items
    assert repair.sentences()[0].startswith(quoted)


def part_of(module: str) -> str:
    """The part of the package a module belongs to: its subpackage, or itself at the top."""
    return module.split(".")[0]


def kfsem_imports(path: Path) -> set[str]:
    """The kfsem_csp modules a file imports, as dotted names within the package, whether at
    the top or inside a function; imports under ``if TYPE_CHECKING:`` are left out (they
    never run)."""
    package = list(path.relative_to(PACKAGE).parent.parts)
    found: set[str] = set()

    def target(node: ast.ImportFrom) -> list[str] | None:
        if node.level == 0:
            parts = (node.module or "").split(".")
            return parts[1:] if parts[0] == "kfsem_csp" else None
        base = package[:len(package) - node.level + 1]
        return base + (node.module.split(".") if node.module else [])

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom) and (parts := target(node)) is not None:
            for alias in node.names:
                named = parts + [alias.name]
                is_module = (PACKAGE.joinpath(*named).with_suffix(".py").exists()
                             or (PACKAGE.joinpath(*named) / "__init__.py").exists())
                found.add(".".join(named if is_module else parts) or "__init__")
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".", 1)[1] for a in node.names
                         if a.name.startswith("kfsem_csp."))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text()))
    return found


def import_graph() -> dict[str, set[str]]:
    """Part -> the other parts its modules import."""
    graph: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        relative = path.relative_to(PACKAGE).with_suffix("")
        module = ".".join(p for p in relative.parts if p != "__init__") or "__init__"
        edges = graph.setdefault(part_of(module), set())
        edges |= {part_of(m) for m in kfsem_imports(path)} - {part_of(module)}
    return graph


def stated_graph() -> dict[str, set[str]]:
    """The "Who imports whom" table of docs/architecture.md."""
    section = ARCHITECTURE.split("## Who imports whom", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([a-z_0-9]+)` \| (.*) \|$", section, re.M)
    return {part: set(re.findall(r"`([a-z_0-9]+)`", imports)) for part, imports in rows}


def test_who_imports_whom_is_the_import_graph():
    assert stated_graph() == import_graph()


def reached(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every part ``start``'s imports lead to, through the parts they import."""
    seen, todo = set(), [start]
    while todo:
        for part in graph.get(todo.pop(), set()) - seen:
            seen.add(part)
            todo.append(part)
    return seen


def test_learning_and_the_model_never_reach_reproduction_or_ortools():
    """The task model is the contract between the halves: learning never needs the solver."""
    graph = import_graph()
    for part in ("learn", "model", "io"):
        assert not {"reproduce", "verify", "cli", "batch"} & reached(graph, part), part
    for part in reached(graph, "learn") | {"learn"}:
        folder = PACKAGE / part
        for path in folder.rglob("*.py") if folder.is_dir() else [folder.with_suffix(".py")]:
            assert "ortools" not in imported_anywhere(path), path


def imported_anywhere(path: Path) -> set[str]:
    """The top-level packages a file imports anywhere in it (type-checking blocks too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
    return found
