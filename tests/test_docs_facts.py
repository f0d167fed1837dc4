"""Facts the docs state about the code, checked against the code: the module table of
docs/architecture.md, which modules ask a constraint its kind, which import OR-Tools, the
suite's size in docs/testing.md, and the README's example repair."""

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
                                                 "schemas", "verify")}
    return found


def test_the_module_table_lists_every_module():
    table = module_table()
    assert set(table) == {"", "io", "learn", "model", "reproduce", "verify"}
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
