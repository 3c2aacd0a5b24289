"""The shape of the C++ code (scripts/code_shape.py): no function of src/ or apps/ longer than
200 lines (a lambda counts toward the function it sits in), includes only of the module's own
layer or lower ones, and a library link graph without cycles. Plain Python: needs no build."""
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import code_shape  # noqa: E402

MAX_LINES = 200


def test_no_function_is_longer_than_200_lines():
    assert code_shape.long_functions(ROOT, MAX_LINES) == []


def test_modules_include_only_their_own_or_lower_layers():
    assert code_shape.layer_violations(ROOT) == []


def test_the_library_link_graph_has_no_cycle():
    graph = code_shape.link_graph(ROOT)
    assert "whvs_pipeline" in graph and "whvs_core" in graph  # the parser sees the libraries
    assert code_shape.link_cycles(ROOT) == []


def test_the_length_check_measures_functions_and_counts_lambdas_toward_them():
    body = "\n".join(f"  int x{k} = {k};" for k in range(250))
    text = ("namespace whvs {\nstruct S {\n  int a = 0;\n};\n"
            "int Short(int a) {\n  return a;\n}\n"
            "void Long(const S& s) {\n  auto f = [&](int k) {\n" + body + "\n  };\n  f(1);\n}\n"
            'const char* kText = "{ not a body }";\n}  // namespace whvs\n')
    bodies = {name: (line, count) for name, line, count in code_shape.function_bodies(text)}
    assert bodies["Short"] == (5, 3)
    assert bodies["Long"][1] == 250 + 5  # opening line, lambda head, 250 lines, lambda end, call, close
    assert set(bodies) == {"Short", "Long"}  # no struct, namespace or string literal taken for a function


def test_the_cycle_check_finds_a_cycle(tmp_path):
    for name, dep in (("a", "b"), ("b", "a")):
        folder = tmp_path / "src" / "whvs" / name
        folder.mkdir(parents=True)
        (folder / "CMakeLists.txt").write_text(f"whvs_library({name} SOURCES x.cc DEPS whvs_{dep})\n")
    assert code_shape.link_cycles(tmp_path) == ["link cycle: whvs_a -> whvs_b -> whvs_a"]
