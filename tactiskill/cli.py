"""The command lines' one argument style: ``python -m tactiskill.<tool> [command] key=value ...``, as Hydra's
overrides for ``python -m tactiskill``. Each command declares its arguments as a dataclass whose fields are
the keys (type, default, ``help`` metadata); ``--help`` lists them. A field without a default is required.

    @dataclass
    class ShowArgs:
        root: Path = arg("dataset root")
        out: Path | None = arg("PNG path", None)

    sys.exit(run("python -m tactiskill.data", __doc__, {"show": (ShowArgs, show, "render a sequence")}))

Values: ``true``/``false`` for booleans, ``null`` for None, ``a,b,c`` or ``[a,b,c]`` for lists.
"""

from __future__ import annotations

import dataclasses
import sys
import types
import typing
from collections.abc import Callable

TRUE, FALSE = ("true", "yes", "1", "on"), ("false", "no", "0", "off")


class UsageError(ValueError):
    """A command line that does not parse (unknown key, missing key, a value of the wrong type)."""


def _items(body: str, key: str) -> list[str]:
    """A list's items: split on the commas outside quotes ('a,b' or "a,b" is one item, without its quotes)."""
    items, cur, quote = [], "", None
    for ch in body:
        if quote:
            quote, cur = (None, cur) if ch == quote else (quote, cur + ch)
        elif ch in "'\"":
            quote = ch
        elif ch == ",":
            items, cur = items + [cur], ""
        else:
            cur += ch
    if quote:
        raise UsageError(f"{key}=[{body}]: unclosed {quote}")
    return [t.strip() for t in items + [cur] if t.strip()]


def _convert(tp, text: str, key: str):
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if text.lower() in ("null", "none"):
            return None
        return _convert(args[0], text, key)
    if origin is list:
        (inner,) = typing.get_args(tp)
        body = text[1:-1] if text.startswith("[") and text.endswith("]") else text
        return [_convert(inner, t, key) for t in _items(body, key)]
    if tp is bool:
        if text.lower() in TRUE:
            return True
        if text.lower() in FALSE:
            return False
        raise UsageError(f"{key}={text}: expected true or false")
    try:
        return tp(text)
    except ValueError:
        raise UsageError(f"{key}={text}: expected {getattr(tp, '__name__', tp)}") from None


def parse_args(cls, argv: list[str], prog: str = ""):
    """An instance of the dataclass ``cls`` from ``key=value`` arguments."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    given = {}
    for a in argv:
        key, sep, value = a.partition("=")
        key = key.replace("-", "_")
        if not sep:
            raise UsageError(f"{prog}: arguments are key=value, got {a!r} (--help lists the keys)")
        if key not in fields:
            raise UsageError(f"{prog}: unknown key {key!r}; known: {', '.join(fields)}")
        given[key] = _convert(hints[key], value, key)
    missing = [n for n, f in fields.items() if n not in given and f.default is dataclasses.MISSING]
    if missing:
        raise UsageError(f"{prog}: missing {', '.join(f'{m}=...' for m in missing)} (--help lists the keys)")
    return cls(**given)


def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is list:
        return f"list[{_type_name(typing.get_args(tp)[0])}]"
    return "null" if tp is type(None) else getattr(tp, "__name__", str(tp))


def _show(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    return str(v)


def usage(prog: str, doc: str, commands: dict) -> str:
    lines = [f"usage: {prog} {'<command> ' if None not in commands else ''}key=value ...", "", (doc or "").strip(), ""]
    for name, (cls, _, help_) in commands.items():
        lines.append(f"{name}: {help_}" if name else help_)
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            default = "required" if f.default is dataclasses.MISSING else f"default {_show(f.default)}"
            lines.append(f"  {f.name}=<{_type_name(hints[f.name])}>  {f.metadata.get('help', '')} ({default})")
        lines.append("")
    return "\n".join(lines)


def run(prog: str, doc: str, commands: dict[str | None, tuple[type, Callable, str]], argv=None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``) for one of ``commands`` (name -> (args dataclass, function,
    help); the name ``None`` for a tool without commands) and call its function with the parsed arguments.
    Returns the function's exit code; a usage error prints one line and returns 2."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(usage(prog, doc, commands))
        return 0
    if None in commands:
        name = None
    elif not argv or argv[0] not in commands:
        print(f"{prog}: give a command: {', '.join(commands)} (--help lists their keys)", file=sys.stderr)
        return 2
    else:
        name = argv.pop(0)
    cls, fn, _ = commands[name]
    try:
        args = parse_args(cls, argv, f"{prog}{' ' + name if name else ''}")
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return int(fn(args) or 0)


def arg(help_: str, default=dataclasses.MISSING):
    """A dataclass field with its ``--help`` text (no default: the key is required)."""
    return dataclasses.field(default=default, metadata={"help": help_})
