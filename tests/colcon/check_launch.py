"""Checks silo_dem's launch files, installed and in the source tree (run by check.sh).

    python check_launch.py INSTALLED_SHARE_DIR SOURCE_LAUNCH_DIR

With the ROS 2 `launch` and `launch_xml` packages importable (a ROS 2 installation), both files
are run for real by a LaunchService, installed and from the source tree, with
`node_options:=--help`: the installed copy must start the installed binary (its usage text), the
source copy `silo-dem` from PATH (a stand-in script that prints its arguments). Without them
(Debian and PyPI have no usable `launch`), the files are checked without being run: the XML
is parsed and its structure, arguments and substitutions checked, its one $(eval) expression
evaluated with $(dirname) and $(var) filled in by hand; the .py is imported with a stand-in
`launch` module that records the actions, and the binary rule is checked on both trees.
Prints one "ok - ..." or "FAIL - ..." line per check; the exit status is the failure count.
"""

import importlib.util
import os
import re
import stat
import subprocess
import sys
import tempfile
import types
import xml.etree.ElementTree as ET

ARGS = ["silo_dem", "params_file", "node_name", "namespace", "node_options", "extra_args"]
# Substitutions launch_xml knows (ros2/launch and launch_ros, Jazzy).
XML_SUBSTITUTIONS = {
    "var", "dirname", "filename", "eval", "env", "optenv", "find-pkg-share", "find-pkg-prefix",
    "find-exec", "exec-in-pkg", "anon", "command", "not", "and", "or", "equals", "not-equals",
    "if", "path-join", "file-content", "launch-log-dir", "parameter", "param",
}

failures = 0


def check(what, condition, detail=""):
    global failures
    if condition:
        print(f"ok - {what}")
    else:
        failures += 1
        print(f"FAIL - {what}{': ' + detail if detail else ''}")


def installed_binary(share_dir):
    return os.path.normpath(os.path.join(share_dir, "..", "..", "lib", "silo_dem", "silo-dem"))


# --- with the real launch packages ---------------------------------------------------------

def run_launch(path, arguments):
    """Runs one launch file in a LaunchService (in this process) and returns its exit code."""
    from launch import LaunchDescription, LaunchService
    from launch.actions import IncludeLaunchDescription
    from launch.launch_description_sources import (FrontendLaunchDescriptionSource,
                                                   PythonLaunchDescriptionSource)
    source = (PythonLaunchDescriptionSource(path) if path.endswith(".py")
              else FrontendLaunchDescriptionSource(path))
    pairs = [tuple(a.split(":=", 1)) for a in arguments]
    service = LaunchService(argv=arguments)
    service.include_launch_description(
        LaunchDescription([IncludeLaunchDescription(source, launch_arguments=pairs)]))
    return service.run()


def check_with_launch(share_dir, source_dir):
    import launch
    print(f"# launch files run by the real launch package ({os.path.dirname(launch.__file__)})")
    with tempfile.TemporaryDirectory() as bin_dir:
        fake = os.path.join(bin_dir, "silo-dem")
        with open(fake, "w") as f:
            f.write('#!/bin/sh\necho "silo-dem from PATH: $*"\n')
        os.chmod(fake, os.stat(fake).st_mode | stat.S_IXUSR)
        env = dict(os.environ, PATH=bin_dir + os.pathsep + os.environ.get("PATH", ""))
        for name in ("silo_dem.launch.py", "silo_dem.launch.xml"):
            for tree, directory in (("installed", share_dir), ("source", source_dir)):
                path = os.path.join(directory, name)
                out = subprocess.run(
                    [sys.executable, __file__, "--run", path, "node_options:=--help",
                     "node_name:=silo_a"],
                    env=env, capture_output=True, text=True, timeout=60)
                text = out.stdout + out.stderr
                params = os.path.join(directory, "params.yaml")
                if tree == "installed":
                    good = "Usage: silo-dem node" in text and "silo-dem from PATH" not in text
                else:
                    good = (f"silo-dem from PATH: node --help --ros-args -r __node:=silo_a "
                            f"-r __ns:=/ --params-file {params}") in text
                what = ("starts the installed binary" if tree == "installed"
                        else "starts silo-dem from PATH with the params.yaml beside it")
                check(f"{name} ({tree}) {what}",
                      out.returncode == 0 and good, text[-2000:])


# --- without them --------------------------------------------------------------------------

def xml_substitutions(text):
    return re.findall(r"\$\(([a-z-]+)", text)


def check_xml(share_dir, source_dir):
    path = os.path.join(share_dir, "silo_dem.launch.xml")
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        check("silo_dem.launch.xml is well-formed XML", False, str(e))
        return
    check("silo_dem.launch.xml is well-formed XML with a <launch> root", root.tag == "launch")
    declared = [a.get("name") for a in root.findall("arg")]
    check("silo_dem.launch.xml declares the arguments " + ", ".join(ARGS), declared == ARGS,
          str(declared))
    known = {"arg", "let", "executable"}
    check("silo_dem.launch.xml uses only <arg>, <let>, <executable>",
          {child.tag for child in root} <= known, str({child.tag for child in root}))
    attributes = " ".join(v for e in root.iter() for v in e.attrib.values())
    unknown = set(xml_substitutions(attributes)) - XML_SUBSTITUTIONS
    check("silo_dem.launch.xml uses only launch_xml substitutions", not unknown, str(unknown))
    executables = root.findall("executable")
    cmd = executables[0].get("cmd", "") if len(executables) == 1 else ""
    check("silo_dem.launch.xml runs one executable with every argument",
          all(f"$(var {a})" in cmd for a in ARGS) and cmd.startswith("$(var silo_dem) node "), cmd)
    lets = {e.get("name"): e.get("value") for e in root.findall("let")}
    default = next(a.get("default") for a in root.findall("arg") if a.get("name") == "silo_dem")
    match = re.fullmatch(r"""\$\(eval "(.*)" '(\w+)'\)""", default or "")
    check("silo_dem.launch.xml: the silo_dem default is one $(eval) with its module", match,
          str(default))
    if not match:
        return
    for tree, directory, expected in (("installed", share_dir, installed_binary(share_dir)),
                                      ("source", source_dir, "silo-dem")):
        # launch_xml fills in $(dirname) and $(var) before evaluating; done by hand here.
        def fill(text):
            text = text.replace("$(dirname)", directory)
            return re.sub(r"\$\(var (\w+)\)", lambda m: fill(lets[m.group(1)]), text)
        expression = fill(match.group(1))
        module = importlib.import_module(match.group(2))
        value = eval(expression, {}, {module.__name__: module})
        check(f"silo_dem.launch.xml ({tree}): silo_dem defaults to {expected}",
              os.path.normpath(value) == os.path.normpath(expected)
              if expected != "silo-dem" else value == expected, value)


class Recorded:
    """A stand-in launch entity: keeps the arguments it was made with."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def stub_launch():
    modules = {}
    for name in ("launch", "launch.actions", "launch.substitutions"):
        modules[name] = types.ModuleType(name)
    classes = {"launch": ["LaunchDescription"],
               "launch.actions": ["DeclareLaunchArgument", "ExecuteProcess"],
               "launch.substitutions": ["LaunchConfiguration"]}
    for module, names in classes.items():
        for name in names:
            setattr(modules[module], name, type(name, (Recorded,), {}))
    sys.modules.update(modules)


def check_py(share_dir, source_dir):
    stub_launch()
    for tree, directory, expected in (("installed", share_dir, installed_binary(share_dir)),
                                      ("source", source_dir, "silo-dem")):
        path = os.path.join(directory, "silo_dem.launch.py")
        spec = importlib.util.spec_from_file_location(f"silo_dem_launch_{tree}", path)
        module = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(module)
            description = module.generate_launch_description()
        except Exception as e:  # noqa: BLE001 -- any error is the failure being reported
            check(f"silo_dem.launch.py ({tree}) imports and describes", False, repr(e))
            continue
        entities = description.args[0]
        declared = {e.args[0]: e.kwargs.get("default_value") for e in entities
                    if type(e).__name__ == "DeclareLaunchArgument"}
        check(f"silo_dem.launch.py ({tree}) declares the arguments " + ", ".join(ARGS),
              list(declared) == ARGS, str(list(declared)))
        check(f"silo_dem.launch.py ({tree}): silo_dem defaults to {expected}",
              os.path.normpath(str(declared.get("silo_dem"))) == os.path.normpath(expected)
              if expected != "silo-dem" else declared.get("silo_dem") == expected,
              str(declared.get("silo_dem")))
        check(f"silo_dem.launch.py ({tree}): params_file defaults to the params.yaml beside it",
              declared.get("params_file") == os.path.join(directory, "params.yaml")
              and os.path.isfile(declared["params_file"]), str(declared.get("params_file")))
        processes = [e for e in entities if type(e).__name__ == "ExecuteProcess"]
        used = []
        for part in processes[0].kwargs.get("cmd", []) if len(processes) == 1 else []:
            for piece in part if isinstance(part, list) else [part]:
                if type(piece).__name__ == "LaunchConfiguration":
                    used.append(piece.args[0])
        check(f"silo_dem.launch.py ({tree}) runs one process with every argument",
              sorted(used) == sorted(ARGS), str(used))


FLOW_ARGS = ["silo_dem", "flow_controller", "params_file", "node_name",
             "target_mass_rate_kg_per_s", "node_options", "controller_options"]


def check_flow_control(share_dir, source_dir):
    """flow_control.launch.xml/.py: both processes, every argument used, the binary rule."""
    for tree, directory in (("installed", share_dir), ("source", source_dir)):
        path = os.path.join(directory, "flow_control.launch.xml")
        root = ET.parse(path).getroot()
        declared = [a.get("name") for a in root.findall("arg")]
        cmds = " ".join(e.get("cmd", "") for e in root.findall("executable"))
        check(f"flow_control.launch.xml ({tree}) declares {', '.join(FLOW_ARGS)} and runs two "
              "executables using every one", declared == FLOW_ARGS
              and len(root.findall("executable")) == 2
              and all(f"$(var {a})" in cmds for a in FLOW_ARGS), str(declared))
        unknown = set(xml_substitutions(ET.tostring(root, encoding="unicode"))) - XML_SUBSTITUTIONS
        check(f"flow_control.launch.xml ({tree}) uses only launch_xml substitutions", not unknown,
              str(unknown))
        stub_launch()
        spec = importlib.util.spec_from_file_location(f"flow_launch_{tree}",
                                                      os.path.join(directory, "flow_control.launch.py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        entities = module.generate_launch_description().args[0]
        declared = {e.args[0]: e.kwargs.get("default_value") for e in entities
                    if type(e).__name__ == "DeclareLaunchArgument"}
        expected = (os.path.join(os.path.dirname(installed_binary(share_dir)), "flow_controller")
                    if tree == "installed" else
                    os.path.join(os.path.dirname(source_dir), "target", "release", "examples",
                                 "flow_controller"))
        processes = [e for e in entities if type(e).__name__ == "ExecuteProcess"]
        check(f"flow_control.launch.py ({tree}) declares {', '.join(FLOW_ARGS)}, runs two "
              f"processes, flow_controller defaults to {expected}",
              list(declared) == FLOW_ARGS and len(processes) == 2
              and os.path.normpath(declared["flow_controller"]) == os.path.normpath(expected),
              f"{list(declared)} {declared.get('flow_controller')}")


def main():
    if sys.argv[1:2] == ["--run"]:
        sys.exit(run_launch(sys.argv[2], sys.argv[3:]))
    share_dir, source_dir = (os.path.abspath(p) for p in sys.argv[1:3])
    try:
        import launch  # noqa: F401
        import launch_xml  # noqa: F401
        real = True
    except ImportError:
        real = False
    check_xml(share_dir, source_dir)
    check_flow_control(share_dir, source_dir)
    if real:
        check_with_launch(share_dir, source_dir)
    else:
        print("# no ROS 2 launch package here: launch files checked without running them")
        check_py(share_dir, source_dir)
    sys.exit(min(failures, 100))


if __name__ == "__main__":
    main()
