"""Griffe extension: hqp's Sphinx-style docstring markup, rendered by mkdocstrings.

hqp's docstrings are Google style with two Sphinx conventions that
mkdocstrings does not read by itself; after the package is loaded this
extension rewrites them:

- **roles** (``:class:`~hqp.robots.RobotState```, ``:meth:`Stack.bind```):
  each name is resolved in the scope of the object that carries the
  docstring (its members and imports, then its parents'), or as an absolute
  ``hqp.…`` path, and becomes an optional mkdocs-autorefs cross-reference: a
  link where the API pages render the target, code where they do not (a
  private module). A name outside hqp (``pinocchio.SE3``, ``ValueError``)
  stays code. In a docstring that the API pages show (an object named by a
  ``:::`` directive of ``docs/api/*.md``, and its members), a name that
  resolves to nothing in hqp is logged as a warning, so a stale reference
  fails ``mkdocs build --strict``; elsewhere it stays code.
- **``#:`` comments** above a module or class attribute are its docstring
  (``#: Every backend hqp.solve accepts.`` above ``BACKENDS = ...``).
- **literal blocks**: a paragraph ending in ``::`` introduces the indented
  code below it; the Markdown keeps the block and one colon (``::`` alone on
  its line is dropped).

Loaded from ``mkdocs.yml`` (``options: extensions: [docs/_ext/sphinx_roles.py:SphinxRoles]``).
"""

from __future__ import annotations

import builtins
import html
import logging
import re
from pathlib import Path
from typing import Any

import griffe

_log = logging.getLogger("mkdocs.plugins.hqp.sphinx_roles")

_ROLE = re.compile(r":(?:py:)?(class|func|meth|mod|data|attr|exc|obj|const):`(~?)([^`<>]+?)`")
#: Names that are not hqp's: left as code, never warned about.
_EXTERNAL = ("pinocchio", "pin", "numpy", "np", "scipy", "coal", "viser", "qpsolvers", "trimesh")


def _lookup(root: griffe.Module, path: str) -> Any:
    """The object at ``path`` (dotted, from the package root), or ``None``."""
    parts = path.split(".")
    if parts[0] != root.name:
        return None
    obj: Any = root
    for part in parts[1:]:
        try:
            obj = obj.members[part]
        except (KeyError, griffe.AliasResolutionError, griffe.CyclicAliasError):
            return None
    return obj


def _resolve(obj: Any, name: str, role: str, root: griffe.Module) -> str | None:
    """The full path of ``name`` as written in ``obj``'s docstring, or ``None``."""
    full = None
    if name.split(".")[0] == root.name:
        full = name
    else:
        head, _, tail = name.partition(".")
        scope = obj
        while scope is not None and full is None:
            try:
                base = scope.resolve(head)
            except (griffe.NameResolutionError, AttributeError, ValueError, KeyError):
                base = None
            if base is not None:
                full = f"{base}.{tail}" if tail else base
            scope = scope.parent
        if full is None and getattr(obj, "is_module", False):
            # A package that exports names lazily (``hqp.demos``): one of its submodules defines it.
            found = [
                f"{m.path}.{head}"
                for m in obj.modules.values()
                if head in m.members and not m.members[head].is_alias
            ]
            if len(found) == 1:
                full = f"{found[0]}.{tail}" if tail else found[0]
    if full is None:
        return None
    target = _lookup(root, full)
    if target is None:
        return None
    # ``hqp.solve`` is a module and the function it defines: a :func: role means the function.
    if role in ("func", "meth", "class") and getattr(target, "is_module", False):
        last = full.rsplit(".", 1)[-1]
        if last in target.members:
            full = f"{full}.{last}"
    return full


def _rewrite_roles(obj: Any, root: griffe.Module, *, check: bool) -> None:
    docstring = obj.docstring
    if docstring is None or ":`" not in docstring.value:
        return

    def replace(match: re.Match[str]) -> str:
        role, short, name = match.groups()
        name = name.lstrip(".")  # Sphinx's ".name": search from the current scope
        text = name.rsplit(".", 1)[-1] if short else name
        full = _resolve(obj, name, role, root)
        if full is not None:
            return (
                f'<autoref identifier="{html.escape(full)}" optional>'
                f"<code>{html.escape(text)}</code></autoref>"
            )
        head = name.split(".")[0]
        private = any(part.startswith("_") for part in name.split("."))
        if check and not (head in _EXTERNAL or hasattr(builtins, head) or private):
            _log.warning(
                "%s (%s:%s): docstring references %r, which hqp does not define",
                obj.path,
                getattr(obj, "relative_filepath", "?"),
                obj.lineno or 1,
                name,
            )
        return f"`{text}`"

    docstring.value = _ROLE.sub(replace, docstring.value)


_LITERAL = re.compile(r"(?m)^(?P<lead>.*?)(?P<sp>\s?)::[ \t]*$")


def _rewrite_literal_blocks(obj: Any) -> None:
    docstring = obj.docstring
    if docstring is None or "::" not in docstring.value:
        return

    def replace(match: re.Match[str]) -> str:
        lead = match["lead"]
        if not lead.strip():
            return ""  # "::" alone: the paragraph above needs no colon
        return lead + ("" if match["sp"] else ":")

    docstring.value = _LITERAL.sub(replace, docstring.value)


def _comment_docstring(attr: Any) -> None:
    """Give an attribute without docstring the ``#:`` comment lines just above it."""
    if attr.docstring is not None or attr.lineno is None:
        return
    try:
        lines = attr.parent.module.lines if hasattr(attr.parent, "module") else []
    except Exception:  # a module without source: nothing to read
        return
    block: list[str] = []
    i = attr.lineno - 2
    while 0 <= i < len(lines) and lines[i].strip().startswith("#:"):
        block.append(lines[i].strip()[2:].strip())
        i -= 1
    if block:
        attr.docstring = griffe.Docstring("\n".join(reversed(block)), parent=attr)


_API_PAGES = Path(__file__).resolve().parent.parent / "api"
_DIRECTIVE = re.compile(r"(?m)^:::\s+(\S+)")


def _shown(root: griffe.Module) -> set[int]:
    """Ids of the objects the API pages render: each ``:::`` target and its members."""
    shown: set[int] = set()

    def add(obj: Any) -> None:
        try:
            target = obj.final_target if obj.is_alias else obj
        except (griffe.AliasResolutionError, griffe.CyclicAliasError):
            return
        if id(target) in shown or not target.path.startswith(root.name):
            return
        shown.add(id(target))
        for name, member in target.members.items():
            if name.startswith("_") and not name.startswith("__"):
                continue  # private: mkdocs.yml's filters do not render it
            if member.is_alias and not member.target_path.startswith(root.name + "."):
                continue  # an import from outside hqp (numpy, __future__)
            try:
                if not member.is_module:
                    add(member)
            except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                continue

    for page in sorted(_API_PAGES.glob("*.md")):
        for path in _DIRECTIVE.findall(page.read_text()):
            obj = _lookup(root, path)
            if obj is not None:
                add(obj)
    return shown


class SphinxRoles(griffe.Extension):
    """Rewrite roles and ``#:`` comments once the whole package is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """Walk every object of the package (aliases excluded)."""
        shown = _shown(pkg)
        seen: set[int] = set()

        def walk(obj: Any) -> None:
            if id(obj) in seen:
                return
            seen.add(id(obj))
            if obj.is_attribute:
                _comment_docstring(obj)
            _rewrite_literal_blocks(obj)
            _rewrite_roles(obj, pkg, check=id(obj) in shown)
            for member in obj.members.values():
                if not member.is_alias:
                    walk(member)

        walk(pkg)
