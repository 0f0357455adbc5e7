"""Generate docs/spec-reference.md from ``rheosim.scene_schema()``.

    python docs/make_spec_reference.py > docs/spec-reference.md    # regenerate
    python docs/make_spec_reference.py --check                      # exit 1 if the file is stale

Every table row comes from the JSON schema of the scene: field name, type, default, allowed
range (``minimum``/``maximum``/``exclusiveMinimum``/``exclusiveMaximum``) and the field's
description, which carries its unit in brackets. By default only the components that rheosim
itself registers are listed, so that the committed page does not depend on which third-party
plugins happen to be installed; ``--all`` adds every registered component (entry points too).
"""
from __future__ import annotations

import argparse
import difflib
import sys
from pathlib import Path

from pydantic import BaseModel

import rheosim
from rheosim.core.registry import origin
from rheosim.scene.specs import scene_model

REFERENCE = Path(__file__).with_name("spec-reference.md")

# top-level scene field -> (component kind in the registry, TOML header, heading)
COMPONENT_FIELDS = {
    "potentials": ("potential", "[[potentials]]", "Potentials"),
    "noise": ("noise", "[noise]", "Noise"),
    "boundary": ("boundary", "[boundary]", "Boundaries"),
    "integrator": ("integrator", "[integrator]", "Integrators"),
    "observers": ("observer", "[[observers]]", "Observers"),
}
COMPONENT_NOTES = {
    "potentials": "A list: every entry is a pair potential and their forces are summed.",
    "noise": "Optional: leave the table out for an athermal scene (no random numbers are drawn).",
    "boundary": "One boundary per scene.",
    "integrator": "One integrator per scene.",
    "observers": "A list, each kind at most once; an observer that is not listed costs nothing.",
}


# ------------------------------------------------------------------------------ formatting
def fmt_number(v, toml: bool = True) -> str:
    """A number as TOML would show it (``toml``: floats keep a decimal point)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        if abs(v) >= 10**6:
            if v > 0 and v & (v - 1) == 0:
                return f"2^{v.bit_length() - 1}"
            if str(v).rstrip("0") == "1":
                return f"1e{len(str(v)) - 1}"
        return str(v)
    text = f"{v:g}"
    if "e" in text:
        mant, exp = text.split("e")
        text = f"{mant}e{int(exp)}"
    elif toml and "." not in text and text not in ("inf", "-inf", "nan"):
        text += ".0"
    return text


def fmt_value(v) -> str:
    """A default as it would be written in TOML."""
    if v is None:
        return "none"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (bool, int, float)):
        return fmt_number(v)
    if isinstance(v, BaseModel):
        kind = getattr(v, "kind", None)
        return f'{{kind = "{kind}"}}' if kind else "all defaults"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt_value(x) for x in v) + "]"
    return str(v)


def cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def ref_name(ref: str) -> str:
    return ref.rsplit("/", 1)[-1]


def fmt_type(node: dict) -> str:
    if "const" in node:
        return f'"{node["const"]}"'
    if "enum" in node:
        return " or ".join(f'"{e}"' if isinstance(e, str) else fmt_number(e) for e in node["enum"])
    if "$ref" in node:
        return ref_name(node["$ref"])
    for key in ("anyOf", "oneOf"):
        if key in node:
            return " or ".join(fmt_type(n) for n in node[key])
    t = node.get("type")
    if t == "array":
        return "list of " + fmt_type(node.get("items", {}))
    return {"integer": "int", "number": "float", "boolean": "bool", "string": "string",
            "null": "none"}.get(t, str(t))


def fmt_range(node: dict) -> str:
    parts = []
    for key, sym in (("exclusiveMinimum", ">"), ("minimum", "≥"),
                     ("exclusiveMaximum", "<"), ("maximum", "≤")):
        if key in node:
            parts.append(f"{sym} {fmt_number(node[key], toml=False)}")
    for branch in node.get("anyOf", []):
        r = fmt_range(branch)
        if r != "—":
            parts.append(r)
    return ", ".join(parts) if parts else "—"


def refs_of(node) -> list[str]:
    """Definition names a schema node points to (through anyOf/oneOf/items), in order."""
    out = []
    if isinstance(node, dict):
        if "$ref" in node:
            out.append(ref_name(node["$ref"]))
        for key in ("anyOf", "oneOf"):
            for n in node.get(key, []):
                out += refs_of(n)
        if "items" in node:
            out += refs_of(node["items"])
    return [r for i, r in enumerate(out) if r not in out[:i]]


def field_table(definition: dict, defaults: dict | None = None, types: dict | None = None) -> list[str]:
    required = set(definition.get("required", []))
    rows = ["| field | type | default | range | description |", "|---|---|---|---|---|"]
    props = definition["properties"]
    order = sorted(props, key=lambda name: name != "kind")  # kind first, then schema order
    for name in order:
        node = props[name]
        if name in required:
            default = "**required**"
        elif "default" in node:
            default = fmt_value(node["default"])
        elif defaults and name in defaults:
            default = fmt_value(defaults[name])
        else:
            default = "—"
        desc = node.get("description", "")
        if "const" in node and name == "kind":
            desc = desc or "selects this component"
        typ = (types or {}).get(name) or fmt_type(node)
        rows.append(f"| `{name}` | {cell(typ)} | {cell(default)} | {cell(fmt_range(node))} "
                    f"| {cell(desc)} |")
    return rows


def description(definition: dict) -> str:
    paragraphs = [" ".join(p.split()) for p in definition.get("description", "").split("\n\n")]
    return "\n\n".join(p for p in paragraphs if p).replace("``", "`")


# ------------------------------------------------------------------------------ the page
def generate(include_all: bool = False) -> str:
    schema = rheosim.scene_schema()
    defs = schema["$defs"]
    model = scene_model()
    top_defaults = {}
    for name, field in model.model_fields.items():
        if not field.is_required():
            top_defaults[name] = field.get_default(call_default_factory=True)

    out = [
        "<!-- Generated by docs/make_spec_reference.py from rheosim.scene_schema(); do not edit. -->",
        "",
        "# Scene spec reference",
        "",
        f"Every field a scene accepts (rheosim {rheosim.__version__}), in the order of a scene TOML file. "
        "Units are in the brackets of each description (d: mean diameter, the length unit; "
        "[-]: dimensionless; see [conventions](conventions.md)). Unknown fields are refused, "
        "and a component is chosen by its `kind`. Regenerate this page with "
        "`python docs/make_spec_reference.py > docs/spec-reference.md`.",
        "",
    ]
    if not include_all:
        out += ["Only the built-in components are listed; `rheosim schema` and `rheosim plugins` "
                "show the installed third-party ones too.", ""]

    out += ["## Scene (top level)", "", description(schema), ""]
    types = {"system": "table, see below", "run": "table, see below",
             "potentials": "list of potential tables", "noise": "noise table or none",
             "boundary": "boundary table", "integrator": "integrator table",
             "observers": "list of observer tables"}
    out += field_table(schema, top_defaults, types)
    out.append("")

    for key, header in (("system", "[system]"), ("run", "[run]")):
        name = refs_of(schema["properties"][key])[0]
        d = defs[name]
        out += [f"## `{header}` — {name}", "", description(d), ""]
        out += field_table(d)
        out.append("")

    out += ["## Components", ""]
    for key, (kind, header, heading) in COMPONENT_FIELDS.items():
        out += [f"### {heading} (`{header}`)", "", COMPONENT_NOTES[key], ""]
        for name in refs_of(schema["properties"][key]):
            d = defs[name]
            ckind = d["properties"]["kind"]["const"]
            module = origin(kind, ckind)
            if not include_all and not module.startswith("rheosim."):
                continue
            out += [f"#### `{ckind}` — {name}", "", description(d), "",
                    f"Registered by `{module}`.", ""]
            out += field_table(d)
            out.append("")
    return "\n".join(out).rstrip("\n") + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help=f"compare with {REFERENCE.name} instead of printing; exit 1 if it is stale")
    ap.add_argument("--all", action="store_true", help="include third-party components too")
    args = ap.parse_args(argv)
    text = generate(include_all=args.all)
    if args.check:
        current = REFERENCE.read_text() if REFERENCE.exists() else ""
        if current != text:
            diff = difflib.unified_diff(current.splitlines(), text.splitlines(), str(REFERENCE),
                                        "generated", lineterm="", n=1)
            sys.stderr.write("\n".join(list(diff)[:40]) + "\n")
            sys.stderr.write(f"{REFERENCE} is stale: run python docs/make_spec_reference.py > "
                             "docs/spec-reference.md\n")
            return 1
        return 0
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
