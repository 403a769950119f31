#!/usr/bin/env python3
"""Checks that calibench's module dependencies run one way (DEVELOPERS.md), in the includes
and in the CMake links alike.

    scripts/check-module-deps.py [REPO]     # exit 1 and one line per violation
    scripts/check-module-deps.py --self-test

Library code is each module's include/ and src/ folders (for methods/, every method folder's
too). An include of "calibench/<name>/..." names the module that holds <name>; a CMake link
to calibench::<name> or calibench_<name> in a module's CMakeLists.txt names it likewise. An
include that climbs out of the module with "../" (into tests/, say) is a violation as well.
Programs (cli/, python/, tools/, bench/, tests/ and the tools/ folders of methods) may use any
module; nothing may use cli.
"""
import os
import re
import sys
import tempfile

# module -> the modules it may use (itself always).
ALLOWED = {
    "core": set(),
    "scenes": {"core"},
    "raycast": {"scenes", "core"},
    "render": {"raycast", "scenes", "core"},
    "methods": {"core"},
    "validate": {"methods", "core", "render"},
    "reports": {"validate", "core"},
}
# validate uses render only through the generator facade.
ALLOWED_HEADERS = {("validate", "render"): {"calibench/render/generate.hpp"}}
# CMake helper targets that are not modules.
HELPERS = {"warnings", "pcl", "torch", "module"}

INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)
LINK = re.compile(r"\bcalibench(?:::|_)([a-z0-9_]+)")


def method_names(repo):
    """Include prefixes and target names that belong to the methods module."""
    names = {"methods", "methods_all"}
    root = os.path.join(repo, "methods")
    for d in os.listdir(root):
        inc = os.path.join(root, d, "include", "calibench")
        if os.path.isdir(inc):
            names.update(os.listdir(inc))
        if os.path.isfile(os.path.join(root, d, "CMakeLists.txt")):
            names.add(d)
    return names


def module_of(name, methods):
    if name in ALLOWED or name in ("cli", "python"):
        return name
    if name in methods:
        return "methods"
    return None


def library_files(repo, module):
    """(path, is_cmake) of the module's library code and build files."""
    root = os.path.join(repo, module)
    for dirpath, dirnames, filenames in os.walk(root):
        rel = os.path.relpath(dirpath, root).split(os.sep)
        if "tools" in rel:  # experiment drivers of a method folder: programs, not library
            dirnames[:] = []
            continue
        for f in filenames:
            path = os.path.join(dirpath, f)
            if f == "CMakeLists.txt":
                yield path, True
            elif f.endswith((".cpp", ".hpp", ".h", ".cc")) and ("include" in rel or "src" in rel):
                yield path, False


def cmake_links(text):
    """The calibench targets a module's CMakeLists.txt names (links, conditions, variables),
    leaving out the calls that configure an executable of the folder (a tool)."""
    text = re.sub(r"#[^\n]*", "", text)
    for call in re.finditer(r"\b(target_[a-z_]+|add_executable|set_target_properties)\s*\(([^)]*)\)",
                            text, re.S):
        args = call.group(2).split()
        if args and not args[0].startswith("calibench_"):
            text = text.replace(call.group(0), "")
    return {m.group(1) for m in LINK.finditer(text)}


def check(repo):
    methods = method_names(repo)
    problems = []
    for module, allowed in ALLOWED.items():
        if not os.path.isdir(os.path.join(repo, module)):
            continue
        for path, is_cmake in library_files(repo, module):
            rel = os.path.relpath(path, repo)
            text = open(path, encoding="utf-8", errors="replace").read()
            if is_cmake:
                for name in sorted(cmake_links(text)):
                    if name in HELPERS:
                        continue
                    dep = module_of(name, methods)
                    if dep is None or dep == module or dep in allowed:
                        continue
                    problems.append(f"{rel}: links calibench::{name} ({dep}); {module} may use "
                                    f"only {', '.join(sorted(allowed)) or 'nothing'}")
                continue
            for line_no, line in enumerate(text.splitlines(), 1):
                m = INCLUDE.match(line)
                if not m:
                    continue
                header = m.group(1)
                if header.startswith("../") and os.path.normpath(
                        os.path.join(os.path.dirname(rel), header)).split(os.sep)[0] != module:
                    problems.append(f"{rel}:{line_no}: includes {header}, outside {module}/")
                    continue
                parts = header.split("/")
                if len(parts) < 3 or parts[0] != "calibench":
                    continue
                dep = module_of(parts[1], methods)
                if dep is None or dep == module:
                    continue
                only = ALLOWED_HEADERS.get((module, dep))
                if dep in allowed and (only is None or header in only):
                    continue
                problems.append(f"{rel}:{line_no}: includes {header} ({dep}); {module} may use "
                                f"only {', '.join(sorted(allowed)) or 'nothing'}"
                                + (f" ({dep}: only {', '.join(sorted(only))})" if only else ""))
    return problems


def self_test():
    """The checker finds each kind of violation in a small tree, and passes a clean one."""
    def write(root, rel, text):
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)

    with tempfile.TemporaryDirectory() as root:
        write(root, "methods/CMakeLists.txt", "calibench_module(methods PUBLIC_LIBS calibench::core)\n")
        write(root, "methods/edges/include/calibench/edges/edges.hpp", "#pragma once\n")
        write(root, "core/src/a.cpp", '#include "calibench/core/a.hpp"\n')
        write(root, "reports/src/r.cpp", '#include "calibench/validate/record.hpp"\n')
        write(root, "reports/CMakeLists.txt",
              "calibench_module(reports PUBLIC_LIBS calibench::validate calibench::core)\n")
        write(root, "validate/src/g.cpp", '#include "calibench/render/generate.hpp"\n')
        assert check(root) == [], check(root)
        write(root, "core/src/b.cpp", '#include "calibench/scenes/scene.hpp"\n')
        write(root, "reports/src/m.cpp", '#include "calibench/edges/edges.hpp"\n')
        write(root, "validate/src/h.cpp", '#include "calibench/render/renderer.hpp"\n')
        write(root, "methods/edges/src/t.cpp", '#include "../../../tests/x/helper.hpp"\n')
        write(root, "render/CMakeLists.txt",
              "calibench_module(render PUBLIC_LIBS calibench::core calibench::validate)\n")
        found = check(root)
        expected = ["core/src/b.cpp:1", "reports/src/m.cpp:1", "validate/src/h.cpp:1",
                    "methods/edges/src/t.cpp:1", "render/CMakeLists.txt: links calibench::validate"]
        for e in expected:
            assert any(p.startswith(e) for p in found), (e, found)
        assert len(found) == len(expected), found
    print("self-test passed")


def main():
    if sys.argv[1:] == ["--self-test"]:
        self_test()
        return 0
    repo = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))
    problems = check(repo)
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} dependency violation(s); the rules are in DEVELOPERS.md")
        return 1
    print("module dependencies run one way (DEVELOPERS.md)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
