"""Import hygiene: the onboard-facing modules never import JAX or brax, and every import
points down DESIGN.md's tiers with no cycle (function-local imports counted)."""

import subprocess
import sys

from tests.blocker import BLOCK


def test_core_math_imports_without_jax():
    modules = "jaxnav, jaxnav.geo, jaxnav.world, jaxnav.lidar, jaxnav.vehicles, jaxnav.scenarios, " \
        "jaxnav.ilos, jaxnav.pid, jaxnav.autonomy, jaxnav.tracking, jaxnav.lookahead, jaxnav.presets, jaxnav.sim"
    code = BLOCK + f"import {modules}\nfrom jaxnav.scenarios import load_scenario\n" \
        "load_scenario('builtin:asv_lake').world(16, 16)\nprint('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_import_jaxnav_does_not_import_jax():
    out = subprocess.run([sys.executable, "-c", "import jaxnav, sys; print('jax' in sys.modules)"],
                         capture_output=True, text=True)
    assert out.stdout.strip() == "False"


# DESIGN.md's tiers, top (CLIs) to bottom; an import may point within its tier or down.
TIERS = [
    {"train", "evaluate", "export", "suite", "onboard", "onboard.__main__", "onboard.memory", "onboard.fused"},
    {"loop", "plots"},
    {"runs"},
    {"evaluator", "disturb"},
    {"dqn", "config", "replay"},
    {"vec", "gym", "brax_env"},
    {"env"},
    {"sim", "presets", "policy_file", "generator", "broadphase", "compile_cache"},
    {"autonomy", "ilos", "pid", "tracking", "lookahead"},
    {"vehicles", "lidar", "world", "scenarios"},
    {"geo", "qnet", "_xp", "_scalar"},
]


def _import_graph():
    """{module: {imported jaxnav module}}, function-local imports included (static, by AST)."""
    import ast
    import pathlib

    root = pathlib.Path(__file__).resolve().parent.parent / "jaxnav"
    modules = {}
    for path in root.rglob("*.py"):
        parts = list(path.relative_to(root).with_suffix("").parts)
        package = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if package else parts)
        modules[name] = (path, package)
    graph = {}
    for name, (path, package) in modules.items():
        here = name.split(".") if package else name.split(".")[:-1]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[:len(here) - (node.level - 1)] + (node.module.split(".") if node.module else [])
                elif node.module.startswith("jaxnav"):
                    base = node.module.split(".")[1:]
                else:
                    continue
                for alias in node.names:
                    full = ".".join(base + [alias.name])
                    targets.add(full if full in modules else ".".join(base))
            elif isinstance(node, ast.Import):
                targets |= {a.name[len("jaxnav."):] for a in node.names if a.name.startswith("jaxnav.")}
        graph[name] = {t for t in targets if t and t != name}
    return graph


def test_imports_point_down_the_tiers_without_a_cycle():
    graph = _import_graph()
    tier = {m: i for i, names in enumerate(TIERS) for m in names}
    assert set(graph) - {""} == set(tier), (set(graph) - {""}) ^ set(tier)
    upward = [(m, t) for m, ts in graph.items() if m for t in ts if tier[t] < tier[m]]
    assert not upward, upward

    def reach(module, seen):
        for t in graph.get(module, ()):
            if t not in seen:
                seen.add(t)
                reach(t, seen)
        return seen

    for module in graph:
        assert module not in reach(module, set()), f"import cycle through {module}"
    vehicle = reach("onboard", set()) | reach("onboard.__main__", set())
    assert not vehicle & {"train", "evaluate", "export", "dqn", "env", "plots", "runs", "vec", "config", "sim"}, vehicle
