"""No import runs against the floors of docs/architecture.md (issue 15): a module imports
only from its own package (row) or from lower floors, lazy imports inside functions included."""
import ast
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = os.path.join(ROOT, "mpigran")


def _floors():
    """{module prefix ('' = the package itself): floor} from the architecture page's table."""
    floors = {}
    with open(os.path.join(ROOT, "docs", "architecture.md")) as fh:
        for line in fh:
            m = re.match(r"\| (\d+) \| (.*?) \|", line)
            if not m:
                continue
            for tok in re.findall(r"`([^`]+)`", m.group(2)):
                name = tok.rstrip("/*").replace("/", ".")
                floors["" if name == "mpigran" else name] = int(m.group(1))
    return floors


def _group(mod, floors):
    """The longest table entry that ``mod`` ('' = the package) falls under."""
    best = None
    for name in floors:
        if mod == name or (name and mod.startswith(name + ".")):
            if best is None or len(name) > len(best):
                best = name
    assert best is not None, f"mpigran.{mod} is in no floor of docs/architecture.md"
    return best


def _imports(path, mod, is_pkg):
    """Internal modules ``path`` imports (relative to the package, '' = the package)."""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base[:len(base) - node.level + 1] + ([node.module] if node.module else [])
                target = ".".join(p for p in parts if p)
            elif (node.module or "").startswith("mpigran"):
                target = node.module[len("mpigran."):] if node.module != "mpigran" else ""
            else:
                continue
            for a in node.names:
                sub = f"{target}.{a.name}" if target else a.name
                is_mod = os.path.exists(os.path.join(PKG, *sub.split("."))) or \
                    os.path.exists(os.path.join(PKG, *sub.split(".")) + ".py")
                out.add(sub if is_mod else target)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "mpigran" or a.name.startswith("mpigran."):
                    out.add(a.name[len("mpigran."):] if a.name != "mpigran" else "")
    return out


def test_imports_follow_the_floors():
    floors = _floors()
    bad = []
    for d, _, files in os.walk(PKG):
        for f in files:
            if not f.endswith(".py") or "__pycache__" in d:
                continue
            path = os.path.join(d, f)
            rel = os.path.relpath(path, PKG)[:-3].replace(os.sep, ".")
            is_pkg = rel == "__init__" or rel.endswith(".__init__")
            mod = rel[:-len("__init__")].rstrip(".") if is_pkg else rel
            g = _group(mod, floors)
            for dep in _imports(path, mod, is_pkg) - {mod}:
                gd = _group(dep, floors)
                if floors[gd] > floors[g] or (floors[gd] == floors[g] and gd != g):
                    bad.append(f"mpigran.{mod} (floor {floors[g]}) imports mpigran.{dep} (floor {floors[gd]})")
    assert not bad, "\n".join(bad)
