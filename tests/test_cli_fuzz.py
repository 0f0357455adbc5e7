"""Command-line options fuzzed, verb by verb (issue 21: "no tracebacks"): every option of every
verb, found by walking the typer app (so that a new option is fuzzed without editing this file),
is given values a user may type by mistake. Whatever the value, the command either runs or is
refused with a message; an exception that escapes to the terminal fails the test. The base
invocations are tiny or are refused at their output (a folder that does not exist), so that an
accepted value costs at most one short run."""
from __future__ import annotations

import pytest
import typer.main
from typer.testing import CliRunner

from rheosim.cli.main import app

from .test_cli_errors import SCENE, SWEEP, _run_store

BAD_VALUES = ("-1", "0", "x", "", "1e400", "nan", "3,,4", "nodir/deeper/f.zarr", "run.zarr", "scene.toml")
# a path option gets only paths that must be refused (any other path is a valid output, and an
# accepted --out of a recipe would run it)
BAD_PATHS = ("", ".", "/", "nodir/deeper/f.zarr", "run.zarr", "scene.toml", "run.zarr/inside.zarr")
# verb -> (the words naming it, arguments that make a cheap or refused invocation); an option
# fuzzed here replaces the one of the same name in the base arguments
BASES = {
    "run": (["run"], ["scene.toml", "-o", "new.zarr", "--no-progress"]),
    "validate": (["validate"], ["scene.toml"]),
    "loop": (["loop"], ["scene.toml"]),
    "sweep": (["sweep"], ["sweep.toml", "-o", "nodir/s.zarr", "--no-progress"]),
    "status": (["status"], ["run.zarr"]),
    "fit": (["fit"], ["run.zarr"]),
    "converge": (["converge"], ["scene.toml", "-o", "nodir/c.zarr", "--no-progress"]),
    "export": (["export"], ["run.zarr", "-o", "t.gsd"]),
    "recipe": (["recipe", "fig4"], ["--smoke", "-o", "nodir/r.zarr", "--no-progress"]),
    "recipe fig1": (["recipe", "fig1"], ["--smoke", "-o", "nodir/r.zarr", "--no-progress"]),
    "carry pack": (["carry", "pack"], ["run.zarr", "nodir/c.zip"]),
}


def _commands() -> dict:
    """{'run': command, 'recipe fig4': command, ...} (typer's own click: duck-typed)."""
    root = typer.main.get_command(app)
    ctx = root.context_class(root)
    out = {}
    for name in root.list_commands(ctx):
        cmd = root.get_command(ctx, name)
        if hasattr(cmd, "list_commands"):
            sub_ctx = cmd.context_class(cmd)
            for sub in cmd.list_commands(sub_ctx):
                out[f"{name} {sub}"] = cmd.get_command(sub_ctx, sub)
        else:
            out[name] = cmd
    return out


def _value_options(cmd) -> list:
    return [p for p in cmd.params if getattr(p, "param_type_name", "") == "option" and not p.is_flag
            and p.name != "help"]


def _is_path(param) -> bool:
    """A Path-typed option (click's ParamType where typer exposes it, else typer's annotation)."""
    kind = getattr(param, "type", None)
    if kind is not None:
        return type(kind).__name__ == "Path"
    return "Path" in repr(getattr(getattr(param, "type_descriptor", None), "annotation", None))


def _cases():
    cases = []
    for verb, cmd in _commands().items():
        base = BASES.get(verb) or BASES.get(verb.split()[0])
        if base is None or verb == "recipe list":
            continue
        words = verb.split() if verb.startswith(("recipe ", "carry ")) else base[0]
        for opt in _value_options(cmd):
            cases.append(pytest.param(words, base[1], opt.opts[0], id=f"{verb}:{opt.opts[0]}"))
    return cases


def _with(args: list[str], option: str, value: str, aliases: list[str]) -> list[str]:
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
            continue
        if a in aliases:
            skip = True
            continue
        out.append(a)
    return out + [option, value]


@pytest.fixture
def ws(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scene.toml").write_text(SCENE)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    _run_store(tmp_path / "run.zarr")
    return tmp_path


def test_every_verb_with_value_options_is_fuzzed():
    """The walk finds the verbs (a renamed verb without a base here would be fuzzed silently less)."""
    verbs = {c.values[0][0] if len(c.values[0]) == 1 else " ".join(c.values[0]) for c in _cases()}
    assert {"run", "sweep", "converge", "export", "recipe fig4", "recipe fig1", "carry pack"} <= verbs, verbs
    assert len(_cases()) >= 25


@pytest.mark.parametrize(("words", "base", "option"), _cases())
def test_no_option_value_ends_in_a_traceback(ws, words, base, option):
    cmd = _commands()[" ".join(words)]
    aliases = next(p.opts + p.secondary_opts for p in cmd.params if option in p.opts)
    runner = CliRunner()
    param = next(p for p in cmd.params if option in p.opts)
    for value in BAD_PATHS if _is_path(param) else BAD_VALUES:
        args = words + _with(base, option, value, aliases)
        res = runner.invoke(app, args)
        escaped = res.exception is not None and not isinstance(res.exception, SystemExit)
        assert not escaped, f"{args}: {type(res.exception).__name__}: {res.exception}\n{res.output}"
        assert "Traceback" not in res.output, f"{args}:\n{res.output}"
        assert res.exit_code in (0, 1, 2), f"{args}: exit {res.exit_code}\n{res.output}"
