"""Which files a scene may name, and how scene text is shown in messages.

A scene names other files (``include``, ``mesh``, material textures). Each must
resolve, after symbolic links, to a regular file inside the folder of the scene file
that was opened, or one of its subfolders, or inside a folder the user allowed on
purpose (``--allow-path DIR``; ``load_scene(path, allow=...)``). :func:`confine` is that
rule; the reader calls it for every name and turns a :class:`PathRefused` into an error
naming its file and line (docs/scene-format.md, "Files a scene names").

A refusal of a name outside the allowed folders says the same whether or not the file
exists, so a scene cannot probe the machine it is opened on. :func:`shown` and
:func:`escaped` make scene text safe to print: control characters escaped (a scene
cannot write to the terminal), long tokens cut.
"""
from __future__ import annotations

import os
import stat
import unicodedata
from collections.abc import Iterable

#: echoed tokens longer than this are cut (with "…")
TOKEN_SHOWN = 40

#: what --allow-path is called on the command line (named in every refusal)
ALLOW_OPTION = "--allow-path DIR"

# Unicode categories that are not shown raw: controls, format characters (bidi
# overrides), line and paragraph separators, surrogates (undecodable file names).
_HIDDEN = frozenset(("Cc", "Cf", "Zl", "Zp", "Cs"))


class PathRefused(ValueError):
    """A name that :func:`confine` refuses. ``reason`` is ``"outside"`` (outside the
    scene's folder and the allowed ones, whether or not it exists), ``"missing"``,
    ``"not_regular"`` (a folder, FIFO, device, socket) or ``"unreadable"``; ``name`` is
    the token as written. ``phrase(kind)`` is the message without file and line."""

    def __init__(self, reason: str, name: str, detail: str = "", widened: bool = False):
        self.reason, self.name, self.detail, self.widened = reason, name, detail, widened
        super().__init__(self.phrase("file"))

    def phrase(self, kind: str) -> str:
        """E.g. ``included file '../x.scn' is outside the scene's folder; ...``."""
        who = f"{kind} {shown(self.name)}"
        if self.reason == "outside":
            where = "the scene's folder and the allowed folders" if self.widened else "the scene's folder"
            return f"{who} is outside {where} (to let a scene read another folder, allow it with {ALLOW_OPTION})"
        if self.reason == "missing":
            return f"{who} not found"
        if self.reason == "not_regular":
            return f"{who} is not a regular file"
        return f"{who} cannot be read: {self.detail}"


def escaped(text: str) -> str:
    """``text`` with control and other invisible characters written as ``\\x1b``,
    ``\\u202e``, ... (as ``repr`` writes them); everything else unchanged."""
    if text.isprintable():
        return text
    return "".join(_escape_char(c) for c in text)


def _escape_char(c: str) -> str:
    if c == " " or unicodedata.category(c) not in _HIDDEN:
        return c
    n = ord(c)
    return f"\\x{n:02x}" if n < 0x100 else f"\\u{n:04x}" if n < 0x10000 else f"\\U{n:08x}"


def shown(token: str, limit: int = TOKEN_SHOWN) -> str:
    """A token of a scene as an error shows it: quoted, escaped, at most ``limit``
    characters between the quotes (cut with "…", never inside an escape)."""
    pieces = [_escape_char(c) for c in token]
    if sum(map(len, pieces)) > limit:
        out, size = [], 0
        for p in pieces:
            if size + len(p) > limit - 1:
                break
            out.append(p)
            size += len(p)
        pieces = [*out, "…"]
    return "'" + "".join(pieces) + "'"


def folders(allow: str | os.PathLike | Iterable[str | os.PathLike] | None) -> tuple[str, ...]:
    """The allowed folders as absolute real paths. ``allow`` is one folder or several;
    each must be an existing folder (ValueError otherwise, TypeError for a non-path)."""
    if allow is None:
        return ()
    if isinstance(allow, (str, bytes, os.PathLike)):
        allow = (allow,)
    out = []
    for a in allow:
        if not isinstance(a, (str, bytes, os.PathLike)):
            raise TypeError(f"allowed folders must be paths, got {type(a).__name__}")
        a = os.fsdecode(os.fspath(a))
        if not os.path.isdir(a):
            raise ValueError(f"allowed folder {escaped(a)}: no such folder")
        out.append(os.path.realpath(a))
    return tuple(out)


def _inside(path: str, folder: str) -> bool:
    path, folder = os.path.normcase(path), os.path.normcase(folder)
    try:
        return os.path.commonpath([path, folder]) == folder
    except ValueError:  # different drives (Windows)
        return False


def confine(name: str, base_dir: str, root: str, allowed: Iterable[str] = ()) -> str:
    """The real path of the regular file that the token ``name`` names, read relative
    to ``base_dir`` (the folder of the file that names it); PathRefused unless it lies
    inside ``root`` (the folder of the scene that was opened) or one of ``allowed``
    (real paths, see :func:`folders`), after every symbolic link.

    ``..`` is applied to the name as written before links are followed (as the reader
    always has), so nothing outside is looked at to decide a name that stays inside.
    Nothing is opened: a FIFO or a device is refused from its ``stat``.
    """
    if "\0" in name:
        raise PathRefused("missing", name)
    lexical = os.path.normpath(os.path.join(os.path.abspath(base_dir), name))
    real = os.path.realpath(lexical)
    allowed = tuple(allowed)
    if not any(_inside(real, os.path.realpath(f)) for f in (root, *allowed)):
        raise PathRefused("outside", name, widened=bool(allowed))
    try:
        st = os.stat(real)
    except FileNotFoundError:
        raise PathRefused("missing", name) from None
    except OSError as exc:
        raise PathRefused("unreadable", name, exc.strerror or str(exc)) from None
    if not stat.S_ISREG(st.st_mode):
        raise PathRefused("not_regular", name)
    return real
