#!/usr/bin/env python3
"""Code-shape checks of the C++ sources: function length and the module layer order.

    scripts/code_shape.py [--max-lines N] [ROOT]

Function length: every function body in src/ and apps/ (a lambda counts toward the function it
sits in) is at most N lines (default 200), counted from the line of its opening brace to the line
of its closing brace. Layer order: a file of module M includes whvs headers of M and of modules
below it only (the order of LAYERS). Link graph: the whvs libraries of src/ (whvs_library DEPS and
target_link_libraries) have no cycle. Prints each violation and exits 1 if there is one.
"""
import argparse
import pathlib
import re
import sys

# Lower first. A module may include headers of its own layer or of an earlier entry.
LAYERS = ["core", "camera", "io", "waves", "synth", "geometry", "model", "stereo", "train",
          "hydro", "hydro_net", "eval", "pipeline", "python", "apps", "bench"]

_TOKEN = re.compile(r'//[^\n]*|/\*.*?\*/|R"(?P<d>[^(\s]*)\(.*?\)(?P=d)"|"(?:\\.|[^"\\\n])*"'
                    r"|'(?:\\.|[^'\\\n])*'", re.S)
_NOT_FUNCTION = re.compile(r"\b(namespace|class|struct|union|enum)\b[^()]*$|extern\s*$|=\s*$"
                           r"|\b(class|struct)\b[^{]*:[^{]*$")


def strip_comments_and_strings(text):
    """The text with comments and literals blanked (newlines kept, so lines still count)."""
    return _TOKEN.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)


def function_bodies(text):
    """(name, first line, line count) of each outermost function body in a C++ source text."""
    code = strip_comments_and_strings(text)
    code = re.sub(r"^[ \t]*#[^\n]*(\\\n[^\n]*)*", lambda m: re.sub(r"[^\n]", " ", m.group(0)),
                  code, flags=re.M)
    bodies, stack, last_stop = [], [], 0  # stack: (is_function, start offset, name)
    for i, ch in enumerate(code):
        if ch in ";":
            last_stop = i + 1
        elif ch == "{":
            head = code[last_stop:i].strip()
            inside_function = any(f for f, _, _ in stack)
            is_function = (not inside_function and head.endswith(")") or
                           not inside_function and re.search(r"\)\s*(const|noexcept|override|final"
                                                             r"|->\s*[\w:<>]+|\s)*$", head)
                           and ")" in head) and not _NOT_FUNCTION.search(head)
            name = ""
            if is_function:
                m = re.search(r"([~\w:]+)\s*\(", head)
                name = m.group(1) if m else head[:40]
            stack.append((bool(is_function), i, name))
            last_stop = i + 1
        elif ch == "}":
            if stack:
                is_function, start, name = stack.pop()
                if is_function:
                    first = code.count("\n", 0, start) + 1
                    last = code.count("\n", 0, i) + 1
                    bodies.append((name, first, last - first + 1))
            last_stop = i + 1
    return bodies


def module_of(path, root):
    rel = path.relative_to(root).parts
    if rel[0] == "src" and len(rel) > 2:
        return rel[2]
    return {"apps": "apps", "python": "python", "bench": "bench"}.get(rel[0])


def sources(root):
    for top in ("src", "apps", "python", "bench"):
        for path in sorted((root / top).rglob("*")):
            if path.suffix in (".cc", ".h", ".cpp") and "build" not in path.parts:
                yield path


def long_functions(root, max_lines):
    found = []
    for path in sources(root):
        if path.parts[len(root.parts)] not in ("src", "apps"):
            continue
        for name, line, count in function_bodies(path.read_text(errors="replace")):
            if count > max_lines:
                found.append(f"{path.relative_to(root)}:{line}: {name} is {count} lines "
                             f"(at most {max_lines})")
    return found


def layer_violations(root):
    found = []
    include = re.compile(r'^\s*#\s*include\s*"whvs/(\w+)/', re.M)
    for path in sources(root):
        module = module_of(path, root)
        if module not in LAYERS:
            continue
        for target in include.findall(path.read_text(errors="replace")):
            if target in LAYERS and LAYERS.index(target) > LAYERS.index(module):
                found.append(f"{path.relative_to(root)}: {module} includes the higher module "
                             f"{target}")
    return found


def link_graph(root):
    """{library: set of whvs libraries it links} from the CMakeLists.txt of src/."""
    graph = {}
    for path in sorted((root / "src").rglob("CMakeLists.txt")):
        text = re.sub(r"#[^\n]*", "", path.read_text())
        for m in re.finditer(r"whvs_library\(\s*(\w+)(.*?)\)", text, re.S):
            deps = m.group(2).split("DEPS", 1)[1] if "DEPS" in m.group(2) else ""
            graph.setdefault("whvs_" + m.group(1), set()).update(re.findall(r"\bwhvs_\w+", deps))
        for m in re.finditer(r"target_link_libraries\(\s*(whvs_\w+)(.*?)\)", text, re.S):
            graph.setdefault(m.group(1), set()).update(re.findall(r"\bwhvs_\w+", m.group(2)))
    return graph


def link_cycles(root):
    """Each cycle of the library link graph, as "a -> b -> a"."""
    graph, found, state = link_graph(root), [], {}

    def visit(node, path):
        state[node] = "open"
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                cycle = path[path.index(dep):] + [dep]
                found.append("link cycle: " + " -> ".join(cycle))
            elif dep not in state:
                visit(dep, path + [dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default=pathlib.Path(__file__).resolve().parents[1],
                        type=pathlib.Path)
    parser.add_argument("--max-lines", type=int, default=200)
    args = parser.parse_args()
    problems = (long_functions(args.root, args.max_lines) + layer_violations(args.root) +
                link_cycles(args.root))
    for line in problems:
        print(line)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
