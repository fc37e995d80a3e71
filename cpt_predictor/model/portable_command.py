"""``provenance.command`` of a parameter file: the command line that produced it, naming no path of the machine.

A trained file records how it was made (``train``'s command line), but the paths of the machine it ran
on mean nothing elsewhere: :func:`portable_command` writes the data set's paths relative to the data
set, the checkout's relative to it, and any other path as its file name, and a run of numbered track
files as one bash brace expansion.
"""

from __future__ import annotations

import os
import re
import shlex
from collections.abc import Collection, Sequence
from pathlib import Path


def portable_command(
    argv: Sequence[str],
    path_options: Collection[str],
    data_paths: Sequence[str | Path],
    cwd: str | Path | None = None,
    program: str = "cpt-predictor",
) -> str:
    """``provenance.command``: the command line ``program argv...``, naming no path of the machine it ran on.

    The values of ``path_options`` (``--opt VALUE...`` or ``--opt=VALUE``) are rewritten:

    * below the *data root*, the deepest directory holding every one of ``data_paths`` (the map and the
      track files): ``<data root's name>/<path below it>``, e.g.
      ``interaction/maps/DR_USA_Roundabout_FT.osm`` (a data set lives anywhere; its inner layout is its own);
    * below the working directory ``cwd`` (a checkout: ``config/cpt_params_paper.yaml``; also data inside
      it, ``out/sim/map.osm``): relative to it;
    * anywhere else (``/tmp/x/trained.yaml``): the file name alone.

    Runs of three or more numbered files of one directory (``vehicle_tracks_000.csv`` .. ``_029.csv``) are
    written as one bash brace expansion (``vehicle_tracks_{000..029}.csv``), which expands to the same list.
    """
    here = Path(cwd) if cwd is not None else Path.cwd()
    here = here.resolve()
    root = _data_root([Path(here, p).resolve() for p in data_paths])
    if root is not None and _is_below(root, here):
        root = None  # data inside the working directory: relative to it, as typed

    def portable(value: str) -> str:
        path = Path(here, value).resolve()
        if root is not None and _is_below(path, root):
            return str(Path(root.name, path.relative_to(root)))
        if _is_below(path, here):
            return str(path.relative_to(here)) if path != here else "."
        return path.name

    out: list[str] = []
    in_paths = False
    for token in argv:
        option, eq, value = token.partition("=")
        if token.startswith("-"):
            in_paths = option in path_options and not eq
            out.append(f"{option}={portable(value)}" if eq and option in path_options else token)
        else:
            out.append(portable(token) if in_paths else token)
    return " ".join([program, *_brace_runs(out)])


def _data_root(paths: Sequence[Path]) -> Path | None:
    """The deepest directory holding every path (None without paths, or when only the filesystem root does)."""
    if not paths:
        return None
    root = Path(os.path.commonpath([str(p.parent) for p in paths]))
    return root if root.name else None


def _is_below(path: Path, directory: Path) -> bool:
    return path == directory or directory in path.parents


_NUMBERED = re.compile(r"^(?P<head>.*?)(?P<num>\d+)(?P<tail>\.[A-Za-z0-9]+)$")


def _brace_runs(tokens: list[str]) -> list[str]:
    """Tokens with runs of >= 3 consecutively numbered file names (same head, width, tail) as ``head{a..b}tail``.

    Tokens that are not numbered names, or whose head or tail would need shell quoting, are kept (quoted).
    """
    out: list[str] = []
    i = 0
    while i < len(tokens):
        m = _NUMBERED.match(tokens[i])
        j = i + 1
        if m and shlex.quote(m["head"] + m["tail"]) == m["head"] + m["tail"]:
            while j < len(tokens):
                n = _NUMBERED.match(tokens[j])
                if not (n and n["head"] == m["head"] and n["tail"] == m["tail"] and len(n["num"]) == len(m["num"])
                        and int(n["num"]) == int(m["num"]) + (j - i)):
                    break
                j += 1
        if j - i >= 3:
            last = _NUMBERED.match(tokens[j - 1])
            assert m is not None and last is not None
            out.append(f"{m['head']}{{{m['num']}..{last['num']}}}{m['tail']}")
        else:
            out.extend(shlex.quote(t) for t in tokens[i:j])
        i = j
    return out
