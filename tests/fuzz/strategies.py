"""Hypothesis strategies for malformed iosg inputs: valid-looking files, then mutated.

Every file strategy starts from something the loader accepts (a scene, a GTI / VPG case, a zoo registry, a
checkpoint's config.json, a calibration) and applies a few mutations: values of the wrong type, missing and
unknown fields, NaN / inf / huge / negative numbers, bad nesting, shared and self-referencing YAML aliases,
alias bombs, deep nesting, YAML tags and scalars that PyYAML itself fails on, unicode, binary bytes and other
encodings. Sizes are bounded, so one example stays small and quick (and never allocates much memory: the
integers that reach checkpoint sizes are small, or so large that torch refuses them before allocating).
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass

import yaml
from hypothesis import strategies as st

from iosg_cli.scene.colors import PALETTE
from iosg_cli.scene.schema import TASKS
from iosg_cli.sim.shapes import SHAPES
from iosg_cli.zoo.registry import KINDS


@dataclass(frozen=True)
class FileCase:
    """A file to write: its name and its bytes (what a falsifying example prints)."""

    name: str
    data: bytes

    def write(self, folder):
        path = folder / self.name
        path.write_bytes(self.data)
        return path


# ------------------------------------------------------------------ values of the wrong kind

HUGE_INTS = (10**400, -10**400, 2**63, -(2**63) - 1, 2**64, 10**30)   # bigger: RAW_YAML
SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 1e-300, 1e30)
SPECIAL_TEXT = (
    "", " ", ".", "..", "../..", "../x.obj", "/etc/passwd", "/dev/zero", "~", "~nobody/x", "pybullet_data:",
    "pybullet_data:../../../../etc/passwd", "zoo:", "zoo:../x", "[/]", "[bold]x", "[/bold]", "[red]x[/red]", "\x00",
    "a\x00b", "é", "日本語", "\u202e", "\ufeff", "\u2028", "x" * 300, "null", "true", "1e999", "nan", "-", "#", "%",
    "*", "&", "!", ":", "'", '"', "\\", "{}", "[]", "\t", "\n", "\r\n", "CON", "red", "cube", "render", "image",
)
NEAR_MISS_KEYS = ("colour", "positon", "Position", "target ", "Target", "objcts", "shapes_", "size", "name",
                  "type", "kind", "files", "x", "models", "camera_to_robot", "", "<<", "null", "1")


def decimals(lo: float, hi: float, places: int = 4):
    """Floats from lo to hi with ``places`` decimals, as a user writes them (drawn as integers: they shrink
    to short numbers)."""
    scale = 10 ** places
    return st.integers(math.ceil(lo * scale), math.floor(hi * scale)).map(lambda v: v / scale)


INTS = st.one_of(st.integers(-3, 300), st.integers(), st.sampled_from(HUGE_INTS))
FLOATS = st.one_of(decimals(-2.0, 2.0, 6), st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from(SPECIAL_FLOATS))
TEXTS = st.one_of(st.text(max_size=12), st.sampled_from(SPECIAL_TEXT))
YAML_SCALARS = st.one_of(st.none(), st.booleans(), INTS, FLOATS, TEXTS, st.dates(), st.binary(max_size=6))
YAML_GARBAGE = st.recursive(YAML_SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.one_of(TEXTS, st.integers(-2, 2), st.booleans(), st.none()),
                                                 inner, max_size=3),
    st.sets(st.integers(-2, 5), max_size=3)), max_leaves=8)

# integers a checkpoint config may carry: small, or large enough that torch refuses them before allocating
CONFIG_INTS = st.one_of(st.integers(-3, 70), st.sampled_from((-1, -(2**63), 2**62, 2**63, 2**64, 10**30, 10**400)))
JSON_GARBAGE = st.recursive(st.one_of(st.none(), st.booleans(), CONFIG_INTS, FLOATS, TEXTS), lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(TEXTS, inner, max_size=3)), max_leaves=6)
KEYS = st.one_of(st.sampled_from(NEAR_MISS_KEYS), TEXTS)


# ------------------------------------------------------------------ raw text snippets

# text put verbatim where a value was: PyYAML raises plain ValueError / KeyError / AttributeError on some of
# these (explicit tags with bad values, impossible dates), Python refuses to parse or print ints over 4300
# digits, and '&a [*a]' builds a list that contains itself
RAW_YAML = (
    "1" + "0" * 5000, "-" + "9" * 5000, "0x" + "f" * 4000, "1" + "0" * 5000 + ".5", ":".join(["1"] * 2600),
    ".nan", ".inf", "-.inf", ".NaN", "&a [*a]", "&b {k: *b}", "*undefined", "!!python/object/apply:os.system [true]",
    "!!binary AAAA", "!!binary '@@'", "!!float abc", "!!int abc", "!!int 1" + "0" * 5000, "!!bool maybe",
    "!!timestamp xyz", "!!set {a, b}", "!!omap [a: 1]", "!!str [1]", "!!map [1]", "!!seq {a: 1}", "!!null x",
    "2001-12-14", "2001-02-30", "2020-13-01", "2001-12-14t21:59:43.10-05:00", "2001-12-14 25:00:00", "1:20:30",
    "0o777", "0b1012", "0b" + "1" * 20000, "~", "|", ">", "{", "[", "]", "}", "'", '"', "@", "`", "%YAML 1.1",
    "- - -", "? [1, 2]", "{? [1, 2]: x}", "{[1]: 2}", "<<: *undefined", "{<<: [1]}", "\t1", "\x00", "\x07", "\ufeff",
    "\U0001F600", "é" * 50,
)

RAW_JSON = (
    "NaN", "Infinity", "-Infinity", "1" + "0" * 5000, "-" + "9" * 5000, "1e999", "-1e999", "1" + "0" * 5000 + ".5",
    "[" * 50000, "[" * 3000 + "]" * 3000, "{\"a\": " * 3000 + "1" + "}" * 3000, "{", "}", "[", "tru", "nul", "",
    "undefined", "'x'", "0x10", "01", "1.", ".5", "+1", "--1", "\"\\ud800\"", "\"\\u0000\"", "\"\x00\"", "[1,]",
    "{\"a\" 1}", "{\"a\": 1, \"a\": 2}", "\"" + "x" * 3000 + "\"",
)


def nested_text(depth: int, kind: str) -> str:
    if kind == "flow-list":
        return "[" * depth + "1" + "]" * depth
    if kind == "flow-map":
        return "{a: " * depth + "1" + "}" * depth
    return "[" * depth      # unclosed


def bomb_value(width: int, levels: int):
    """Nested lists sharing each level: tiny as YAML (anchors and aliases), width ** levels leaves expanded."""
    value = ["lol"] * width
    for _ in range(levels):
        value = [value] * width
    return value


# ------------------------------------------------------------------ mutating a tree

def _nodes(tree, path=(), seen=None):
    """Paths to the nodes of a tree of dicts and lists (the root is ()); a node shared by several places (an
    alias, a bomb, a node containing itself) is visited once."""
    seen = set() if seen is None else seen
    yield path
    if isinstance(tree, (dict, list)):
        if id(tree) in seen:
            return
        seen.add(id(tree))
    if isinstance(tree, dict):
        for key, value in list(tree.items()):
            yield from _nodes(value, path + (key,), seen)
    elif isinstance(tree, list):
        for k, value in enumerate(tree):
            yield from _nodes(value, path + (k,), seen)


def _get(tree, path):
    for key in path:
        tree = tree[key]
    return tree


def _set(tree, path, value):
    if not path:
        return value
    _get(tree, path[:-1])[path[-1]] = value
    return tree


YAML_OPS = ("replace", "replace", "replace", "number", "number", "numbers", "string", "delete", "delete", "unknown-key", "wrap",
            "alias", "self-alias", "bomb", "raw", "raw", "deep")
JSON_OPS = ("replace", "replace", "replace", "number", "number", "numbers", "string", "delete", "delete", "unknown-key", "wrap",
            "raw", "raw")

# what the 'number' and 'string' mutations put in place of a number / a string of the valid document
YAML_NUMBERS = st.sampled_from(SPECIAL_FLOATS + HUGE_INTS + (0, -1, 1e-9, 1e9, 1e15, -1e15, 0.5, 7))
JSON_NUMBERS = st.sampled_from(SPECIAL_FLOATS + (-1, -(2**63), 2**62, 2**63, 10**30, 10**400, 0, 0.5, 16.5))
STRINGS = st.sampled_from(SPECIAL_TEXT)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def mutate(draw, tree, garbage, ops, raw_snippets: list[str]):
    """Apply one mutation to ``tree`` (a deep copy is changed); 'raw' / 'deep' put a placeholder string that
    ``with_raw`` replaces by text, their snippet appended to ``raw_snippets``."""
    paths = list(_nodes(tree))
    op = draw(st.sampled_from(ops))
    numbers = YAML_NUMBERS if ops is YAML_OPS else JSON_NUMBERS
    if op == "numbers":                 # each number of the document, with probability 1/4
        for p in [p for p in paths if _is_number(_get(tree, p))]:
            if draw(st.integers(0, 3)) == 0:
                tree = _set(tree, p, draw(numbers))
        return tree
    if op in ("number", "string"):      # aimed at the document's numbers / strings (any node if it has none)
        kind = _is_number if op == "number" else (lambda v: isinstance(v, str))
        paths = [p for p in paths if kind(_get(tree, p))] or paths
    path = draw(st.sampled_from(paths))
    node = _get(tree, path)
    if op == "number":
        return _set(tree, path, draw(numbers))
    if op == "string":
        return _set(tree, path, draw(STRINGS))
    if op == "replace":
        return _set(tree, path, draw(garbage))
    if op == "delete":
        if not path:
            return draw(garbage)
        parent = _get(tree, path[:-1])
        del parent[path[-1]]
        return tree
    if op == "unknown-key":
        target = node if isinstance(node, dict) else _get(tree, path[:-1]) if path else None
        if isinstance(target, dict):
            target[draw(KEYS)] = draw(garbage)
            return tree
        return _set(tree, path, {draw(st.sampled_from(NEAR_MISS_KEYS)): node})
    if op == "wrap":
        wrapped = [node] if draw(st.booleans()) else {"value": node}
        return _set(tree, path, wrapped)
    if op == "alias":           # the same object at two places: dumped as an anchor and an alias
        other = _get(tree, draw(st.sampled_from(paths)))
        if other is tree or path == ():
            return tree
        return _set(tree, path, other)
    if op == "self-alias":      # a node that contains itself
        if isinstance(node, list):
            node.append(node)
        elif isinstance(node, dict):
            node[draw(st.sampled_from(NEAR_MISS_KEYS))] = node
        return tree
    if op == "bomb":
        width = draw(st.integers(2, 9))
        levels = draw(st.integers(1, 6))
        while width ** levels > 60000:
            levels -= 1
        return _set(tree, path, bomb_value(width, levels))
    placeholder = f"__FUZZ_RAW_{len(raw_snippets)}__"
    if op == "deep":
        raw_snippets.append(nested_text(draw(st.sampled_from((60, 400, 1200))),
                                        draw(st.sampled_from(("flow-list", "flow-map", "open")))))
    else:
        raw_snippets.append(draw(st.sampled_from(RAW_YAML if ops is YAML_OPS else RAW_JSON)))
    return _set(tree, path, placeholder)


def with_raw(text: str, raw_snippets: list[str], quoted: bool) -> str:
    for k, snippet in enumerate(raw_snippets):
        placeholder = f"__FUZZ_RAW_{k}__"
        text = text.replace(f'"{placeholder}"' if quoted else placeholder, snippet)
    return text


def dump_yaml(data, flow) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, default_flow_style=flow)


@st.composite
def mutated_yaml_text(draw, valid, max_mutations: int = 3):
    """A valid document from ``valid``, mutated 0 to ``max_mutations`` times, as YAML text."""
    tree = copy.deepcopy(draw(valid))
    raw: list[str] = []
    for _ in range(draw(mutation_counts(max_mutations))):
        tree = mutate(draw, tree, YAML_GARBAGE, YAML_OPS, raw)
    text = dump_yaml(tree, draw(st.sampled_from((False, None, True))))
    return with_raw(text, raw, quoted=False)


@st.composite
def mutated_json_text(draw, valid, max_mutations: int = 3):
    tree = copy.deepcopy(draw(valid))
    raw: list[str] = []
    for _ in range(draw(mutation_counts(max_mutations))):
        tree = mutate(draw, tree, JSON_GARBAGE, JSON_OPS, raw)
    text = json.dumps(tree, indent=draw(st.sampled_from((None, 2))))
    return with_raw(text, raw, quoted=True)


@st.composite
def encoded(draw, text):
    """The text as bytes: mostly UTF-8; sometimes another encoding, a BOM, cut, or with stray bytes."""
    how = draw(st.sampled_from(("utf-8",) * 14 + ("bom", "latin-1", "utf-16", "cut", "stray", "crlf")))
    data = text.encode("utf-8")
    if how == "bom":
        return b"\xef\xbb\xbf" + data
    if how == "latin-1":
        return (text + "\n# é\n").encode("latin-1", errors="replace")
    if how == "utf-16":
        return text.encode("utf-16")
    if how == "cut":
        return data[:draw(st.integers(0, max(0, len(data))))]
    if how == "stray":
        at = draw(st.integers(0, len(data)))
        return data[:at] + draw(st.binary(min_size=1, max_size=4)) + data[at:]
    if how == "crlf":
        return data.replace(b"\n", b"\r\n")
    return data


def mutation_counts(most: int):
    """How many mutations: none a quarter of the time (so the success path runs too), mostly one."""
    return st.sampled_from(tuple(n for n in (0, 1, 1, 2, 3) if n <= most))


def file_bytes(text):
    """Bytes of a (mutated) document, now and then plain binary instead."""
    return st.one_of(text.flatmap(encoded), text.flatmap(encoded), text.flatmap(encoded), text.flatmap(encoded),
                     st.binary(max_size=64))


def text_files(valid_text, names):
    return st.builds(FileCase, st.sampled_from(names), file_bytes(valid_text))


# ------------------------------------------------------------------ scenes

SCENE_NAMES = ("scene.yaml", "scene.yml", "my scene [v2].yaml", "[bold]case.yaml", "é-szene.yaml", "a.b.yaml")
POSITIONS = {"x": (0.30, 0.70), "y": (-0.20, 0.20), "z": (0.0, 0.10)}


def _coord(axis):
    lo, hi = POSITIONS[axis]
    return decimals(lo, hi)


@st.composite
def scene_objects(draw, index: int, target: bool):
    obj = {"name": f"obj{index}", "shape": draw(st.sampled_from(SHAPES)),
           "color": draw(st.one_of(st.sampled_from(sorted(PALETTE)), st.just([184, 179, 168]), st.just("#ff8800"))),
           "position": [draw(_coord("x")), draw(_coord("y")), draw(_coord("z"))]}
    if draw(st.booleans()):
        obj["size"] = [draw(decimals(0.02, 0.1, 3)) for _ in range(3)]
    if draw(st.booleans()):
        obj["orientation"] = [0.0, 0.0, draw(decimals(-3.1, 3.1, 3))]
    elif draw(st.booleans()):
        obj["quaternion"] = [0.0, 0.0, 0.0, 1.0]
    if draw(st.booleans()):
        obj["texture"] = {"kind": draw(st.sampled_from(("checker", "stripes", "noise", "patches"))),
                          "colors": ["red", "white"], "scale": 8}
    for key, strategy in (("scale", st.just(1.0)), ("mass", st.just(0.1)), ("friction", st.just(0.5)),
                          ("rest_on_table", st.booleans())):
        if draw(st.booleans()):
            obj[key] = draw(strategy)
    if target:
        obj["target"] = True
    return obj


@st.composite
def valid_scenes(draw):
    """Scene mappings the loader accepts (see README "Scene format")."""
    scene = {"version": 1, "name": draw(st.sampled_from(("case", "my-case", "c1"))),
             "task": draw(st.sampled_from(TASKS))}
    if draw(st.booleans()):
        scene["description"] = "free text"
    if draw(st.booleans()):
        scene["max_motions"] = draw(st.integers(1, 200))
    if draw(st.booleans()):
        scene["workspace"] = {"x": [0.276, 0.724], "y": [-0.224, 0.224], "z": [0.0, 0.4], "resolution": 0.002}
    if draw(st.booleans()):
        scene["camera"] = {"eye": [0.5, 0.0, 0.75], "target": [0.5, 0.0, 0.0], "up": [1, 0, 0], "fov_deg": 40,
                           "width": 480, "height": 360}
    if draw(st.booleans()):
        scene["reference"] = {"mode": "render", "yaw": 1.2, "size": 96}
    if draw(st.booleans()):
        scene["jitter"] = {"position": 0.002, "yaw": 0.02}
    generator = draw(st.booleans())
    if generator:
        scene["generator"] = {"n_obstacles": 8, "n_targets": 2, "shapes": ["cube", "arch"],
                              "target_colors": ["red", "blue"], "obstacle_colors": ["block"], "region": [0.18, 0.18],
                              "drop_height": 0.15, "size_jitter": 0.15}
    n = draw(st.integers(0 if generator else 1, 3))
    target = draw(st.integers(0, max(0, n - 1)))
    scene["objects"] = [draw(scene_objects(k, k == target)) for k in range(n)]
    return scene


def scene_files():
    return text_files(mutated_yaml_text(valid_scenes()), SCENE_NAMES)


# ------------------------------------------------------------------ GTI / VPG cases

GOOD_MESHES = ("0.obj", "1.obj", "sub/2.obj")
DEGENERATE_MESHES = ("flat.obj", "empty.obj", "junk.obj", "line.obj")
CASE_NAMES = ("case.txt", "case 1.txt", "[x]case.txt", "é.txt")

FLAT_OBJ = "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"
LINE_OBJ = "v 0 0 0\nv 0.01 0 0\nv 0.02 0 0\nv 0.03 0 0\nf 1 2 3\nf 2 3 4\n"
DEGENERATE_TEXTS = {"flat.obj": FLAT_OBJ, "empty.obj": "", "junk.obj": "hello mesh\n\x00\x01", "line.obj": LINE_OBJ}

GTI_TOKENS = (
    "nan", "NaN", "inf", "-inf", "Infinity", "1e999", "-1e999", "1e-999", "1_000", "0x10", "+.5", "5.", ".", "-",
    "+", "1e", "١٢", "²", "−0.5", "0.5%", "1,5", "True", "None", "..", "../0.obj", "sub/../0.obj", "/etc/passwd",
    "/dev/null", "~", "0.obj/", "./0.obj", "0.OBJ", "a" * 300, "x" * 251 + ".obj", "[/]", "[bold]", "é", "\x00",
    "#", "block", "red", "RED", "gray", "#ff0000", "9" * 400, "0.5", "-0.5", "2.obj", "sub",
)
SEPARATORS = (" ", "  ", "\t", "\u00a0", "\u3000", "\x0b", "\x0c")
NEWLINES = ("\n", "\r\n", "\r", "\u2028", "\x85", "\x1c")


def _num(lo, hi):
    return st.tuples(decimals(lo, hi, 6), st.sampled_from(("{:.4f}", "{!r}", "{:.3e}", "{:g}"))).map(
        lambda t: t[1].format(t[0]))


@st.composite
def gti_lines(draw, label: str):
    mesh = draw(st.sampled_from(GOOD_MESHES))
    return [label, mesh, draw(_num(-0.70, -0.30)), draw(_num(-0.20, 0.20)), draw(_num(0.01, 0.06)),
            *[draw(st.one_of(_num(-3.2, 3.2), st.sampled_from(("0", "1.5708", "3.14159")))) for _ in range(3)]]


@st.composite
def vpg_lines(draw):
    mesh = draw(st.sampled_from(GOOD_MESHES))
    return [mesh, *[draw(_num(0.0, 1.0)) for _ in range(3)], draw(_num(-0.70, -0.30)), draw(_num(-0.20, 0.20)),
            draw(_num(0.01, 0.06)), *[draw(_num(-3.2, 3.2)) for _ in range(3)]]


@st.composite
def valid_case_lines(draw):
    """Token lists of a case the importer accepts: GTI with one coloured object, or VPG."""
    n = draw(st.integers(1, 4))
    if draw(st.booleans()):
        target = draw(st.integers(0, n - 1))
        colour = draw(st.sampled_from(sorted(set(PALETTE) - {"block"})))
        return [draw(gti_lines(colour if k == target else "block")) for k in range(n)]
    return [draw(vpg_lines()) for _ in range(n)]


@st.composite
def case_texts(draw, max_mutations: int = 3):
    lines = copy.deepcopy(draw(valid_case_lines()))
    extra: list[str] = []       # whole lines (comments, junk) mixed in
    for _ in range(draw(mutation_counts(max_mutations))):
        op = draw(st.sampled_from(("token", "token", "token", "mesh", "drop", "add", "line", "duplicate", "junk",
                                   "other-format")))
        j = draw(st.integers(0, len(lines) - 1)) if lines else 0
        if not lines:
            lines.append(draw(gti_lines("red")))
            continue
        if op == "token":
            k = draw(st.integers(0, len(lines[j]) - 1))
            lines[j][k] = draw(st.one_of(st.sampled_from(GTI_TOKENS), st.text(min_size=1, max_size=6)))
        elif op == "mesh":
            k = 1 if len(lines[j]) == 8 else 0
            lines[j][k] = draw(st.sampled_from(DEGENERATE_MESHES + ("sub/../0.obj", "../outside.obj", "9.obj")))
        elif op == "drop" and len(lines[j]) > 1:
            del lines[j][draw(st.integers(0, len(lines[j]) - 1))]
        elif op == "add":
            lines[j].insert(draw(st.integers(0, len(lines[j]))), draw(st.sampled_from(GTI_TOKENS)))
        elif op == "line":
            del lines[j]
        elif op == "duplicate":
            lines.insert(j, list(lines[j]))
        elif op == "junk":
            extra.append(draw(st.one_of(st.sampled_from(("# comment", "", "   ", "#", "\t#x")), st.text(max_size=20))))
        elif op == "other-format":
            lines[j] = draw(vpg_lines()) if len(lines[j]) == 8 else draw(gti_lines("red"))
    sep = draw(st.sampled_from((" ",) * 10 + SEPARATORS))
    newline = draw(st.sampled_from(NEWLINES[:2] * 4 + NEWLINES[2:]))
    rows = [sep.join(tokens) for tokens in lines]
    for text in extra:
        rows.insert(draw(st.integers(0, len(rows))), text)
    return newline.join(rows) + newline


def case_files():
    return st.builds(FileCase, st.sampled_from(CASE_NAMES), file_bytes(case_texts()))


# import options: valid most of the time (a VPG case needs a target line), odd now and then
TARGETS = st.one_of(st.none(), st.none(), st.just("1"), st.just("1"), st.sampled_from((
    "2", "3", "0", "99", "-1", "red", "block", "blue", "RED", "١", "²", "", " ", "1.0", "01")))
MESH_SCALES = st.sampled_from((1.0,) * 8 + (0.5, 2.0, 1e-4, 100.0, 1e-5, 1000.0, 0.0, -1.0, math.nan, math.inf, True))
MESH_FRAMES = st.one_of(st.just([]), st.just([]), st.lists(st.sampled_from((
    "0.obj=identity", "0.obj=x,-z,y", "1.obj=y,-x,z", "0.obj=-x,y,z", "0.obj=x,x,y", "=x,y,z", "0.obj=", "0.obj",
    "9.obj=identity", "sub/2.obj=identity", "2.obj=identity", "0.obj=+-x,y,z", "0.obj=X,Y,Z", "0.obj=x, y, z",
    "0.obj==x,y,z", "0.obj=identity=1", "../0.obj=identity", "0.obj=x,y")), min_size=1, max_size=2))
CLI_MESH_SCALES = st.sampled_from(("1",) * 8 + ("0.5", "1e-4", "100", "nan", "inf", "-1", "0", "1e-5", "abc", "1e400", ""))


# ------------------------------------------------------------------ zoo registry

REGISTRY_NAMES = ("registry.yaml", "my registry [1].yaml", "é.yaml")
HEX64 = st.integers(0, 2**256 - 1).map(lambda v: f"{v:064x}")


@st.composite
def registry_entries(draw, index: int):
    kind = draw(st.sampled_from(KINDS))
    prefix = "dqn/" if kind == "bundle" else ""
    entry = {"name": f"{draw(st.sampled_from(('tsn', 'm', 'coord.a', 'x_1')))}-{index}", "kind": kind,
             "description": draw(st.sampled_from(("a model", "TSN (ResNet-18 layout, width 16)", "é ü"))),
             "files": [{"path": f"{prefix}config.json", "sha256": draw(HEX64)},
                       {"path": f"{prefix}model.safetensors", "sha256": draw(HEX64)}],
             "license": "MIT", "command": "iosg train-tsn --data DATA --run RUN"}
    where = draw(st.sampled_from(("shipped", "hub", "both")))
    if where in ("shipped", "both"):
        entry["shipped"] = "ck"
    if where in ("hub", "both"):
        entry["hub"] = {"repo_id": "org/name", "revision": draw(st.sampled_from(("main", "v1")))}
        if draw(st.booleans()):
            entry["hub"]["subfolder"] = "tsn"
    if draw(st.booleans()):
        entry["metrics"] = {"accuracy": 0.98, "ci95": [0.97, 0.99]}
    return entry


@st.composite
def valid_registries(draw):
    return {"models": [draw(registry_entries(k)) for k in range(draw(st.integers(1, 3)))]}


def registry_files():
    return text_files(mutated_yaml_text(valid_registries()), REGISTRY_NAMES)


# ------------------------------------------------------------------ checkpoint config.json

def config_files(base: dict):
    """config.json bytes: ``base`` (a shipped checkpoint's config) mutated, or not JSON / not UTF-8 at all."""
    text = mutated_json_text(st.just(base))
    return st.one_of(text.flatmap(encoded), text.flatmap(encoded), text.flatmap(encoded), st.binary(max_size=64))


# ------------------------------------------------------------------ calibration

CALIBRATION_NAMES = ("calibration.yaml", "cal [arm].yaml", "é.yaml")


@st.composite
def valid_calibrations(draw):
    """Calibrations the loader accepts (README "Calibration")."""
    cal = {"camera": {"intrinsics": draw(st.sampled_from((
        "from-device", {"width": 640, "height": 480, "fx": 615.2, "fy": 615.4, "cx": 322.1, "cy": 241.7}))),
        "depth_range": [0.05, 2.0]}}
    if draw(st.booleans()):
        cal["camera_to_robot"] = {"translation": [0.5, 0.0, 0.75], "quaternion": [0.0, 1.0, 0.0, 0.0]}
    else:
        cal["camera_to_robot"] = {"matrix": [[0, 1, 0, 0.5], [1, 0, 0, 0], [0, 0, -1, 0.75], [0, 0, 0, 1]]}
    if draw(st.booleans()):
        cal["workspace"] = {"x": [0.276, 0.724], "y": [-0.224, 0.224], "height": 0.4, "resolution": 0.002}
    if draw(st.booleans()):
        cal["table_height"] = 0.0
    if draw(st.booleans()):
        cal["tool"] = {"offset": [0.0, 0.0, 0.0], "yaw_offset": 0.0}
    if draw(st.booleans()):
        cal["limits"] = {"x": [0.176, 0.824], "y": [-0.324, 0.36], "z": [0.005, 0.35]}
        if draw(st.booleans()):
            cal["poses"] = {"home": [0.30, 0.35, 0.30], "drop": [0.50, 0.30, 0.10]}
    if draw(st.booleans()):
        cal["depth"] = {"max_hole_area": 0.01, "max_invalid": 0.30, "max_workspace_invalid": 0.05}
    if draw(st.booleans()):
        cal["motion"] = {"push_length": 0.10, "grasp_depth": 0.03, "approach_height": 0.30, "clearance": 0.03,
                         "lift": 0.15}
    return cal


def calibration_files():
    return text_files(mutated_yaml_text(valid_calibrations()), CALIBRATION_NAMES)
