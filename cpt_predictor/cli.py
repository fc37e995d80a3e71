"""The ``cpt-predictor`` command line: one entry point, one module per subcommand.

Each subcommand is a module ``cpt_predictor.commands.<name>`` (``check_model`` is the
subcommand ``check-model``) providing ``add_arguments(parser)`` and ``run(args) -> int``; the
first line of its docstring is its help.  Modules are discovered, so adding a subcommand touches
no shared file.  :func:`main` imports only the module of the subcommand that runs (the others'
help is read from their source), and command modules import heavy dependencies inside ``run``,
so ``cpt-predictor --help`` stays fast and a missing optional dependency of one subcommand does
not break the others.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import importlib.util
import pkgutil
import sys
from collections.abc import Sequence

from cpt_predictor import __version__, commands


def command_modules() -> dict[str, str]:
    """Subcommand name -> module name under ``cpt_predictor.commands``, sorted by name."""
    found = {
        info.name.replace("_", "-"): info.name
        for info in pkgutil.iter_modules(commands.__path__)
        if not info.name.startswith("_")
    }
    return dict(sorted(found.items()))


def _help_of(doc: str | None) -> str:
    """A command's help: the first line of its module docstring, without a ``name:`` prefix."""
    lines = (doc or "").strip().splitlines()
    return lines[0].split(":", 1)[-1].strip() if lines else ""


def _source_doc(module_name: str) -> str | None:
    """The docstring of a command module read from its source, without importing it (None: import it)."""
    try:
        spec = importlib.util.find_spec(f"cpt_predictor.commands.{module_name}")
        source = spec.loader.get_source(spec.name) if spec and spec.loader else None  # type: ignore[attr-defined]
        if source is None:
            return None
        return ast.get_docstring(ast.parse(source), clean=False) or ""
    except (ImportError, AttributeError, SyntaxError, ValueError, OSError):
        return None


def build_parser(command: str | None = "*") -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand.

    ``command`` is the subcommand whose arguments are needed: only its module is imported (the
    others are listed with their help); ``"*"`` (the default) imports every module and adds every
    subcommand's arguments.
    """
    parser = argparse.ArgumentParser(
        prog="cpt-predictor",
        description="Pass/yield prediction at conflict points with Cumulative Prospect Theory "
        "(Sun, Zhan, Hu & Tomizuka, ITSC 2019).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in command_modules().items():
        full = command == "*" or command == name
        doc = None if full else _source_doc(module_name)
        module = None
        if doc is None:
            module = _module(module_name)
            doc = module.__doc__
        help_text = _help_of(doc)
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module_name)
        if full and module is not None:
            module.add_arguments(p)
    return parser


def _command_in(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (its first non-option word), or None."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return None


def _module(name: str):  # a module object
    return importlib.import_module(f"cpt_predictor.commands.{name}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``cpt-predictor``; returns the process exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_in(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(_module(args._module).run(args) or 0)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # one clear line for the user instead of a traceback
        if getattr(exc, "user_facing", False) or isinstance(exc, (ValueError, OSError)):
            print(f"cpt-predictor {args.command}: error: {exc}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":
    sys.exit(main())
