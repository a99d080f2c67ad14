"""Python 3.8 check of every source file (FreeCAD 0.20/0.21 Windows bundles
ship Python 3.8).  Run it *under* Python 3.8:

    python3.8 scripts/check_py38.py [PATH...]

1. Syntax: each file is compiled by this interpreter.
2. Standard-library names: every ``import M`` / ``from M import a`` of a
   standard-library module, and every ``M.attr`` read through such an
   import, must exist in this interpreter's standard library (``math.lcm``,
   ``functools.cache`` or ``typing.TypeAlias`` would not).

Third-party modules (numpy, FreeCAD, PySide, pytest...) are not checked:
their names depend on their own versions.  Prints one line per finding and
exits 1 when there is any.
"""

import ast
import importlib
import importlib.util
import os
import sys
import sysconfig

DEFAULT_PATHS = ("sizingwb", "tests", "bench", "scripts", "InitGui.py", "Init.py")
STDLIB = os.path.realpath(sysconfig.get_paths()["stdlib"])


def _files(paths):
    for p in paths:
        if os.path.isfile(p):
            yield p
            continue
        for root, dirs, names in os.walk(p):
            dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d != "__pycache__")
            for n in sorted(names):
                if n.endswith(".py"):
                    yield os.path.join(root, n)


_cache = {}


def _stdlib_module(name):
    """The module ``name`` of this interpreter's standard library, or None."""
    if name not in _cache:
        mod = None
        if _is_stdlib_name(name):
            try:
                mod = importlib.import_module(name)
            except ImportError:
                pass
        _cache[name] = mod
    return _cache[name]


def _is_stdlib_name(name):
    top = name.split(".")[0]
    if top in sys.builtin_module_names:
        return True
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return False
    origin = os.path.realpath(getattr(spec, "origin", None) or "")
    return spec is not None and origin.startswith(STDLIB + os.sep) and "site-packages" not in origin


def check_file(path):
    """[(line, message)] for one file."""
    with open(path, "rb") as f:
        source = f.read()
    try:
        tree = compile(source, path, "exec", ast.PyCF_ONLY_AST)
        compile(source, path, "exec")
    except SyntaxError as exc:
        return [(exc.lineno or 0, "syntax error under Python %s: %s"
                 % (sys.version.split()[0], exc.msg))]
    out = []
    aliases = {}  # local name -> stdlib module
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if _is_stdlib_name(a.name):
                    if _stdlib_module(a.name) is None:
                        out.append((node.lineno, "no module %s in Python 3.8" % a.name))
                    elif a.asname:
                        aliases[a.asname] = a.name
                    else:
                        aliases[a.name.split(".")[0]] = a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if not _is_stdlib_name(node.module) or node.module == "__future__":
                continue
            mod = _stdlib_module(node.module)
            if mod is None:
                out.append((node.lineno, "no module %s in Python 3.8" % node.module))
                continue
            for a in node.names:
                if a.name == "*":
                    continue
                if not hasattr(mod, a.name) and _stdlib_module(node.module + "." + a.name) is None:
                    out.append((node.lineno, "%s has no %s in Python 3.8" % (node.module, a.name)))
    for node in ast.walk(tree):
        # M.attr (M.sub.attr) read through a stdlib import
        if not isinstance(node, ast.Attribute) or not isinstance(node.ctx, ast.Load):
            continue
        chain = []
        cur = node
        while isinstance(cur, ast.Attribute):
            chain.append(cur.attr)
            cur = cur.value
        if not isinstance(cur, ast.Name) or cur.id not in aliases:
            continue
        if len(chain) > 1:
            continue  # the inner Attribute node is checked on its own
        mod = _stdlib_module(aliases[cur.id])
        if mod is not None and not hasattr(mod, chain[0]):
            out.append((node.lineno, "%s has no %s in Python 3.8" % (aliases[cur.id], chain[0])))
    return out


def main(argv):
    paths = argv or [p for p in DEFAULT_PATHS if os.path.exists(p)]
    n = bad = 0
    for path in _files(paths):
        n += 1
        for line, msg in check_file(path):
            bad += 1
            print("%s:%d: %s" % (path, line, msg))
    print("check_py38: %d files under Python %s, %d finding(s)"
          % (n, sys.version.split()[0], bad))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
